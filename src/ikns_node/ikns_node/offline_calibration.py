"""Executable ``ikns_calibrate``: recompute an IKNS or EKNS calibration from a recorded session.

Reads a rosbag2 recording (``srl_common.bags``: MCAP or sqlite3, no ROS graph needed) of the
joint states (IKNS: also ``human/hand_pose`` with ``use_hand_pose``) and the
``srl/calibration/phase`` markers, and runs it through the node's own runner
(``ikns_node.core.runner``) as if ``StartCalibration`` had been called at the bag's start: the
same sample checks, Kalman velocities, hand positions, phase labelling and calibration code,
with the node's parameters (its ``ParameterSpec`` table resolved by ``resolve_parameters``:
defaults, ``--params-file`` files incl. ``/**`` keys, then ``--set``). A node configured with
those parameters computes the same calibration from the same session. With ``auto_compute``
(the default) the calibration is the one the node computes after the last phase; otherwise
it is computed over the whole bag, as a ComputeCalibration call at its end::

    ikns_calibrate session_bag calibration.npz [--mode ekns] [--params-file ikns.yaml]
                   [--set n_clusters:=8 rho:=0.06 kmeans_seed:=3]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from ikns_node.core.runner import RUNNERS, IknsRunner
from ikns_node.parameters import MODES, NODE_NAMES, parameter_specs
from srl_common.bags import BagError, SessionBag
from srl_common.parameters import resolve_parameters

PHASE_TOPIC = '/srl/calibration/phase'
DEFAULT_TOPICS = {'ikns': '/human/joint_states', 'ekns': '/human/foot_joint_states'}
HAND_POSE_TOPIC = '/human/hand_pose'


class OfflineCalibrationError(RuntimeError):
    """A recording that cannot be calibrated; the message says why."""


def _topic(name: str) -> str:
    return name if name.startswith('/') else '/' + name


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``name:=value`` items (values in YAML, as ``ros2 run --ros-args -p``)."""
    overrides = {}
    for item in items:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            raise ValueError(f'--set {item!r}: write it as parameter:=value')
        overrides[name] = yaml.safe_load(value)
    return overrides


def node_parameters(mode: str, params_files: Sequence[str] = (), overrides: dict[str, Any] | None = None,
                    node_name: str = '') -> Any:
    """The parameters the ``mode`` node would have (``ParameterError`` for a refused one)."""
    node_name = node_name or NODE_NAMES[mode]
    params = resolve_parameters(parameter_specs(mode), node_name, params_files, overrides)
    if params.mode != mode:
        raise ValueError(f'{node_name}: mode is {params.mode!r} in the parameters; pass --mode {params.mode}')
    return params


def calibrate_recording(bag: Path, mode: str, params: Any, topic: str = '', source: str = ''):
    """The runner holding the node's calibration of the session in ``bag`` (``.calibration``),
    the number of samples refused, and the warnings (e.g. a full sample buffer)."""
    runner = RUNNERS[mode](params, save_calibrations=False)
    joint_topic = _topic(topic or DEFAULT_TOPICS[mode])
    hand_topic = HAND_POSE_TOPIC if isinstance(runner, IknsRunner) and params.use_hand_pose else None
    with SessionBag(bag) as reader:
        present = {t.name for t in reader.topics}
    hints = ((joint_topic, 'pass --topic'), (hand_topic, 'record it or set use_hand_pose:=false'))
    for needed, hint in hints:
        if needed and needed not in present:
            raise OfflineCalibrationError(f'{bag} has no {needed} topic: {hint}')
    topics = [t for t in (joint_topic, hand_topic, PHASE_TOPIC) if t and t in present]
    runner.start_calibration(source or bag.name)
    outcome, refused, warnings = None, 0, set()
    with SessionBag(bag, topics=topics) as reader:
        for name, time_ns, msg in reader.messages():
            if name == PHASE_TOPIC:
                step = runner.phase(msg)
            elif name == hand_topic:
                step = runner.hand_pose(msg)
            else:
                step = runner.joint_state(msg, time_ns)
            for problem in step.problems:
                if problem.cause == 'phase_markers':
                    raise OfflineCalibrationError(f'{bag}: {problem.message}')
                warnings.add(problem.message)
            refused += len(step.refused)
            outcome = step.calibration or outcome
    if outcome is None:  # no automatic calibration: as ComputeCalibration at the end of the bag
        outcome = runner.compute_calibration('').calibration
    if not outcome.ok:
        raise OfflineCalibrationError(outcome.message)
    return runner, refused, sorted(warnings)


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='ikns_calibrate', description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('bag', type=Path, help='rosbag2 directory of the calibration session')
    parser.add_argument('output', type=Path, help='calibration file to write (.npz)')
    parser.add_argument('--mode', choices=MODES, default='ikns',
                        help='ikns: the arm null space (seed 000 sec. 4); ekns: the foot (eq. 4)')
    parser.add_argument('--topic', default='', help='joint state topic (default by mode)')
    parser.add_argument('--params-file', action='append', default=[],
                        help="the node's ROS 2 parameter file (its section or /**); repeatable")
    parser.add_argument('--set', nargs='+', action='extend', default=[], metavar='PARAM:=YAML',
                        help="node parameters, e.g. n_clusters:=8 kalman_position_noise:=0.01")
    parser.add_argument('--node-name', default='', help='section of the parameter files (default by mode)')
    parser.add_argument('--source', default='', help='source label (default: the bag name)')
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_arguments(sys.argv[1:] if argv is None else argv)
    try:
        params = node_parameters(args.mode, args.params_file, parse_overrides(args.set), args.node_name)
        runner, refused, warnings = calibrate_recording(args.bag, args.mode, params, args.topic, args.source)
        path = runner.save(str(args.output), runner.calibration)
    except (OfflineCalibrationError, BagError, ValueError, OSError) as error:
        sys.stderr.write(f'ikns_calibrate: {error}\n')
        return 2
    for warning in warnings:
        sys.stderr.write(f'ikns_calibrate: warning: {warning}\n')
    sys.stdout.write(f'wrote {path} ({refused} samples refused)\n')
    return 0
