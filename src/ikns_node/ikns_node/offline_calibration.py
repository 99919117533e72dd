"""Executable ``ikns_calibrate``: recompute an IKNS or EKNS calibration from a recorded session.

Reads a rosbag2 recording (MCAP or sqlite3, read with rosbags: no ROS graph needed) of the
joint states and the 'srl/calibration/phase' markers, labels the samples with the same
session code the node uses live, and writes the calibration file::

    ikns_calibrate session_bag calibration.npz [--mode ekns] [--n-clusters 10] [--rho 0.05]

Hand positions come from the arm model's kinematics (segment lengths as options), as in the
node's default ``use_hand_pose: false``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from rosbags.highlevel import AnyReader, AnyReaderError

from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, ArmParameters, HumanArmModel
from ikns_node.core.calibration import CalibrationError, CalibrationSettings
from ikns_node.core.calibration_io import save_ekns, save_ikns
from ikns_node.core.ekns import EknsCalibrationError
from ikns_node.core.samples import VELOCITY_SOURCES, read_arm_sample
from ikns_node.core.sessions import EknsSession, IknsSession
from ikns_node.core.velocity import JointVelocityEstimator
from srl_common.bag_types import srl_typestore
from srl_common.calibration_phases import PhaseError
from srl_common.conversions import InvalidMessage, JointNameMap, stamp_to_nanoseconds

PHASE_TOPIC = '/srl/calibration/phase'


class OfflineCalibrationError(RuntimeError):
    """A recording that cannot be calibrated; the message says why."""


def _topic(name: str) -> str:
    return name if name.startswith('/') else '/' + name


def calibrate_recording(bag: Path, args: argparse.Namespace):
    """The calibration of the session in ``bag`` and the number of samples refused."""
    ekns = args.mode == 'ekns'
    joint_topic = _topic(args.topic or ('human/foot_joint_states' if ekns else 'human/joint_states'))
    if ekns:
        session = EknsSession(args.foot_joint, capacity=10**7)
        joint_map = JointNameMap([args.foot_joint])
    else:
        session = IknsSession(tuple(args.joint_names), capacity=10**7)
        joint_map = JointNameMap(args.joint_names)
        arm = HumanArmModel(ArmParameters(args.upper_arm_length, args.forearm_length, args.hand_length))
        estimator = JointVelocityEstimator(len(args.joint_names))
    refused = 0
    with AnyReader([bag], default_typestore=srl_typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in (joint_topic, PHASE_TOPIC)]
        if not any(c.topic == joint_topic for c in connections):
            raise OfflineCalibrationError(f'{bag} has no {joint_topic} topic: pass --topic')
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
            if connection.topic == PHASE_TOPIC:
                try:
                    session.phases.add_marker(msg, stamp_ns)
                except PhaseError as error:
                    raise OfflineCalibrationError(f'{bag}: {error}') from None
                continue
            try:
                if ekns:
                    session.add(stamp_ns, float(joint_map.read(msg, 'position')[0]))
                else:
                    q, qdot = read_arm_sample(joint_map, estimator, msg, stamp_ns, args.velocity_source)
                    session.add(stamp_ns, q, qdot, arm.hand_position(q))
            except InvalidMessage:
                refused += 1
    source = args.source or bag.name
    if ekns:
        return session.compute(args.repetitions, source), refused
    settings = CalibrationSettings(n_clusters=args.n_clusters, rho=args.rho,
                                   pca_threshold=args.pca_threshold, two_pc_rule=args.two_pc_rule,
                                   max_iterations=args.max_iterations)
    return session.compute(settings, arm.parameters.as_dict(), source), refused


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    defaults = CalibrationSettings()
    parser = argparse.ArgumentParser(prog='ikns_calibrate', description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path, help='rosbag2 directory of the calibration session')
    parser.add_argument('output', type=Path, help='calibration file to write (.npz)')
    parser.add_argument('--mode', choices=('ikns', 'ekns'), default='ikns')
    parser.add_argument('--topic', default='', help='joint state topic (default by mode)')
    parser.add_argument('--joint-names', nargs=7, default=list(HUMAN_ARM_JOINTS))
    parser.add_argument('--upper-arm-length', type=float, default=ArmParameters.upper_arm_length)
    parser.add_argument('--forearm-length', type=float, default=ArmParameters.forearm_length)
    parser.add_argument('--hand-length', type=float, default=ArmParameters.hand_length)
    parser.add_argument('--velocity-source', choices=VELOCITY_SOURCES, default='auto')
    parser.add_argument('--n-clusters', type=int, default=defaults.n_clusters)
    parser.add_argument('--rho', type=float, default=defaults.rho, help='eq. 1 radius, m')
    parser.add_argument('--pca-threshold', type=float, default=defaults.pca_threshold)
    parser.add_argument('--two-pc-rule', choices=('first', 'combined', 'refuse'), default='first')
    parser.add_argument('--max-iterations', type=int, default=defaults.max_iterations)
    parser.add_argument('--foot-joint', default='ankle_dorsiflexion')
    parser.add_argument('--repetitions', type=int, default=10)
    parser.add_argument('--source', default='', help='source label (default: the bag name)')
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_arguments(sys.argv[1:] if argv is None else argv)
    try:
        calibration, refused = calibrate_recording(args.bag, args)
    except (OfflineCalibrationError, CalibrationError, EknsCalibrationError, ValueError, OSError,
            AnyReaderError) as error:
        sys.stderr.write(f'ikns_calibrate: {error}\n')
        return 2
    path = (save_ekns if args.mode == 'ekns' else save_ikns)(args.output, calibration)
    sys.stdout.write(f'wrote {path} ({refused} samples refused)\n')
    return 0
