"""``vibrotactile_node`` offline (the ``feedback`` core of ``srl_common.offline``).

A thin adapter over the node's own ``FeedbackRunner``: the bag's robot state goes to the
same runner methods, on the bag's time base (as the node does with ``use_sim_time``), and
each tick's ``FeedbackTick`` becomes the same two messages as rosbags dataclasses
(``feedback/vibrotactile`` only with ``publish_vipro``). ``<feedback_topic>/catch_trial``
(std_msgs/Bool) starts and ends catch trials, as the node's subscription does. The
parameters are the node's (``vibrotactile_node.parameters.SPECS``) resolved by
``srl_common.parameters.resolve_parameters``: defaults, ``params_files`` (ROS 2 parameter
files, ``vibrotactile_node`` or ``/**`` keys) and ``overrides`` (``--set``); an unknown name
is refused. A ``range_calibration_file`` that does not fit raises ``CalibrationFileError``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rosbags.typesys.store import Typestore

from srl_common.bags import MessageFactory
from srl_common.conversions import InvalidMessage
from srl_common.offline import Output
from srl_common.parameters import resolve_parameters
from vibrotactile_node.core.messages import display_fields, time_message, vibrotactile_fields
from vibrotactile_node.core.runner import CONTACTS, END_EFFECTOR, JOINT_STATES, FeedbackRunner, FeedbackTick
from vibrotactile_node.parameters import NODE_NAME, SPECS


class FeedbackCore:
    """``vibrotactile_node`` offline: ``feedback/vibrotactile`` and ``feedback/haptic_display``."""

    name = 'feedback'

    def __init__(self, typestore: Typestore, params_files: Sequence[str] = (), robot_topic: str = '/panda',
                 feedback_topic: str = '/feedback', **overrides: Any) -> None:
        self.make = MessageFactory(typestore)
        self.params = resolve_parameters(SPECS, NODE_NAME, params_files, overrides)
        self.runner = FeedbackRunner(self.params)
        if self.params.range_calibration_file:
            self.runner.load_calibration('')
        self.topics = {f'{robot_topic}/joint_states': JOINT_STATES,
                       f'{robot_topic}/end_effector': END_EFFECTOR,
                       f'{robot_topic}/contacts': CONTACTS}
        self.inputs = dict(zip(self.topics, ('sensor_msgs/msg/JointState', 'geometry_msgs/msg/PoseStamped',
                                             'srl_interfaces/msg/ContactEvent'), strict=True))
        self.catch_trial_topic = f'{feedback_topic}/catch_trial'
        self.inputs[self.catch_trial_topic] = 'std_msgs/msg/Bool'
        self.vibrotactile_topic = f'{feedback_topic}/vibrotactile'
        self.display_topic = f'{feedback_topic}/haptic_display'
        self.outputs = {self.display_topic: 'srl_interfaces/msg/HapticDisplayCommand'}
        if self.params.publish_vipro:
            self.outputs[self.vibrotactile_topic] = 'srl_interfaces/msg/VibrotactileCommand'
        self.period_ns = round(1e9 / self.params.publish_rate)
        # '<input>.<cause>' -> count of refusals and warnings (the node's diagnostics).
        self.refused: dict[str, int] = {}
        self._methods = {JOINT_STATES: self.runner.joint_state, END_EFFECTOR: self.runner.end_effector,
                         CONTACTS: self.runner.contact}

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        if topic == self.catch_trial_topic:
            self.runner.request_catch_trial(bool(msg.data))
            return []
        kind = self.topics[topic]
        try:
            returned = self._methods[kind](msg, time_ns)
        except InvalidMessage as error:
            causes = [error.cause]
        else:
            causes = [cause for cause, _ in returned] if kind != CONTACTS else []
        for cause in causes:
            key = f'{kind}.{cause}'
            self.refused[key] = self.refused.get(key, 0) + 1
        return []

    def tick(self, time_ns: int) -> list[Output]:
        return self.messages(self.runner.tick(time_ns))

    def messages(self, tick: FeedbackTick) -> list[Output]:
        """The messages the node publishes for ``tick`` (both stamped at the tick: one header
        serves the two; messages are only read offline)."""
        t = self.make.types
        time, header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        stamped = header(stamp=time_message(time, tick.display.stamp_ns), frame_id='')
        display = t['srl_interfaces/msg/HapticDisplayCommand'](
            header=stamped,
            **display_fields(tick.display, t['srl_interfaces/msg/VibrationEvent'], time))
        if not self.params.publish_vipro:
            return [(self.display_topic, display)]
        if tick.vibrotactile.stamp_ns != tick.display.stamp_ns:
            stamped = header(stamp=time_message(time, tick.vibrotactile.stamp_ns), frame_id='')
        vibrotactile = t['srl_interfaces/msg/VibrotactileCommand'](
            header=stamped,
            **vibrotactile_fields(tick.vibrotactile, numpy_sequences=True))
        return [(self.vibrotactile_topic, vibrotactile), (self.display_topic, display)]
