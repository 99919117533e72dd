"""Console-script targets (setup.py): light, so a Ctrl-C during the imports exits 0."""

from srl_common.entry import DeferredMain

vibrotactile_node = DeferredMain('vibrotactile_node.vibrotactile_node')
