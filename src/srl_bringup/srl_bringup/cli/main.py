"""Both command lines, built from the subcommand table (``srl_bringup.cli.table``).

``main(argv)`` is ``python -m srl_bringup`` and ``srl``: one subparser per row.
``srl_bringup.cli.main.<executable>`` is the ``main`` of ``ros2 run srl_bringup <executable>``
(the console scripts' targets, ``srl_bringup.executables``): that row alone, its own
arguments before ``--ros-args``. Either way an unusable input (bag, graph file, parameter)
ends in one ``<tool>: <what is wrong>`` line on stderr and exit code 1, no traceback.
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


def resolve(reference: str) -> Callable:
    """``'module:attribute'`` as the attribute."""
    module, _, attribute = reference.partition(':')
    return getattr(importlib.import_module(module), attribute)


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
    parser = argparse.ArgumentParser(prog='python -m srl_bringup', description=DESCRIPTION)
    commands = parser.add_subparsers(dest='command', required=True)
    rows = {}
    for row in SUBCOMMANDS:
        resolve(row.add_arguments)(commands.add_parser(row.name, help=row.help))
        rows[row.name] = row
    args = parser.parse_args(argv)
    return run(rows[args.command], args)


def executable_main(executable: str, argv: list[str] | None = None) -> int:
    """``ros2 run srl_bringup <executable> ...``: the tool's arguments are those before ``--ros-args``."""
    from srl_bringup.cli.ros import own_arguments

    row = EXECUTABLES[executable]
    add_arguments = resolve(row.add_arguments)
    description = sys.modules[add_arguments.__module__].__doc__ if row.describe else None
    parser = argparse.ArgumentParser(prog=row.name, description=description)
    add_arguments(parser)
    args = parser.parse_args(own_arguments() if argv is None else argv)
    return run(row, args)


def __getattr__(name: str) -> Callable[[], int]:
    """``srl_bringup.cli.main.<executable>``: that executable's ``main``."""
    if name in EXECUTABLES:
        return functools.partial(executable_main, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
