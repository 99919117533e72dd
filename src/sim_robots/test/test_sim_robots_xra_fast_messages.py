"""The planar XRA's offline state messages (``PlanarXraCore.state_messages``: floats, reused
arrays and poses), its markers (``marker_message``, built directly) and its memoised contact
update (``PlanarXraRunner.contact_changes``) against the code they replace, kept verbatim below:
every output of the core, over the bundled gaze/breath session closing the loop and over random
command sequences (position and velocity modes, invalid and target-carrying commands, stale
gaps, the e-stop), equal message by message: the same topics and times, the same field values
and dtypes, the same CDR bytes."""

from pathlib import Path

import numpy as np
import pytest

from gaze_breath_node.offline import GazeBreathCore
from sim_robots.core.contacts import KIND_MAKE
from sim_robots.core.robot_runner import OBJECT_TARGET, ContactChange
from sim_robots.core.runners import PlanarXraRunner
from sim_robots.offline import PlanarXraCore
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory, SessionBag
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY
from srl_common.markers import marker_array
from srl_common.message_compare import assert_built_alike
from srl_common.offline import run_cores

BAG = Path(__file__).resolve().parents[3] / 'bags' / 'gaze_breath_session'
TYPESTORE = srl_typestore()


class ReferenceRunner(PlanarXraRunner):
    """``contact_changes`` as it was (the tracker consulted at every tick)."""

    def contact_changes(self):
        targets = list(self.fixed_targets)
        if self.command_target is not None and all(
                t.target_id != self.command_target.target_id for t in targets):
            targets.append(self.command_target)
        position, _ = self.robot.end_effector()
        return [ContactChange(kind == KIND_MAKE, OBJECT_TARGET, target_id, position)
                for kind, target_id in self.tracker.update(position, targets)]


class ReferenceCore(PlanarXraCore):
    """``tick`` and ``state_messages`` as ``RobotCore`` built them (every message from scratch,
    markers by ``srl_common.markers.marker_array``)."""

    runner_class = ReferenceRunner

    def tick(self, time_ns):  # RobotCore.tick, verbatim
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

    def state_messages(self, time_ns):  # RobotCore.state_messages, verbatim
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


def assert_runs_equal(new, old):
    assert new.output_counts == old.output_counts
    assert len(new.messages) == len(old.messages)
    for (topic, msgtype, time_ns, msg), (o_topic, o_msgtype, o_time, o_msg) in zip(
            new.messages, old.messages, strict=True):
        assert (topic, msgtype, time_ns) == (o_topic, o_msgtype, o_time)
        assert_built_alike(msg, o_msg, f'{topic} at {time_ns}')
        if not isinstance(msg, bytes):  # it serialises, to the same length
            assert len(TYPESTORE.serialize_cdr(msg, msgtype)) == len(
                TYPESTORE.serialize_cdr(o_msg, o_msgtype))


def test_gaze_breath_session_closing_the_loop_equals_the_reference():
    with SessionBag(BAG) as reader:
        topics = [t.name for t in reader.topics]
    with SessionBag(BAG, topics=topics) as reader:
        messages = list(reader.messages())
    new = run_cores(messages, [GazeBreathCore(TYPESTORE), PlanarXraCore(TYPESTORE)], TYPESTORE,
                    copy_inputs=False)
    old = run_cores(messages, [GazeBreathCore(TYPESTORE), ReferenceCore(TYPESTORE)], TYPESTORE,
                    copy_inputs=False)
    assert new.output_counts['/planar_xra/contacts'] > 0  # targets reached and left
    assert new.output_counts['/planar_xra/joint_states'] > 5000
    assert_runs_equal(new, old)


def command(make, stamp_ns, rotation, extension, valid=True, modes=(MODE_POSITION, MODE_VELOCITY),
            target=None):
    t = make.types
    return t['srl_interfaces/msg/SrlCommand'](
        header=make.header(stamp_ns, 'chest'), source='gaze_breath', dof_names=['rotation', 'extension'],
        dof_modes=np.array(modes, dtype=np.uint8), values=np.array([rotation, extension]), valid=valid,
        confidence=np.float32(1.0), has_target=target is not None,
        target_id='' if target is None else target[0],
        target=t['geometry_msgs/msg/Point'](**dict(zip('xyz', (0.0, 0.0, 0.0) if target is None
                                                           else target[1], strict=True))))


def random_stream(seed):
    """Commands (some invalid, some with targets near the reach), gaps and e-stops."""
    rng = np.random.default_rng(seed)
    make = MessageFactory(TYPESTORE)
    estop = TYPESTORE.types['std_msgs/msg/Bool']
    messages, t_ns = [], 0
    for _ in range(400):
        t_ns += int(rng.choice([20e6, 50e6, 100e6, 700e6], p=[0.5, 0.3, 0.15, 0.05]))
        kind = rng.random()
        if kind < 0.05:
            messages.append(('/srl/estop', t_ns, estop(data=bool(rng.random() < 0.5))))
            continue
        modes = (MODE_POSITION, MODE_VELOCITY) if rng.random() < 0.6 else (MODE_VELOCITY, MODE_POSITION)
        rotation = float(rng.choice([rng.uniform(0, 1), 0.5, 0.0, 1.0]))
        extension = float(rng.choice([rng.uniform(-1, 1), 0.0, 1.0])) if modes[1] == MODE_VELOCITY else float(
            rng.uniform(0, 1))
        target = None
        if rng.random() < 0.4:
            angle, reach = rng.uniform(-0.3, 0.3), rng.uniform(0.05, 0.45)
            target = (str(rng.choice(['a', 'b', 'command_target'])),
                      (0.10 + reach * np.cos(angle), reach * np.sin(angle), float(rng.choice([0.0, 0.01]))))
        valid = rng.random() > 0.1
        msg = command(make, t_ns, rotation, extension, valid, modes, target)
        messages.append(('/srl/command', t_ns, msg))
    return messages


class EstopXra(PlanarXraCore):
    """The core with ``/srl/estop`` wired as the node wires it (to exercise holds)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.inputs = {**self.inputs, '/srl/estop': 'std_msgs/msg/Bool'}

    def receive(self, topic, time_ns, msg):
        if topic == '/srl/estop':
            self.runner.estop(time_ns * 1e-9, bool(msg.data))
            return []
        return super().receive(topic, time_ns, msg)


class EstopReference(ReferenceCore, EstopXra):
    pass


@pytest.mark.parametrize('seed', range(4))
@pytest.mark.parametrize('options', [
    {},
    {'command_target_radius': 0.05, 'aim_at_command_target': True},
    {'target_ids': ['a', 'b'], 'target_positions': [0.3, 0.0, 0.0, 0.25, 0.1, 0.0],
     'target_radii': [0.05, 0.08], 'command_target_radius': 0.03},
])
def test_random_commands_equal_the_reference(seed, options):
    messages = random_stream(seed)
    new = run_cores(messages, [EstopXra(TYPESTORE, **options)], TYPESTORE, copy_inputs=False)
    old = run_cores(messages, [EstopReference(TYPESTORE, **options)], TYPESTORE, copy_inputs=False)
    assert_runs_equal(new, old)
    if options.get('target_ids'):
        assert new.output_counts.get('/planar_xra/contacts', 0) > 0


def test_shared_arrays_are_read_only():
    core = PlanarXraCore(TYPESTORE)
    core.tick(0)
    core.tick(10_000_000)
    (_, joints), _ = core.state_messages(10_000_000)
    for array in (joints.position, joints.velocity, joints.effort):
        with pytest.raises(ValueError):
            array[0] = 1.0
