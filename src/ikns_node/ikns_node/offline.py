"""Offline cores ``ikns`` and ``ekns`` (``srl_common.offline``): the nodes over a bag.

Thin adapters over the runners the live nodes use (``ikns_node.core.runner``), on the bag's
time base (as the node with ``use_sim_time``): each joint state, phase marker (and hand pose
with ``use_hand_pose``) goes to the runner with its log time as the node's clock, the
timer ticks every ``input_timeout / 2``, and every command the runner returns (holds for
refused or stale input included) is written to ``/srl/command``. Parameters are the node's
own table resolved by ``srl_common.parameters.resolve_parameters`` (defaults, then
``params_files`` incl. ``/**`` keys, then the overrides, i.e. ``--set``); an unknown name is
refused. ``calibration_file`` is loaded as at configure; a calibration computed from the
bag's phase markers (``auto_compute``) is used at once but not written (offline runs leave
files alone).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rosbags.typesys.store import Typestore

from ikns_node.core.runner import DecoderRunner, EknsRunner, IknsRunner, Step
from ikns_node.parameters import NODE_NAMES, parameter_specs
from srl_common.bags import MessageFactory
from srl_common.offline import Output
from srl_common.parameters import ParameterError, resolve_parameters

PHASE_TOPIC = '/srl/calibration/phase'
COMMAND_TYPE = 'srl_interfaces/msg/SrlCommand'


class DecoderCore:
    """One decoder node offline: its runner fed with the bag's messages and timer ticks."""

    name = ''
    runner_class: type[DecoderRunner]

    def __init__(self, typestore: Typestore, params_files: Sequence[str], overrides: dict[str, Any],
                 input_topic: str, command_topic: str, node_name: str) -> None:
        self.make = MessageFactory(typestore)
        node_name = node_name or NODE_NAMES[self.name]
        self.params = resolve_parameters(parameter_specs(self.name), node_name, params_files, overrides)
        if self.params.mode != self.name:
            raise ParameterError(f"{node_name}: mode is {self.params.mode!r}: the {self.name} core needs "
                                 f"mode '{self.name}' (or leave mode out)")
        self.runner = self.runner_class(self.params, save_calibrations=False)
        self.runner.load_configured()
        self.input_topic, self.command_topic = input_topic, command_topic
        self.inputs = {input_topic: 'sensor_msgs/msg/JointState',
                       PHASE_TOPIC: 'srl_interfaces/msg/CalibrationPhase'}
        self.outputs = {command_topic: COMMAND_TYPE}
        self.period_ns = self.runner.tick_period_ns
        self.rejected: dict[str, int] = {}

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        if topic == self.input_topic:
            return self.outputs_of(self.runner.joint_state(msg, time_ns))
        return self.outputs_of(self.runner.phase(msg))

    def tick(self, time_ns: int) -> list[Output]:
        return self.outputs_of(self.runner.tick(time_ns))

    def outputs_of(self, step: Step) -> list[Output]:
        for error in step.refused:
            self.rejected[error.cause] = self.rejected.get(error.cause, 0) + 1
        return [(self.command_topic, self.make.command(command)) for command in step.commands]


class IknsCore(DecoderCore):
    """``ikns_node`` offline: arm joint states (+ hand poses, phase markers) in, SrlCommand out."""

    name = 'ikns'
    runner_class = IknsRunner

    def __init__(self, typestore: Typestore, params_files: Sequence[str] = (),
                 joint_topic: str = '/human/joint_states', hand_pose_topic: str = '/human/hand_pose',
                 command_topic: str = '/srl/command', node_name: str = '', **overrides: Any) -> None:
        super().__init__(typestore, params_files, overrides, joint_topic, command_topic, node_name)
        self.hand_pose_topic = hand_pose_topic
        if self.params.use_hand_pose:
            self.inputs[hand_pose_topic] = 'geometry_msgs/msg/PoseStamped'

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        if topic == self.hand_pose_topic:
            return self.outputs_of(self.runner.hand_pose(msg))
        return super().receive(topic, time_ns, msg)


class EknsCore(DecoderCore):
    """``ekns_node`` (``ikns_node`` with mode ekns) offline: foot joint states in, SrlCommand out."""

    name = 'ekns'
    runner_class = EknsRunner

    def __init__(self, typestore: Typestore, params_files: Sequence[str] = (),
                 foot_topic: str = '/human/foot_joint_states', command_topic: str = '/srl/command',
                 node_name: str = '', **overrides: Any) -> None:
        super().__init__(typestore, params_files, overrides, foot_topic, command_topic, node_name)
