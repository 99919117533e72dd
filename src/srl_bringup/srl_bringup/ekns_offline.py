"""Offline adapter of ``ikns_node`` in mode ekns (seed 000 exp. 4, eq. 4), registered as ``ekns``.

What the node does for each ``human/foot_joint_states`` message with ``mode: ekns``: the
stamp check, the foot joint's angle by name (``foot_joint``), f = theta / theta-hat capped
to [0, 1] (``ikns_node.core.ekns.foot_signal``, theta-hat from ``calibration_file``, e.g.
``calibrate ekns``), the output mapping (``velocity`` for pouring), one ``srl/command``
(source ``ekns``) per accepted message with its stamp; invalid with the hold value while
uncalibrated. Parameters: the node's installed ``config/ikns.yaml`` with overrides.
"""

from __future__ import annotations

from typing import Any

from rosbags.typesys.store import Typestore

from ikns_node.core.calibration_io import load_ekns
from ikns_node.core.ekns import foot_signal
from ikns_node.core.mappings import OutputMapping
from srl_bringup.decoder_cores import command_message
from srl_bringup.offline import Output, register_core
from srl_bringup.offline_cores import MessageFactory, package_parameters
from srl_common.conversions import InvalidMessage, JointNameMap, stamp_to_nanoseconds


class EknsCore:
    """``ikns_node`` (mode ekns) offline: foot joint states in, one SrlCommand each out."""

    name = 'ekns'

    def __init__(self, typestore: Typestore, foot_topic: str = '/human/foot_joint_states',
                 command_topic: str = '/srl/command', **overrides: Any) -> None:
        self.make = MessageFactory(typestore)
        p = self.params = package_parameters('ikns_node', 'ikns.yaml', 'ikns_node', overrides)
        self.joint_map = JointNameMap([p.foot_joint])
        self.mapping = OutputMapping(p.output_mapping, p.orientation_range_fraction)
        self.calibration = load_ekns(p.calibration_file, p.foot_joint) if p.calibration_file else None
        self.inputs = {foot_topic: 'sensor_msgs/msg/JointState'}
        self.outputs = {command_topic: 'srl_interfaces/msg/SrlCommand'}
        self.command_topic = command_topic
        self.period_ns = 0
        self.rejected: dict[str, int] = {}
        self._last_stamp_ns = 0

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        if stamp_ns < self._last_stamp_ns:
            self.rejected['time_backwards'] = self.rejected.get('time_backwards', 0) + 1
            return []
        try:
            theta = float(self.joint_map.read(msg, 'position')[0])
        except InvalidMessage as error:
            self.rejected[error.cause] = self.rejected.get(error.cause, 0) + 1
            return []
        self._last_stamp_ns = stamp_ns
        valid = self.calibration is not None
        value = (self.mapping.value(foot_signal(theta, self.calibration.mean_maximum)) if valid
                 else self.mapping.hold_value())
        return [(self.command_topic, command_message(
            self.make, stamp_ns, 'ekns', [self.mapping.dof_name], [self.mapping.mode], [value], valid))]

    def tick(self, time_ns: int) -> list[Output]:
        return []


register_core('ekns', EknsCore)
