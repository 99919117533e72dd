"""The offline engine's read path: only the topics a core consumes are deserialised, and copied
inputs are written as recorded (their CDR bytes), so an output bag's copies equal the input
bag's records byte for byte and a run over records gives what a run over messages gives."""

from pathlib import Path

import numpy as np

from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.offline import run_cores, run_offline

ROOT = Path(__file__).resolve().parents[3]
BAG = ROOT / 'bags' / 'ikns_session'
STORE = srl_typestore()


class CountingCore:
    """Answers every joint state with a Float64 of its first position (consumes one topic)."""

    name = 'counting'
    period_ns = 0
    def __init__(self):
        self.inputs = {'/human/joint_states': 'sensor_msgs/msg/JointState'}
        self.outputs = {'/count': 'std_msgs/msg/Float64'}
        self.received = []

    def receive(self, topic, time_ns, msg):
        self.received.append(msg)
        return [('/count', STORE.types['std_msgs/msg/Float64'](data=float(msg.position[0])))]

    def tick(self, time_ns):
        return []


def test_records_decode_only_consumed_topics_and_copy_recorded_bytes():
    with SessionBag(BAG, typestore=STORE) as bag:
        records = list(bag.messages_and_records(frozenset({'/human/joint_states'})))
        raw = [(c.topic, t, bytes(d)) for c, t, d in bag.raw_messages()]
    assert [(topic, t) for topic, t, _, _ in records] == [(topic, t) for topic, t, _ in raw]
    for (topic, _, msg, (_, data)), (_, _, recorded) in zip(records, raw, strict=True):
        assert bytes(data) == recorded
        assert (msg is None) == (topic != '/human/joint_states')
    with SessionBag(BAG, typestore=STORE) as bag:
        messages = list(bag.messages())
    by_records, by_messages = CountingCore(), CountingCore()
    a = run_cores(records, [by_records], STORE)
    b = run_cores(messages, [by_messages], STORE)
    assert a.output_counts == b.output_counts and a.input_messages == b.input_messages
    assert [(t, tm) for t, _, tm, _ in a.messages] == [(t, tm) for t, _, tm, _ in b.messages]
    for (_, msgtype, _, left), (_, _, _, right) in zip(a.messages, b.messages, strict=True):
        if isinstance(left, bytes):  # a copy written as recorded: the same message as re-serialised
            assert left == bytes(STORE.serialize_cdr(right, msgtype))
        else:
            assert left == right
    for left, right in zip(by_records.received, by_messages.received, strict=True):
        np.testing.assert_array_equal(left.position, right.position)


def test_an_offline_run_copies_the_inputs_byte_for_byte(tmp_path):
    out = tmp_path / 'out'
    run_offline(BAG, out, ['ikns'])
    with SessionBag(BAG, typestore=STORE) as bag:
        recorded = [(c.topic, t, bytes(d)) for c, t, d in bag.raw_messages()]
    with SessionBag(out, typestore=STORE) as bag:
        copied = [(c.topic, t, bytes(d)) for c, t, d in bag.raw_messages() if c.topic != '/srl/command']
        assert {t.name for t in bag.topics} == {'/srl/command', *{topic for topic, _, _ in recorded}}
    assert copied == recorded
