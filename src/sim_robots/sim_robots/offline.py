"""Offline adapters of the simulated robots (the feedback core is ``vibrotactile_node.offline``).

Each adapter does what its node does between messages and timer ticks, on the bag's time
base (as the node does with ``use_sim_time``): the robot cores run the live nodes' own
``sim_robots.core.robot_runner.RobotRunner``s (command checks, safety layer, command map,
stepping; ``sim_robots.core.runners``) and only turn their state into messages. Parameters
are the nodes' own tables (``sim_robots.parameters``) through
``srl_common.parameters.resolve_parameters``: params files (``/**`` keys too), then options.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from sim_robots.core.robot_runner import ContactChange, RobotRunner
from sim_robots.core.runners import ExtraFingerRunner, PandaRunner, PlanarXraRunner
from sim_robots.parameters import PANDA_MODE, extra_finger_specs, panda_specs, planar_xra_specs
from srl_common.bags import MessageFactory
from srl_common.conversions import InvalidMessage
from srl_common.markers import Marker, marker_array, rosbags_kit
from srl_common.offline import Output
from srl_common.parameters import ParameterSpec, resolve_parameters


class RobotCore:
    """A robot node offline: its ``RobotRunner`` (``sim_robots.core.runners``, the same glue
    as the live node: command checks incl. ``stale``, safety layer, command map, a control
    step at ``control_rate``) fed with the bag's commands and ticks on the bag's time base;
    ``<robot>/joint_states``, ``<robot>/end_effector`` and ``<robot>/contacts`` out, and for
    viewers ``<robot>/robot_description`` (once, at the first tick, where the node publishes it
    on activation) and ``<robot>/markers`` (every 1 / ``marker_rate`` s of bag time)."""

    name = ''
    node = ''
    runner_class: type[RobotRunner]
    specs: Callable[[Sequence[str], dict[str, Any], str], list[ParameterSpec]]

    def __init__(
        self,
        typestore: Typestore,
        command_topic: str = '/srl/command',
        robot_topic: str = '',
        params_files: Sequence[str] = (),
        **overrides: Any,
    ) -> None:
        self.make = MessageFactory(typestore)
        self.kit = rosbags_kit(typestore)
        p = self.params = self.resolve(params_files, overrides)
        self.runner = self.runner_class(p)
        robot_topic = robot_topic or f'/{self.node}'
        self.joint_topic, self.pose_topic = f'{robot_topic}/joint_states', f'{robot_topic}/end_effector'
        self.contact_topic = f'{robot_topic}/contacts'
        self.description_topic = f'{robot_topic}/robot_description'
        self.marker_topic = f'{robot_topic}/markers'
        self.inputs = {command_topic: 'srl_interfaces/msg/SrlCommand'}
        self.outputs = {
            self.joint_topic: 'sensor_msgs/msg/JointState',
            self.pose_topic: 'geometry_msgs/msg/PoseStamped',
            self.contact_topic: 'srl_interfaces/msg/ContactEvent',
            self.description_topic: 'std_msgs/msg/String',
            self.marker_topic: 'visualization_msgs/msg/MarkerArray',
        }
        self._described = False
        self.period_ns = round(1e9 / p.control_rate)
        self.rejected: dict[str, int] = {}

    @classmethod
    def resolve(cls, params_files: Sequence[str] = (), overrides: dict[str, Any] | None = None,
                node_name: str = '') -> Any:
        """The node's parameters from ``params_files`` (its ``node_name`` key, default the node's
        own name, and ``/**``) and ``overrides``, by its own table (what the node accepts and
        refuses, offline too)."""
        overrides = dict(overrides or {})
        if 'command_dofs' in overrides:  # one scale and sign per axis unless given
            axes = len(overrides['command_dofs'])
            overrides = {'command_scales': [1.0] * axes, 'command_signs': [1.0] * axes, **overrides}
        name = node_name or cls.node
        return resolve_parameters(cls.specs(params_files, overrides, name), name, params_files, overrides)

    @property
    def robot(self) -> Any:
        """The simulator."""
        return self.runner.robot

    # Engine interface ------------------------------------------------------------------
    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        try:
            self.runner.command(msg, time_ns)
        except InvalidMessage as error:
            self.rejected[error.cause] = self.rejected.get(error.cause, 0) + 1
        return []

    def tick(self, time_ns: int) -> list[Output]:
        described = [] if self._described else [self.description_message()]
        self._described = True
        if self.runner.step(time_ns * 1e-9) is None:
            return described  # first tick: the node only starts its timing
        outputs = described + self.state_messages(time_ns) + [
            self.contact_message(time_ns, change) for change in self.runner.contact_changes()
        ]
        if self.runner.markers_due(time_ns * 1e-9):
            outputs.append((self.marker_topic, marker_array(self.runner.markers(), time_ns, self.kit)))
        return outputs

    def description_message(self) -> Output:
        return self.description_topic, self.make.types['std_msgs/msg/String'](data=self.runner.description())

    def state_messages(self, time_ns: int) -> list[Output]:
        t = self.make.types
        position, velocity, effort = (np.array(a, dtype=float) for a in self.runner.joint_arrays())
        joints = t['sensor_msgs/msg/JointState'](
            header=self.make.header(time_ns),
            name=list(self.runner.joint_names),
            position=position,
            velocity=velocity,
            effort=effort,
        )
        (x, y, z), (qx, qy, qz, qw) = (np.asarray(a, dtype=float).tolist() for a in self.runner.tool())
        pose = t['geometry_msgs/msg/PoseStamped'](
            header=self.make.header(time_ns, self.params.frame_id),
            pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=x, y=y, z=z),
                orientation=t['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw),
            ),
        )
        return [(self.joint_topic, joints), (self.pose_topic, pose)]

    def contact_message(self, time_ns: int, change: ContactChange) -> Output:
        t = self.make.types
        x, y, z = (float(v) for v in change.position)
        return (
            self.contact_topic,
            t['srl_interfaces/msg/ContactEvent'](
                header=self.make.header(time_ns, self.params.frame_id),
                kind=0 if change.make else 1,
                object_type=change.object_type,
                object_id=change.object_id,
                position=t['geometry_msgs/msg/Point'](x=x, y=y, z=z),
            ),
        )


class PandaCore(RobotCore):
    """``panda`` offline (``PandaNode``: whole internal steps, the remainder carried over).

    Its state messages (``state_messages``, every control tick) are ``RobotCore``'s, field for
    field (``test_sim_robots_panda_fast_messages``), built with the types looked up once, one
    stamp for both headers and one list of joint names for every message (never written to
    offline: the engine and the bag writer only read messages)."""

    name = node = 'panda'
    runner_class = PandaRunner

    def __init__(self, typestore: Typestore, *args: Any, **kwargs: Any) -> None:
        super().__init__(typestore, *args, **kwargs)
        t = self.make.types
        self._time, self._header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        self._joint_state = t['sensor_msgs/msg/JointState']
        self._pose_stamped = t['geometry_msgs/msg/PoseStamped']
        self._pose_type, self._point = t['geometry_msgs/msg/Pose'], t['geometry_msgs/msg/Point']
        self._quaternion = t['geometry_msgs/msg/Quaternion']
        self._names = list(self.runner.joint_names)

    def state_messages(self, time_ns: int) -> list[Output]:
        runner = self.runner
        position, velocity, effort = runner.joint_arrays()
        sec, nanosec = divmod(int(time_ns), 1_000_000_000)
        stamp = self._time(sec=sec, nanosec=nanosec)
        joints = self._joint_state(
            header=self._header(stamp=stamp, frame_id=''), name=self._names,
            position=np.array(position, dtype=float), velocity=np.array(velocity, dtype=float),
            effort=np.array(effort, dtype=float))
        translation, quaternion = runner.tool()
        (x, y, z), (qx, qy, qz, qw) = translation.tolist(), quaternion.tolist()
        pose = self._pose_stamped(
            header=self._header(stamp=stamp, frame_id=self.params.frame_id),
            pose=self._pose_type(position=self._point(x=x, y=y, z=z),
                                 orientation=self._quaternion(x=qx, y=qy, z=qz, w=qw)))
        return [(self.joint_topic, joints), (self.pose_topic, pose)]

    @staticmethod
    def specs(params_files: Sequence[str], overrides: dict[str, Any], node_name: str = 'panda'
              ) -> list[ParameterSpec]:
        mode = resolve_parameters([PANDA_MODE], node_name, params_files,
                                  {k: v for k, v in overrides.items() if k == 'mode'}, strict=False).mode
        return [PANDA_MODE, *panda_specs(mode)]


class ExtraFingerCore(RobotCore):
    """``extra_finger`` offline (``ExtraFingerNode``: grasp make/break on ``contacts``)."""

    name = node = 'extra_finger'
    runner_class = ExtraFingerRunner
    specs = staticmethod(lambda params_files, overrides, node_name='': extra_finger_specs())


class PlanarXraCore(RobotCore):
    """``planar_xra`` offline (``PlanarXraNode``: fixed and command targets, contacts, aiming).

    Its state messages (100 Hz, most of an XRA run's objects) are built from the runner's
    floats, and what did not change since the previous tick is reused rather than rebuilt:
    the position and velocity arrays while the axes' values are equal, the whole ``Pose``
    while the axes' positions are equal (the pose is a function of them alone), one stamp for
    both headers; the joint names and the (zero) efforts are one list and one read-only array
    for every message. Each message equals what ``RobotCore.state_messages`` builds, field for
    field (``test_sim_robots_xra_fast_messages``); the shared parts are never written to
    offline (the engine and the bag writer only read messages), and the arrays are read-only
    so a consumer that tried would fail loudly instead of changing earlier messages.
    """

    name = node = 'planar_xra'
    runner_class = PlanarXraRunner
    specs = staticmethod(lambda params_files, overrides, node_name='': planar_xra_specs())

    def __init__(self, typestore: Typestore, *args: Any, **kwargs: Any) -> None:
        super().__init__(typestore, *args, **kwargs)
        t = self.make.types
        self._time, self._header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        self._joint_state = t['sensor_msgs/msg/JointState']
        self._pose_stamped = t['geometry_msgs/msg/PoseStamped']
        self._names = list(self.runner.joint_names)
        self._effort = _read_only(np.zeros(len(self._names)))
        # (values, array) of the last position and velocity; (positions, Pose) of the last pose.
        self._position: tuple[list[float], np.ndarray] | None = None
        self._velocity: tuple[list[float], np.ndarray] | None = None
        self._pose: tuple[list[float], Any] | None = None
        # What every marker holds alike: an empty texture and mesh file, lifetime 0.
        empty = _read_only(np.empty(0, np.uint8))
        self._marker_constants = (
            t['sensor_msgs/msg/CompressedImage'](
                header=self._header(stamp=self._time(sec=0, nanosec=0), frame_id=''), format='', data=empty),
            t['visualization_msgs/msg/MeshFile'](filename='', data=empty),
            t['builtin_interfaces/msg/Duration'](sec=0, nanosec=0))

    def tick(self, time_ns: int) -> list[Output]:
        """``RobotCore.tick``, with the markers built by ``marker_message``."""
        described = [] if self._described else [self.description_message()]
        self._described = True
        runner = self.runner
        if runner.step(time_ns * 1e-9) is None:
            return described  # first tick: the node only starts its timing
        outputs = described + self.state_messages(time_ns)
        changes = runner.contact_changes()
        if changes:
            outputs += [self.contact_message(time_ns, change) for change in changes]
        if runner.markers_due(time_ns * 1e-9):
            outputs.append((self.marker_topic, self.marker_message(runner.markers(), time_ns)))
        return outputs

    def marker_message(self, markers: Sequence[Marker], time_ns: int) -> Any:
        """``srl_common.markers.marker_array(markers, time_ns, kit)``, field for field, built
        directly (not a blank marker filled in) and with the parts every marker has alike (the
        lifetime, the empty texture and mesh) built once; one stamp for the array's headers."""
        t = self.make.types
        sec, nanosec = divmod(int(time_ns), 1_000_000_000)
        stamp = self._time(sec=sec, nanosec=nanosec)
        marker_type, point = t['visualization_msgs/msg/Marker'], t['geometry_msgs/msg/Point']
        header = self._header
        pose_type, quaternion = t['geometry_msgs/msg/Pose'], t['geometry_msgs/msg/Quaternion']
        vector, colour_type = t['geometry_msgs/msg/Vector3'], t['std_msgs/msg/ColorRGBA']
        texture, mesh_file, lifetime = self._marker_constants
        messages = []
        for m in markers:
            # The conversions of fill_marker: floats for pose, scale and colour, points as given.
            x, y, z = (float(v) for v in m.position)
            qx, qy, qz, qw = (float(v) for v in m.orientation)
            sx, sy, sz = (float(v) for v in m.scale)
            r, g, b, a = (float(v) for v in m.colour)
            messages.append(marker_type(
                header=header(stamp=stamp, frame_id=m.frame_id), ns=m.namespace, id=int(m.marker_id),
                type=m.kind, action=m.action,
                pose=pose_type(position=point(x=x, y=y, z=z), orientation=quaternion(x=qx, y=qy, z=qz, w=qw)),
                scale=vector(x=sx, y=sy, z=sz), color=colour_type(r=r, g=g, b=b, a=a), lifetime=lifetime,
                frame_locked=False, points=[point(*v) for v in m.points], colors=[], texture_resource='',
                texture=texture, uv_coordinates=[], text=m.text, mesh_resource='', mesh_file=mesh_file,
                mesh_use_embedded_materials=False))
        return t['visualization_msgs/msg/MarkerArray'](markers=messages)

    def state_messages(self, time_ns: int) -> list[Output]:
        robot = self.runner.robot
        position, velocity = robot.position.tolist(), robot.velocity.tolist()
        if self._position is None or self._position[0] != position:
            self._position = position, _read_only(np.array(position, dtype=float))
        if self._velocity is None or self._velocity[0] != velocity:
            self._velocity = velocity, _read_only(np.array(velocity, dtype=float))
        if self._pose is None or self._pose[0] != position:
            self._pose = position, self.pose(self.runner.tool())
        sec, nanosec = divmod(int(time_ns), 1_000_000_000)
        stamp = self._time(sec=sec, nanosec=nanosec)
        joints = self._joint_state(
            header=self._header(stamp=stamp, frame_id=''), name=self._names, position=self._position[1],
            velocity=self._velocity[1], effort=self._effort)
        pose = self._pose_stamped(header=self._header(stamp=stamp, frame_id=self.params.frame_id),
                                  pose=self._pose[1])
        return [(self.joint_topic, joints), (self.pose_topic, pose)]

    def pose(self, tool: tuple[np.ndarray, np.ndarray]) -> Any:
        """A ``geometry_msgs/Pose`` of the runner's ``tool()`` (position, quaternion x y z w)."""
        t = self.make.types
        (x, y, z), (qx, qy, qz, qw) = (np.asarray(a, dtype=float).tolist() for a in tool)
        return t['geometry_msgs/msg/Pose'](
            position=t['geometry_msgs/msg/Point'](x=x, y=y, z=z),
            orientation=t['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw))


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


#: The robot cores by executable (node) name.
ROBOT_CORES: dict[str, type[RobotCore]] = {c.node: c for c in (PandaCore, ExtraFingerCore, PlanarXraCore)}


def robot_description(robot: str, params_files: Sequence[str] = (), node_name: str = '',
                      **overrides: Any) -> str:
    """The URDF the ``robot`` executable (``panda``, ``extra_finger``, ``planar_xra``) publishes
    as node ``node_name`` (default: its own name) with these params files and parameters, e.g.
    for robot_state_publisher's ``robot_description``; ``ValueError`` / ``ParameterError`` for
    an unknown robot or a parameter the node would refuse."""
    if robot not in ROBOT_CORES:
        raise ValueError(f'no robot {robot!r}; the robots are {sorted(ROBOT_CORES)}')
    core = ROBOT_CORES[robot]
    return core.runner_class(core.resolve(params_files, overrides, node_name)).description()
