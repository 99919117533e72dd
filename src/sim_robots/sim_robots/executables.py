"""Console-script targets (setup.py): light, so a Ctrl-C during the imports exits 0."""

from srl_common.entry import DeferredMain

extra_finger = DeferredMain('sim_robots.extra_finger_main')
planar_xra = DeferredMain('sim_robots.planar_xra_main')
panda = DeferredMain('sim_robots.panda_main')
command_mux = DeferredMain('sim_robots.command_mux_main')
