"""``calibrate``: a calibration file from a recorded session, for any HMI, with a short report.

Dispatches to the decoders' own offline calibration code (the same session code their nodes
run live over the phase markers): ``ikns`` / ``ekns`` -> ``ikns_node.offline_calibration``
(``ikns_calibrate``: the node's runner and parameters, e.g. ``-- --set n_clusters:=8
--params-file ikns.yaml``), ``emg`` -> ``emg_node.calibrate_tool`` (``emg_calibrate``). Options
after ``--`` go to that tool unchanged. Gaze/breath has no calibration file: its thresholds
come from the session's baseline phase while decoding (``gaze_breath_node.core.belt_stream``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from pathlib import Path

import numpy as np

from srl_common.bags import BagError, SessionBag

HMIS = ('ikns', 'ekns', 'emg')


class ToolExit(Exception):
    """The HMI tool's argparse ended it (help, or a usage error): ``code`` is its exit code."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('hmi', choices=HMIS, help='whose calibration to compute')
    parser.add_argument('bag', help='recorded calibration session (sensor topics + phase markers)')
    parser.add_argument('output', help='calibration file to write (.npz)')
    parser.add_argument('options', nargs=argparse.REMAINDER,
                        help="the HMI tool's own options, after -- (-- --help lists them)")


def _tool_arguments(args: argparse.Namespace) -> list[str]:
    options = [o for o in args.options if o != '--']
    if args.hmi == 'ekns':
        options = ['--mode', 'ekns', *options]
    return [args.bag, args.output, *options]


def ikns_report(path: Path) -> list[str]:
    from ikns_node.core.calibration_io import load_ikns

    c = load_ikns(path)
    return [f'clusters {len(c.centroids)}, samples per cluster {np.asarray(c.sample_count).tolist()}',
            f'PC1 explained variance mean {np.mean(c.explained_variance):.2f}, '
            f'min {np.min(c.explained_variance):.2f}',
            f'null-space projection range (M - m) mean {np.mean(np.abs(c.maximum - c.minimum)):.3f} rad']


def run(args: argparse.Namespace) -> tuple[int, list[str]]:
    """Calibrate; (exit code, report lines). A bag that cannot be read raises BagError."""
    with SessionBag(args.bag):
        pass  # refuses a corrupt, truncated or foreign bag with one line
    if args.hmi == 'emg':
        from emg_node.calibrate_tool import main as tool_main
    else:
        from ikns_node.offline_calibration import main as tool_main
    output, errors = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(output), contextlib.redirect_stderr(errors):
            code = tool_main(_tool_arguments(args))
    except SystemExit as stop:
        # The tool's argparse: ``-- --help`` (exit 0) or a wrong option (exit 2). Its text is
        # what the user asked for (help) or the fix (usage + error): shown as it is.
        sys.stdout.write(output.getvalue())
        sys.stderr.write(errors.getvalue())
        raise ToolExit(stop.code if isinstance(stop.code, int) else 2) from None
    if code != 0:
        reason = ' '.join(errors.getvalue().split()) or f'exit code {code}'
        raise BagError(f'the {args.hmi} calibration was refused: {reason}')
    lines = output.getvalue().strip().splitlines()
    if args.hmi == 'ikns':
        lines += ikns_report(Path(args.output))
    return code, lines
