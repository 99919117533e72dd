"""The subcommand table: every ``python -m srl_bringup`` (``srl``) subcommand, and the
``ros2 run srl_bringup`` executable that runs it alone.

A row names its functions as ``'module:attribute'`` strings: ``add_arguments(parser)`` adds
the subcommand's arguments, ``run(args)`` runs it and returns the exit code.
``srl_bringup.cli.main`` builds both command lines from the rows; this module imports nothing,
so the console scripts (``srl_bringup.executables``) stay light.
"""

from __future__ import annotations

from dataclasses import dataclass

COMMANDS = 'srl_bringup.cli.commands'


@dataclass(frozen=True)
class Subcommand:
    name: str  # python -m srl_bringup <name>; also the executable's prog and error-line prefix
    help: str
    add_arguments: str  # 'module:attribute'
    run: str  # 'module:attribute'
    executable: str | None = None  # ros2 run srl_bringup <executable>; None: the umbrella only
    describe: bool = False  # the executable's --help shows the docstring of add_arguments' module
    ros_args: bool = False  # starts ROS nodes: takes ``--ros-args ...`` (passed to rclpy / its nodes)


SUBCOMMANDS = (
    Subcommand('demo', 'run the main job on bundled defaults',
               'srl_bringup.live.demo:add_arguments', 'srl_bringup.live.demo:run', 'demo', ros_args=True),
    Subcommand('roundtrip', 'command round trip between two processes',
               f'{COMMANDS}:roundtrip_arguments', f'{COMMANDS}:run_roundtrip', ros_args=True),
    Subcommand('play', 'publish a bag into the live graph',
               'srl_bringup.live.play:add_arguments', 'srl_bringup.live.play:run', 'play', describe=True,
               ros_args=True),
    Subcommand('record', 'record live topics into an MCAP bag',
               'srl_bringup.live.record:add_arguments', 'srl_bringup.live.record:run', 'record',
               describe=True, ros_args=True),
    Subcommand('graph', 'run a graph file as processes',
               f'{COMMANDS}:graph_arguments', f'{COMMANDS}:run_graph', 'run_graph', ros_args=True),
    Subcommand('offline', 'run cores over a bag, no DDS',
               f'{COMMANDS}:offline_arguments', f'{COMMANDS}:run_offline', 'offline'),
    Subcommand('recover', 'a complete bag from a killed recording',
               f'{COMMANDS}:recover_arguments', f'{COMMANDS}:run_recover'),
    Subcommand('evaluate', 'metrics of a session as JSON and PNG',
               f'{COMMANDS}:evaluate_arguments', f'{COMMANDS}:run_evaluate', 'evaluate'),
    Subcommand('generate', 'write a virtual-subject session bag',
               f'{COMMANDS}:generate_arguments', f'{COMMANDS}:run_generate', 'generate'),
    Subcommand('calibrate', 'a calibration file from a session',
               'srl_bringup.calibrate:add_arguments', f'{COMMANDS}:run_calibrate', 'calibrate'),
)

#: The subcommands that start ROS nodes and so take ``--ros-args``.
ROS_SUBCOMMANDS = tuple(row.name for row in SUBCOMMANDS if row.ros_args)
#: executable name -> its row
EXECUTABLES = {row.executable: row for row in SUBCOMMANDS if row.executable}
