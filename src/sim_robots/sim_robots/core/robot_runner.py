"""The per-step glue every simulated robot runs around its simulator (no rclpy).

The live robot nodes (``sim_robots.robot_node``) and the offline cores
(``sim_robots.offline``) both drive a robot through a ``RobotRunner``, so the two
cannot drift apart:

- ``command(msg, now_ns)``: ``valid = false`` holds whatever else the message holds (a
  hold request needs no valid values); otherwise the SrlCommand checks (``checked_command``:
  causes length, mode, non_finite, range, duplicate_dof, and stale against
  ``max_command_age``; raised as ``InvalidMessage``), the safety layer's watchdog (a
  command repeating the previous one's stamp is executed but is not fresh: it does not
  feed the watchdog; off with ``max_command_age`` 0, when stamps are not trusted), the
  command map onto the robot's axes and the robot's own use of the message
  (``after_command``, e.g. the XRA's target). Commands from two ``source``s within
  ``input_timeout`` of each other set ``source_conflict`` (two publishers on one robot).
- ``estop(now_s, engaged)``: the safety layer's latch; engaging it starts the hold at once.
- ``step(now_s)``: one control tick. The time step is the time since the previous tick,
  capped at five control periods (``control_rate``); the first tick, or a clock going back
  (a bag loop), only restarts the timing. The axes follow the command while the safety
  state is ACTIVE and hold otherwise (``robot.hold()``: a controlled stop that keeps position
  and grasp, see the simulators); then the simulator advances (``advance``: the Panda
  runs whole internal steps and carries the remainder to the next tick).
- The state after a step: ``joint_arrays()``, ``tool()`` (position in m, quaternion
  x y z w) and ``contact_changes()`` (contacts made or broken by this step).
- What a viewer needs: ``description()`` (the URDF, ``sim_robots.core.descriptions``) and,
  when ``markers_due(now_s)`` (every 1 / ``marker_rate`` s of the ticks' clock),
  ``markers()`` (``sim_robots.core.scene``).

``params`` is any namespace holding the robot's parameter names (the node's declared
parameters, or the installed parameter file's values offline).
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_robots.command_checks import checked_command
from sim_robots.core.command_map import AxisCommand, CommandMap, bindings_from_parameters
from sim_robots.core.safety import SafetyLayer, SafetyState
from srl_common.conversions import stamp_to_nanoseconds
from srl_common.markers import Marker, MarkerClock

#: ContactEvent.object_type values (srl_interfaces/msg/ContactEvent).
OBJECT_TARGET = 0
OBJECT_OTHER = 2


class CommandOutcome(enum.Enum):
    """What a well-formed command did."""

    APPLIED = 'applied'  # valid and mapped onto the axes
    UNBOUND = 'unbound'  # valid, but none of its DoFs drives an axis: the axes hold
    NOT_VALID = 'not_valid'  # valid = false: counted by the watchdog, the axes keep their command


@dataclass(frozen=True)
class ContactChange:
    """A contact made (``make``) or broken by the end effector, at ``position`` (m)."""

    make: bool
    object_type: int
    object_id: str
    position: np.ndarray


class RobotRunner(abc.ABC):
    """Command checks, safety layer, command map and stepping around one simulator.

    Subclasses build the simulator from the parameters (``make_robot``, raising
    ``ValueError`` for a bad configuration) and read its state.
    """

    joint_names: tuple[str, ...] = ()

    def __init__(self, params: Any) -> None:
        self.params = params
        self.robot = self.make_robot(params)
        self.command_map = self._command_map(params)
        self.safety = SafetyLayer(params.input_timeout)
        self.axis_command = AxisCommand.empty(len(self.robot.axis_names))
        self._last_s: float | None = None
        self._last_stamp_ns: int | None = None  # of the latest valid command
        self._source: tuple[str, float] | None = None  # latest command's source, received at
        #: ``(earlier source, later source)`` when two sources commanded within input_timeout.
        self.source_conflict: tuple[str, str] | None = None
        self.marker_clock = MarkerClock(getattr(params, 'marker_rate', 0.0))

    def _command_map(self, params: Any) -> CommandMap:
        bindings = bindings_from_parameters(params.command_dofs, params.command_scales, params.command_signs,
                                            len(self.robot.axis_names))
        return CommandMap(bindings, self.robot.lower, self.robot.upper, self.robot.max_speed)

    def apply_parameters(self, params: Any) -> None:
        """Take new values of ``sim_robots.parameters.LIVE_ROBOT_PARAMETERS`` from ``params``:
        the DoF binding, the watchdog and the marker rate. A new binding drops the current axis
        command (the robot holds until the next command, mapped by the new binding). Raises
        ``ValueError`` for a binding that does not fit the axes (nothing changed then)."""
        command_map = self._command_map(params)  # may raise: check before changing anything
        if params.input_timeout <= 0.0:
            raise ValueError('input_timeout must be positive')
        if command_map.bindings != self.command_map.bindings:
            self.command_map = command_map
            self.axis_command = AxisCommand.empty(len(self.robot.axis_names))
        self.params = params
        self.safety.watchdog_timeout = params.input_timeout
        period = 1.0 / params.marker_rate if params.marker_rate > 0 else None
        if self.marker_clock.period != period:
            self.marker_clock = MarkerClock(params.marker_rate)

    # Hooks ------------------------------------------------------------------------------
    @abc.abstractmethod
    def make_robot(self, params: Any) -> Any:
        ...

    def advance(self, dt: float) -> None:
        self.robot.step(dt)

    @abc.abstractmethod
    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and efforts, in ``joint_names`` order."""

    @abc.abstractmethod
    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (m) and orientation quaternion (x, y, z, w)."""

    def after_command(self, msg: Any) -> None:
        """Robot-specific use of a valid command (e.g. its target)."""

    def contact_changes(self) -> list[ContactChange]:
        """Contacts made or broken since the last call (after a step)."""
        return []

    def description(self) -> str:
        """The robot's URDF ('' when it has none)."""
        return ''

    def markers(self) -> list[Marker]:
        """The robot and its targets as markers, in the pose frame (after a step)."""
        return []

    def markers_due(self, now_s: float) -> bool:
        """Whether the tick at ``now_s`` publishes markers (every 1 / marker_rate s; 0: never)."""
        return self.marker_clock.due(now_s)

    # Glue -------------------------------------------------------------------------------
    def command(self, msg: Any, now_ns: int) -> CommandOutcome:
        """Check and apply an SrlCommand received at ``now_ns`` (the robot's clock).

        Raises ``InvalidMessage`` for a command that may not be acted on (the watchdog does
        not see it).
        """
        now_s = now_ns * 1e-9
        self._note_source(str(msg.source), now_s)
        if not msg.valid:  # hold at once, even if the rest of the message is garbage
            self.safety.command_received(now_s, False)
            return CommandOutcome.NOT_VALID
        modes, values = checked_command(msg, now_ns, self.params.max_command_age)
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        fresh = self.params.max_command_age <= 0 or stamp_ns != self._last_stamp_ns
        self._last_stamp_ns = stamp_ns
        self.safety.command_received(now_s, True, fresh)
        names = list(msg.dof_names)
        outcome = CommandOutcome.APPLIED if self.command_map.pairs(names) else CommandOutcome.UNBOUND
        self.axis_command = self.command_map.map(names, modes, values)
        self.after_command(msg)
        return outcome

    def _note_source(self, source: str, now_s: float) -> None:
        if self._source is not None:
            previous, at = self._source
            if source != previous and now_s - at <= self.params.input_timeout:
                self.source_conflict = (previous, source)
        self._source = (source, now_s)

    def estop(self, now_s: float, engaged: bool) -> None:
        self.safety.estop(now_s, engaged)
        if engaged:
            self.robot.hold()

    def hold(self) -> None:
        """Stop the axes (a controlled stop) and hold (e.g. when the node is deactivated)."""
        self.robot.hold()

    def restart_timing(self) -> None:
        """The next ``step`` only starts the timing (e.g. after a pause)."""
        self._last_s = None

    def step(self, now_s: float) -> SafetyState | None:
        """One control tick at ``now_s`` seconds; the safety state, or None when the tick
        only (re)started the timing (nothing moved, no state to publish)."""
        if self._last_s is None or now_s <= self._last_s:
            self._last_s = now_s
            return None
        dt = min(now_s - self._last_s, 5.0 / self.params.control_rate)
        self._last_s = now_s
        state = self.safety.state(now_s)
        if state is SafetyState.ACTIVE:
            self.robot.command(self.axis_command, dt)
        else:
            self.robot.hold()
        self.advance(dt)
        return state
