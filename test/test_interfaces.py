"""srl_interfaces: built from the workspace, and every type survives a trip between processes.

Each message type is filled with non-default values in every field, sent to a second
process (test/helpers/interface_echo.py) over rmw_fastrtps_cpp and compared field by field
with what comes back; each service type is called across processes.
"""

import sys
from pathlib import Path

import pytest

import srl_interfaces.msg
import srl_interfaces.srv
from srl_common.testing import fill_message, message_to_dict

HERE = Path(__file__).resolve().parent
MSG_DIR = HERE.parent / 'src' / 'srl_interfaces' / 'msg'
SRV_DIR = HERE.parent / 'src' / 'srl_interfaces' / 'srv'
MSG_NAMES = sorted(p.stem for p in MSG_DIR.glob('*.msg'))
SRV_NAMES = sorted(p.stem for p in SRV_DIR.glob('*.srv'))


def test_every_interface_file_is_generated():
    assert MSG_NAMES and SRV_NAMES
    for name in MSG_NAMES:
        assert hasattr(srl_interfaces.msg, name), f'{name}.msg was not built'
    for name in SRV_NAMES:
        assert hasattr(srl_interfaces.srv, name), f'{name}.srv was not built'


def test_every_stream_message_has_a_header():
    # Sub-messages carried inside a stream message need none.
    embedded = {'GazeTarget', 'VibrationEvent'}
    for name in MSG_NAMES:
        fields = getattr(srl_interfaces.msg, name).get_fields_and_field_types()
        if name not in embedded:
            assert fields.get('header') == 'std_msgs/Header', f'{name} has no std_msgs/Header'


def test_enum_constants_are_distinct():
    for name in MSG_NAMES:
        msg_type = getattr(srl_interfaces.msg, name)
        groups = {}
        for const in msg_type.__class__.__dict__:
            if const.isupper() and not const.startswith('_'):
                groups.setdefault(const.split('_')[0], []).append(getattr(msg_type, const))
        if name == 'SrlCommand':
            assert groups['MODE'] == [0, 1] and 'SOURCE' in groups
        for prefix, values in groups.items():
            assert len(values) == len(set(values)), f'{name}: {prefix}_* constants repeat'


@pytest.fixture
def interface_echo(ros_node, node_process):
    return node_process.command(
        [sys.executable, str(HERE / 'helpers' / 'interface_echo.py')],
        ready=lambda: ros_node.wait_for_node('/interface_echo', timeout=0.5))


@pytest.mark.graph
def test_every_message_round_trips_between_processes(ros_node, interface_echo):
    received = {}
    publishers = {}
    for name in MSG_NAMES:
        msg_type = getattr(srl_interfaces.msg, name)
        publishers[name] = ros_node.node.create_publisher(msg_type, f'/roundtrip/{name}/in', 10)
        ros_node.node.create_subscription(
            msg_type, f'/roundtrip/{name}/out',
            lambda msg, name=name: received.setdefault(name, msg), 10)
    assert ros_node.spin_until(lambda: all(
        p.get_subscription_count() > 0 and ros_node.node.count_publishers(f'/roundtrip/{n}/out') > 0
        for n, p in publishers.items()), timeout=60), 'echo process did not match every topic'
    sent = {name: fill_message(getattr(srl_interfaces.msg, name), seed=10 * i)
            for i, name in enumerate(MSG_NAMES)}

    def resend_missing() -> bool:
        for name in MSG_NAMES:
            if name not in received:
                publishers[name].publish(sent[name])
        ros_node.spin_for(0.1)
        return len(received) == len(MSG_NAMES)

    assert ros_node.spin_until(resend_missing, timeout=60), \
        f'no echo for {sorted(set(MSG_NAMES) - set(received))}'
    for name in MSG_NAMES:
        assert message_to_dict(received[name]) == message_to_dict(sent[name]), name
        assert received[name] == sent[name], name


@pytest.mark.graph
def test_every_service_answers_across_processes(ros_node, interface_echo):
    for name in SRV_NAMES:
        srv_type = getattr(srl_interfaces.srv, name)
        client = ros_node.node.create_client(srv_type, f'/roundtrip/{name}')
        assert ros_node.spin_until(client.service_is_ready, timeout=60), f'{name} not served'
        request = fill_message(srv_type.Request, seed=3)
        future = client.call_async(request)
        assert ros_node.spin_until(future.done, timeout=30), f'{name}: no response'
        expected = fill_message(srv_type.Response,
                                seed=len(request.get_fields_and_field_types()))
        assert future.result() == expected, name
        assert future.result().message, f'{name} response has a message field with text'
