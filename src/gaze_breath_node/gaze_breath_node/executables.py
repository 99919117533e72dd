"""Console-script targets (setup.py): light, so a Ctrl-C during the imports exits 0."""

from srl_common.entry import DeferredMain

gaze_breath_node = DeferredMain('gaze_breath_node.gaze_breath_node')
