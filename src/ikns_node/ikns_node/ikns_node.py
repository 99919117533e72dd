"""Executable ``ikns_node``: not built yet (issue #3); reports that on /diagnostics."""

from functools import partial

from srl_common.node_main import main_for
from srl_common.unavailable import UnavailableNode

main = main_for(partial(UnavailableNode, 'ikns_node', 'The IKNS / EKNS decoder', 3))
