"""Console-script targets (setup.py): light, so a Ctrl-C during the imports exits 0."""

from srl_common.entry import DeferredMain

emg_node = DeferredMain('emg_node.emg_node')
