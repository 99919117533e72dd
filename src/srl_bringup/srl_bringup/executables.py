"""Console-script targets (setup.py): light, so a Ctrl-C during the imports exits 0."""

from srl_common.entry import DeferredMain

command_echo = DeferredMain('srl_bringup.command_echo')
demo = DeferredMain('srl_bringup.__main__', 'demo_main')
play = DeferredMain('srl_bringup.play')
record = DeferredMain('srl_bringup.record')
run_graph = DeferredMain('srl_bringup.tools', 'graph_main')
offline = DeferredMain('srl_bringup.tools', 'offline_main')
evaluate = DeferredMain('srl_bringup.tools', 'evaluate_main')
generate = DeferredMain('srl_bringup.tools', 'generate_main')
calibrate = DeferredMain('srl_bringup.tools', 'calibrate_main')
