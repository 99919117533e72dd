"""``JointStateDecoder`` against rosbags' own deserialiser (``Typestore.deserialize_cdr``), the
code it stands in for: every joint state of the bundled bags, and made-up streams (names that
change, frame ids and names of every length mod 4, empty and unequal sequences, non-ASCII
names, big-endian records, damaged records), decode to equal messages (the same classes, the
same strings, arrays of the same dtype, bytes and writability) or fail with rosbags' error;
``offline.decoded_records`` gives what ``SessionBag.messages_and_records`` gives."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from rosbags.serde import SerdeError

from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, SessionBag
from srl_common.fast_decode import JOINT_STATE, JointStateDecoder
from srl_common.offline import decoded_records

BAGS = Path(__file__).resolve().parents[3] / 'bags'
STORE = srl_typestore()
T = STORE.types


def assert_same(a, b, path='msg'):
    assert type(a) is type(b), path
    if isinstance(a, np.ndarray):
        assert (a.dtype, a.shape, a.tobytes(), a.flags.writeable) == (b.dtype, b.shape, b.tobytes(),
                                                                       b.flags.writeable), path
    elif dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f'{path}.{f.name}')
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for x, y in zip(a, b, strict=True):
            assert_same(x, y, path)
    else:
        assert a == b, path


def decode_both(decoder, rawdata):
    """(fast, reference) results; an error is compared by type and text."""
    try:
        expected = STORE.deserialize_cdr(rawdata, JOINT_STATE)
    except SerdeError as error:
        with pytest.raises(SerdeError) as raised:
            decoder.decode(rawdata)
        assert str(raised.value) == str(error)
        return None
    got = decoder.decode(rawdata)
    assert_same(got, expected)
    return got


@pytest.mark.parametrize('bag, topic', [('ikns_session', '/human/joint_states'),
                                        ('vipro_panda_session', '/panda/joint_states'),
                                        ('ekns_pouring_session', '/human/foot_joint_states')])
def test_bundled_joint_states_decode_as_rosbags_does(bag, topic):
    decoder = JointStateDecoder(STORE)
    count = 0
    with SessionBag(BAGS / bag, topics=[topic]) as reader:
        for _, _, data in reader.raw_messages():
            decode_both(decoder, data)
            count += 1
    assert count > 100 and decoder.fast == count - 1  # all but the first without rosbags


def joint_state(rng, names, frame, sizes, sec=None):
    stamp = T['builtin_interfaces/msg/Time'](sec=int(sec if sec is not None else rng.integers(-2**31, 2**31)),
                                             nanosec=int(rng.integers(0, 10**9)))
    arrays = [rng.normal(size=n) for n in sizes]
    return T[JOINT_STATE](header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=frame), name=list(names),
                          position=arrays[0], velocity=arrays[1], effort=arrays[2])


def test_made_up_streams_decode_as_rosbags_does():
    rng = np.random.default_rng(1)
    decoder = JointStateDecoder(STORE)
    name_sets = [[], ['a'], ['ab', 'abc', 'abcd', 'abcde'], ['élan', 'joint_ü', ''], ['a', 'ab']]
    frames = ['', 'b', 'base', 'base_link', 'ümlaut']
    for _ in range(600):
        names = name_sets[int(rng.integers(len(name_sets)))] if rng.random() < 0.2 else name_sets[2]
        frame = frames[int(rng.integers(len(frames)))] if rng.random() < 0.2 else 'base'
        sizes = [int(rng.choice([0, 1, 4, len(names)])) for _ in range(3)]
        raw = bytes(STORE.serialize_cdr(joint_state(rng, names, frame, sizes), JOINT_STATE))
        decode_both(decoder, raw)
        if rng.random() < 0.1:  # big endian: rosbags decodes it, the decoder hands it over
            decode_both(decoder, bytes(STORE.serialize_cdr(joint_state(rng, names, frame, sizes), JOINT_STATE,
                                                           little_endian=False)))
    assert decoder.fast > 300


def test_damaged_records_fail_as_rosbags_fails():
    rng = np.random.default_rng(2)
    decoder = JointStateDecoder(STORE)
    names = ['shoulder', 'elbow', 'wrist']
    good = bytes(STORE.serialize_cdr(joint_state(rng, names, 'base', [3, 3, 0]), JOINT_STATE))
    decode_both(decoder, good)  # the names are known from here on
    failures = 0
    for cut in range(len(good) - 1, 0, -3):
        failures += decode_both(decoder, good[:cut]) is None
    for extra in (b'\x00' * 4, b'\x00' * 12, b'\x01' * 9):
        failures += decode_both(decoder, good + extra) is None
    body = bytearray(good)
    position_count = good.index(b'\x03\x00\x00\x00', 8 + 4 + 8)  # the first sequence count after names
    for count in (4, 1000, 2**31):
        body[position_count:position_count + 4] = count.to_bytes(4, 'little')
        failures += decode_both(decoder, bytes(body)) is None
    failures += decode_both(decoder, b'\x00\x02' + good[2:]) is None  # unknown encapsulation
    assert failures > 20
    assert_same(decoder.decode(good), STORE.deserialize_cdr(good, JOINT_STATE))  # and on it goes


def test_decoded_records_equal_the_bags_records():
    decoded = frozenset({'/human/joint_states', '/srl/calibration/phase'})
    with SessionBag(BAGS / 'ikns_session', typestore=STORE) as bag:
        expected = list(bag.messages_and_records(decoded))
        got = list(decoded_records(bag, decoded))
    assert len(got) == len(expected) > 3000
    for (topic, time_ns, msg, record), (e_topic, e_time, e_msg, e_record) in zip(got, expected, strict=True):
        assert (topic, time_ns, record[0]) == (e_topic, e_time, e_record[0])
        assert bytes(record[1]) == bytes(e_record[1])
        assert_same(msg, e_msg)


def test_a_damaged_joint_state_is_the_bags_error(tmp_path):
    """A record neither decodes: the run reports it as the bag reports it (BagError)."""

    class Connection:
        topic, msgtype = '/human/joint_states', JOINT_STATE

    class FakeBag:
        typestore = STORE
        path = tmp_path

        def raw_messages(self):
            rng = np.random.default_rng(3)
            good = bytes(STORE.serialize_cdr(joint_state(rng, ['a', 'b'], '', [2, 2, 2]), JOINT_STATE))
            yield Connection, 1, good
            yield Connection, 2, good[:-9]

        decode = SessionBag.decode

    records = decoded_records(FakeBag(), frozenset({'/human/joint_states'}))
    assert next(records)[2].name == ['a', 'b']
    with pytest.raises(BagError, match='does not decode'):
        next(records)
