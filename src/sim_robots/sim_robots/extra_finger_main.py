"""Executable ``extra_finger``: not built yet (issue #7); reports that on /diagnostics."""

from functools import partial

from srl_common.node_main import main_for
from srl_common.unavailable import UnavailableNode

main = main_for(partial(UnavailableNode, 'extra_finger', 'The extra-finger simulator', 7))
