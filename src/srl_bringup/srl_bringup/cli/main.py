"""Both command lines, built from the subcommand table (``srl_bringup.cli.table``).

``main(argv)`` is ``python -m srl_bringup`` and ``srl``: one subparser per row.
``srl_bringup.cli.main.<executable>`` is the ``main`` of ``ros2 run srl_bringup <executable>``
(the console scripts' targets, ``srl_bringup.executables``): that row alone, its own
arguments before ``--ros-args``. Either way an unusable input (bag, graph file, parameter)
ends in one ``<tool>: <what is wrong>`` line on stderr and exit code 1, no traceback.

Either way the command line is split as rcl reads it (``srl_bringup.cli.ros.split_arguments``)
before argparse sees it: a subcommand that starts ROS nodes (``Subcommand.ros_args``) gets the
``--ros-args`` sections as ``args.ros_args`` (program name first, for ``rclpy.init`` or its
nodes' command lines); any other refuses them with a usage error (exit code 2) saying so.
Every ``--help`` shows the defaults (``HelpFormatter``).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
from collections.abc import Callable

from srl_bringup.cli.table import EXECUTABLES, SUBCOMMANDS, Subcommand

DESCRIPTION = """``python -m srl_bringup``: the demo and the session tools (play, record, recover, graph,
offline, evaluate, generate, calibrate, roundtrip).

``demo`` is the workspace's main job on bundled defaults: the full system live over DDS on
the bundled sessions (``srl_bringup.live.demo``).
"""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown after each help text (not the uninformative ``None``, ``False`` or ``[]``);
    descriptions keep their line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ''
        default = action.default
        positional = not action.option_strings
        if (default in (None, False, [], ()) or default is argparse.SUPPRESS or '%(default)' in text
                or (positional and action.nargs not in (argparse.OPTIONAL, argparse.ZERO_OR_MORE))):
            return text
        shown = ' '.join(map(str, default)) if isinstance(default, list | tuple) else str(default)
        return f'{text} (default: {shown.replace("%", "%%")})'  # help strings are %-formatted


def resolve(reference: str) -> Callable:
    """``'module:attribute'`` as the attribute."""
    module, _, attribute = reference.partition(':')
    return getattr(importlib.import_module(module), attribute)


def check_ros_args(row: Subcommand, parser: argparse.ArgumentParser, ros: list[str]) -> list[str]:
    """``ros`` (the ``--ros-args`` sections) for a row that starts ROS nodes; a usage error
    (exit code 2) naming the rows that take them for one that does not."""
    if len(ros) > 1 and not row.ros_args:
        from srl_bringup.cli.table import ROS_SUBCOMMANDS

        hint = ROS_ARGS_HINTS.get(row.name)
        parser.error(f'{row.name} starts no ROS node, so it takes no --ros-args ({" ".join(ros[1:])}): '
                     f'leave them out (only {", ".join(ROS_SUBCOMMANDS)} take them)'
                     + (f'; {hint}' if hint else ''))
    return ros


#: The epilog of the subcommands that start ROS nodes (``--ros-args`` is not argparse's).
ROS_ARGS_EPILOG = ('--ros-args ... [--]: ROS arguments (rcl syntax, e.g. -p use_sim_time:=true,\n'
                   '  -r __ns:=/lab, --log-level debug) for the ROS nodes this starts, anywhere\n'
                   '  on the command line')

#: Where a refused ``--ros-args`` item belongs instead.
ROS_ARGS_HINTS = {
    'offline': "a core's parameters go in --set CORE.PARAM:=VALUE or --params-file YAML",
    'calibrate': "the HMI tool's parameters go after --, e.g. -- --set n_clusters:=8",
}


def run(row: Subcommand, args: argparse.Namespace) -> int:
    """Run a parsed subcommand; an unusable input is one ``<name>: <message>`` line, exit code 1."""
    from srl_bringup.graph.runner import GraphError
    from srl_common.bags import BagError
    from srl_common.calibration_files import CalibrationFileError
    from srl_common.parameters import ParameterError

    args.command = row.name
    try:
        return resolve(row.run)(args)
    except (BagError, GraphError, ParameterError, CalibrationFileError) as error:
        print(f'{row.name}: {error}', file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    """``python -m srl_bringup <command> ...`` (and ``srl``)."""
    from srl_bringup.cli.ros import split_arguments

    parser = argparse.ArgumentParser(prog='python -m srl_bringup', description=DESCRIPTION,
                                     formatter_class=HelpFormatter)
    commands = parser.add_subparsers(dest='command', required=True)
    rows, parsers = {}, {}
    for row in SUBCOMMANDS:
        parsers[row.name] = commands.add_parser(row.name, help=row.help, formatter_class=HelpFormatter,
                                                epilog=ROS_ARGS_EPILOG if row.ros_args else None)
        resolve(row.add_arguments)(parsers[row.name])
        rows[row.name] = row
    own, ros = split_arguments([parser.prog, *(sys.argv[1:] if argv is None else argv)])
    args = parser.parse_args(own)
    args.ros_args = check_ros_args(rows[args.command], parsers[args.command], ros)
    return run(rows[args.command], args)


def executable_main(executable: str, argv: list[str] | None = None) -> int:
    """``ros2 run srl_bringup <executable> ...``: the tool's arguments are those before ``--ros-args``."""
    from srl_bringup.cli.ros import split_arguments

    row = EXECUTABLES[executable]
    add_arguments = resolve(row.add_arguments)
    description = sys.modules[add_arguments.__module__].__doc__ if row.describe else None
    parser = argparse.ArgumentParser(prog=row.name, description=description, formatter_class=HelpFormatter,
                                     epilog=ROS_ARGS_EPILOG if row.ros_args else None)
    add_arguments(parser)
    own, ros = split_arguments([row.name, *(sys.argv[1:] if argv is None else argv)])
    args = parser.parse_args(own)
    args.ros_args = check_ros_args(row, parser, ros)
    return run(row, args)


def __getattr__(name: str) -> Callable[[], int]:
    """``srl_bringup.cli.main.<executable>``: that executable's ``main``."""
    if name in EXECUTABLES:
        return functools.partial(executable_main, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
