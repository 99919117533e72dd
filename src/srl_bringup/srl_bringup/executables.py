"""Console-script targets (setup.py): light, so a Ctrl-C during the imports exits 0.

Every tool executable is a row of the subcommand table (``srl_bringup.cli.table``), run by
``srl_bringup.cli.main.<executable>``; ``command_echo`` and ``gaze_breath_markers`` are nodes,
not tools.
"""

from srl_bringup.cli.table import EXECUTABLES
from srl_common.entry import DeferredMain

command_echo = DeferredMain('srl_bringup.live.command_echo')
gaze_breath_markers = DeferredMain('srl_bringup.live.gaze_breath_markers')
# demo, play, record, run_graph, offline, evaluate, generate, calibrate
globals().update({name: DeferredMain('srl_bringup.cli.main', name) for name in EXECUTABLES})
