"""Offline core ``gaze_breath``: ``gaze_breath_node`` over a bag, no ROS graph (seed 002).

A thin adapter over ``core.runner.GazeBreathRunner``, the node's own runner: each bag message
goes to the runner method the node's subscription calls, with the bag's log time as the
node's clock (the node with ``use_sim_time``), and ``tick`` runs every ``watchdog_period`` as
the node's timer. Out: ``/breath/state`` and ``/srl/command`` per belt block, the timer's
holds, and ``/gaze/selection``. The end-effector pose comes from ``/planar_xra/end_effector``
(the graph's relay to ``robot/end_effector``) unless ``end_effector_topic`` says otherwise.

Parameters are the node's (``parameters.SPECS``) resolved as the node would: defaults, ROS 2
parameter files (``gaze_breath_node:`` or ``/**`` keys), then overrides (``--set
gaze_breath.<name>:=<value>``); an unknown name is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rosbags.typesys.store import Typestore

from gaze_breath_node.core.runner import GazeBreathRunner, Outputs, fill_breathing_state, fill_selection
from gaze_breath_node.parameters import SPECS
from srl_common.bags import MessageFactory
from srl_common.lifecycle import AUTOSTART
from srl_common.offline import Output
from srl_common.parameters import resolve_parameters

STATE_TOPIC = '/breath/state'
SELECTION_TOPIC = '/gaze/selection'
COMMAND_TOPIC = '/srl/command'


class GazeBreathCore:
    """``gaze_breath_node`` offline: belt, gaze, targets, markers, UR targets (``auto_target``)
    and the XRA pose in; breathing states, selections and commands out."""

    name = 'gaze_breath'

    def __init__(self, typestore: Typestore, params_files: Sequence[str] = (),
                 end_effector_topic: str = '/planar_xra/end_effector', **overrides: Any) -> None:
        self.make = MessageFactory(typestore)
        # The node's table plus ``autostart`` (declared by every managed node; no use offline).
        self.params = resolve_parameters([*SPECS, AUTOSTART], 'gaze_breath_node', params_files, overrides)
        self.runner = GazeBreathRunner(self.params)
        r = self.runner
        self.handlers = {
            '/breath/belt': (r.belt, 'srl_interfaces/msg/SampleBlock'),
            '/gaze/targets': (r.targets, 'srl_interfaces/msg/GazeTargetArray'),
            '/srl/calibration/phase': (r.phase, 'srl_interfaces/msg/CalibrationPhase'),
            end_effector_topic: (r.end_effector, 'geometry_msgs/msg/PoseStamped'),
        }
        if self.params.auto_target:
            self.handlers['/ur/target'] = (r.ur_target, 'geometry_msgs/msg/PointStamped')
        else:
            self.handlers['/gaze/ray'] = (r.gaze, 'srl_interfaces/msg/GazeRay')
        self.inputs = {topic: msgtype for topic, (_, msgtype) in self.handlers.items()}
        self.outputs = {STATE_TOPIC: 'srl_interfaces/msg/BreathingState',
                        SELECTION_TOPIC: 'srl_interfaces/msg/GazeSelection',
                        COMMAND_TOPIC: 'srl_interfaces/msg/SrlCommand'}
        self.period_ns = round(self.params.watchdog_period * 1e9)
        #: Refused messages per ``<input>.<cause>`` (the node's diagnostics keys).
        self.rejected: dict[str, int] = {}

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        return self._messages(self.handlers[topic][0](msg, time_ns))

    def tick(self, time_ns: int) -> list[Output]:
        return self._messages(self.runner.tick(time_ns))

    def _messages(self, out: Outputs) -> list[Output]:
        if out.refusal is not None:
            self.rejected[out.refusal_key] = self.rejected.get(out.refusal_key, 0) + 1
        if not (out.states or out.selections or out.commands):  # most inputs (the end-effector poses)
            return []
        t, header, point = self.make.types, self.make.header, self.make.types['geometry_msgs/msg/Point']
        messages: list[Output] = []
        for state in out.states:
            blank = t['srl_interfaces/msg/BreathingState'](
                header=header(0), filtered_signal=0.0, upper_threshold=0.0, lower_threshold=0.0, state=0,
                calibrated=False, breathing_rate=0.0, tidal_amplitude=0.0, quality=0)
            messages.append((STATE_TOPIC, fill_breathing_state(blank, state)))
        for selection in out.selections:
            blank = t['srl_interfaces/msg/GazeSelection'](
                header=header(0), selected=False, target_id='', target_position=point(x=0.0, y=0.0, z=0.0),
                candidate_id='', dwell_time=0.0)
            messages.append((SELECTION_TOPIC, fill_selection(blank, selection)))
        messages += [(COMMAND_TOPIC, self.make.command(command)) for command in out.commands]
        return messages
