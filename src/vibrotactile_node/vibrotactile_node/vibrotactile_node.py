"""Executable ``vibrotactile_node``: not built yet (issue #6); reports that on /diagnostics."""

from functools import partial

from srl_common.node_main import main_for
from srl_common.unavailable import UnavailableNode

main = main_for(partial(
    UnavailableNode, 'vibrotactile_node', 'ViPro vibrotactile feedback and the haptic display', 6))
