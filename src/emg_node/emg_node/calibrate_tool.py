"""Executable ``emg_calibrate``: recompute an EMG calibration file from a recorded session.

    ros2 run emg_node emg_calibrate SESSION_BAG OUTPUT.npz [--params-file FILE ...]
        [--set NAME:=VALUE ...] [--nmf-layers 100] [--exclude 3 17] [--grids GR08MM1305 ...]

Reads ``/emg/raw`` and ``/srl/calibration/phase`` from the bag through the node's runner and
writes the calibration file the node loads (``calibration_file``), with the node's
parameters: ``--params-file`` (ROS 2 parameter files, ``emg_node`` or ``/**`` keys) and
``--set`` (``rms_hop_s:=0.03125``, or ``emg.rms_hop_s:=...`` as for ``offline``); the
shortcuts set ``nmf_layers``, ``exclude_channels`` and ``electrode_grids``. Prints the summary as
YAML. Exit code 2 when the parameters or the session are refused, with the reason and what
to do; 1 for a bag without EMG.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import yaml

from emg_node.core.calibration_io import save_emg_calibration
from emg_node.core.channel_quality import channel_problems
from emg_node.core.synergies import CalibrationError
from emg_node.offline import PHASE_TOPIC, RAW_TOPIC, calibrate_bag
from emg_node.parameters import resolve
from srl_common.bags import BagError
from srl_common.node_main import EXIT_BAD_CONFIGURATION
from srl_common.parameters import ParameterError


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='emg_calibrate', description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('bag', help='rosbag2 directory of the calibration session')
    parser.add_argument('output', help='calibration file to write (.npz)')
    parser.add_argument('--raw-topic', default=RAW_TOPIC, help='the HD-EMG SampleBlock topic')
    parser.add_argument('--phase-topic', default=PHASE_TOPIC, help='the calibration phase markers')
    parser.add_argument('--params-file', action='append', default=[], help="emg_node's parameter file")
    parser.add_argument('--set', nargs='+', action='extend', default=[], metavar='NAME:=YAML',
                        help='an emg_node parameter, e.g. rms_hop_s:=0.03125')
    parser.add_argument('--grids', nargs='+', help='electrode_grids: the grids in channel order')
    parser.add_argument('--nmf-layers', type=int, help='nmf_layers')
    parser.add_argument('--exclude', type=int, nargs='*', help='exclude_channels: channels always excluded')
    return parser.parse_args(argv)


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The shortcuts, then ``--set`` items (an ``emg.`` prefix, as offline, is accepted)."""
    shortcuts = {'electrode_grids': args.grids, 'nmf_layers': args.nmf_layers,
                 'exclude_channels': args.exclude}
    values = {name: value for name, value in shortcuts.items() if value is not None}
    for item in args.set:
        key, sep, value = item.partition(':=')
        if not sep:
            raise ParameterError(f'--set {item!r}: write it as name:=value')
        values[key.removeprefix('emg.')] = yaml.safe_load(value)
    return values


def main(argv: list[str] | None = None) -> int:
    args = parse(sys.argv[1:] if argv is None else argv)
    try:
        settings = resolve(args.params_file, overrides(args))
        calibration, problems = calibrate_bag(args.bag, settings, args.raw_topic, args.phase_topic)
    except (ParameterError, CalibrationError) as error:
        sys.stderr.write(f'emg_calibrate: {args.bag}: {error}\n')
        return EXIT_BAD_CONFIGURATION
    except BagError as error:
        sys.stderr.write(f'emg_calibrate: {error}\n')
        return 1
    for problem in problems:  # blocks or markers skipped, as the node skips them
        sys.stderr.write(f'emg_calibrate: warning: {problem.message}\n')
    for _, message in channel_problems(calibration.quality, calibration.layout):
        sys.stderr.write(f'emg_calibrate: warning: {message}\n')
    path = save_emg_calibration(args.output, calibration)
    sys.stdout.write(yaml.safe_dump({'calibration_file': str(path), **calibration.summary()}))
    return 0


def entry_point() -> None:
    sys.exit(main())
