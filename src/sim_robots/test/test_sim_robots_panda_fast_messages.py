"""The Panda's offline state messages (``PandaCore.state_messages``: types looked up once, one
stamp, one list of names) against ``RobotCore.state_messages``, kept verbatim below: every output
of the core over the bundled ViPro session's commands in each mode, equal message by message (the
same topics and times, field values and dtypes, the same CDR bytes)."""

from pathlib import Path

import numpy as np
import pytest

from sim_robots.offline import PandaCore
from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.message_compare import assert_built_alike
from srl_common.offline import run_cores

BAG = Path(__file__).resolve().parents[3] / 'bags' / 'vipro_panda_session'
TYPESTORE = srl_typestore()


class ReferenceCore(PandaCore):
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


MODES = {
    'planar': {'mode': 'planar', 'command_dofs': ['dof1', 'dof2']},
    'joint_velocity': {'mode': 'joint_velocity', 'command_dofs': ['dof1']},
    'cartesian': {'mode': 'cartesian', 'command_dofs': ['dof1', '', 'dof2', '', '', '']},
}


@pytest.mark.parametrize('mode', sorted(MODES))
def test_the_session_gives_the_reference_messages(mode):
    with SessionBag(BAG, topics=['/srl/command']) as reader:
        commands = list(reader.messages())
    commands = [m for m in commands if m[1] - commands[0][1] <= 10e9]  # 10 s of the session
    options = {**MODES[mode], 'control_rate': 100.0}
    new = run_cores(commands, [PandaCore(TYPESTORE, **options)], TYPESTORE, copy_inputs=False)
    old = run_cores(commands, [ReferenceCore(TYPESTORE, **options)], TYPESTORE, copy_inputs=False)
    assert new.output_counts == old.output_counts and new.output_counts['/panda/joint_states'] > 900
    assert len(new.messages) == len(old.messages)
    moved = False
    for (topic, msgtype, time_ns, msg), (o_topic, o_msgtype, o_time, o_msg) in zip(
            new.messages, old.messages, strict=True):
        assert (topic, msgtype, time_ns) == (o_topic, o_msgtype, o_time)
        assert_built_alike(o_msg, msg, f'{topic} at {time_ns}')
        if not isinstance(msg, bytes | str):
            cdr, o_cdr = TYPESTORE.serialize_cdr(msg, msgtype), TYPESTORE.serialize_cdr(o_msg, o_msgtype)
            assert bytes(cdr) == bytes(o_cdr)
        if topic == '/panda/joint_states':
            moved = moved or bool(np.any(msg.velocity != 0.0))
    assert moved
