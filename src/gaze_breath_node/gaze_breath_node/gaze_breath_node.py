"""Executable ``gaze_breath_node``: not built yet (issue #4); reports that on /diagnostics."""

from functools import partial

from srl_common.node_main import main_for
from srl_common.unavailable import UnavailableNode

main = main_for(partial(
    UnavailableNode, 'gaze_breath_node', 'The gaze + diaphragmatic-respiration decoder', 4))
