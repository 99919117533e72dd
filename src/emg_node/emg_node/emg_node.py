"""Executable ``emg_node``: not built yet (issue #5); reports that on /diagnostics."""

from functools import partial

from srl_common.node_main import main_for
from srl_common.unavailable import UnavailableNode

main = main_for(partial(UnavailableNode, 'emg_node', 'The HD-EMG NMF decoder', 5))
