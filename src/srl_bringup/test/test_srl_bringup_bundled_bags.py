"""The bundled bags are their generators' seed 0, compared as a contract on any CPU.

Topics, log times, types, stamps, names and integers must be identical; floats equal within
``srl_common.message_compare``'s tolerance (1e-9 absolute + 1e-9 relative), which is far below
anything physical and far above the last-bit differences of libm, BLAS, numpy's SIMD kernels
and Pinocchio between CPUs. Each comparison is repeated with the regenerated floats moved a few
ulps and by 1e-12 relative, as another machine would compute them; a real change (another seed,
a changed generator parameter) must still fail.
"""

from functools import cache, partial
from pathlib import Path

import numpy as np
import pytest
import yaml

from srl_bringup.subjects import START_NS
from srl_bringup.subjects import emg as generate_emg
from srl_bringup.subjects import gaze_breath as generate_gaze_breath
from srl_bringup.subjects.gaze_breath import BELT_RATE, BELT_TOPIC, belt_signal, gaze_breath_session_messages
from srl_bringup.subjects.ikns import ikns_session_messages
from srl_bringup.subjects.ikns_tasks import SESSIONS, task_session_messages
from srl_bringup.subjects.vipro import CATCH_TOPIC, HAND_TOPIC, TARGET_TOPIC, TRIAL_TOPIC, session_messages
from srl_common.bags import SessionBag
from srl_common.conversions import stamp_to_nanoseconds
from srl_common.message_compare import assert_messages_match, map_floats, ulps_away
from srl_common.qos import live_offered_qos

BAGS = Path(__file__).resolve().parents[3] / 'bags'


#: bundled bag -> (generator of its messages (topic, type, log time, msg), the topics it generates)
GENERATORS = {
    'ikns_session': (ikns_session_messages, ()),
    'gaze_breath_session': (gaze_breath_session_messages, ()),
    # The Panda's response in that bag is the offline Panda core's, tested with the robots; the
    # hand and the trials' timing close the loop over it and the feedback the subject felt.
    'vipro_panda_session': (session_messages, ('/srl/command', TRIAL_TOPIC, TARGET_TOPIC, HAND_TOPIC,
                                               CATCH_TOPIC)),
    **{f'{name}_session': (partial(task_session_messages, name), ()) for name in SESSIONS},
}


@cache
def _bundled(bag: str) -> list:
    with SessionBag(BAGS / bag, topics=GENERATORS[bag][1]) as reader:
        return list(reader.messages())


def _fresh(bag: str, seed: int = 0) -> list:
    generator, topics = GENERATORS[bag]
    return [(topic, t, m) for topic, _, t, m in generator(seed) if not topics or topic in topics]


def _another_cpu(rows, change):
    return [(topic, t, map_floats(m, change)) for topic, t, m in rows]


@pytest.mark.parametrize('bag', sorted(GENERATORS))
def test_the_bundled_bag_is_its_generators_seed_0_on_any_cpu(bag):
    stored, fresh = _bundled(bag), _fresh(bag)
    assert len(stored) > 100
    assert_messages_match(stored, fresh)
    assert_messages_match(stored, _another_cpu(fresh, partial(ulps_away, ulps=4)))
    assert_messages_match(stored, _another_cpu(fresh, lambda v: v * (1.0 + 1e-12)))


@pytest.mark.parametrize('bag', ['ikns_session', 'gaze_breath_session', 'ikns_pouring_session'])
def test_another_seed_fails_the_comparison(bag):
    with pytest.raises(AssertionError, match='messages'):
        assert_messages_match(_bundled(bag), _fresh(bag, seed=1))


@pytest.mark.parametrize(('parameter', 'value'), [('NOISE', 0.0301), ('TIDAL', 1.0 + 1e-6), ('BLOCK', 16)])
def test_a_changed_generator_parameter_fails_the_comparison(monkeypatch, parameter, value):
    monkeypatch.setattr(generate_gaze_breath, parameter, value)
    with pytest.raises(AssertionError, match='messages'):
        assert_messages_match(_bundled('gaze_breath_session'), _fresh('gaze_breath_session'))


def test_a_belt_block_is_stamped_with_its_first_sample_and_logged_with_its_newest():
    # Sample k of the session is at START_NS + k / 512 Hz (SampleBlock.msg: the stamp is the
    # FIRST sample's time); the block is logged when its newest sample has been taken.
    times, belt = belt_signal(0)
    blocks = [(t, m) for topic, t, m in _bundled('gaze_breath_session') if topic == BELT_TOPIC]
    assert len(blocks) > 1000
    period_ns = 1e9 / BELT_RATE
    for log_ns, block in blocks:
        first = int(block.sequence) * int(block.sample_count)
        assert stamp_to_nanoseconds(block.header.stamp) == START_NS + round(first * period_ns)
        assert log_ns == START_NS + round((first + block.sample_count - 1) * period_ns)
        np.testing.assert_allclose(block.data, belt[first:first + block.sample_count], rtol=0, atol=1e-9)
    assert times[1] == 1 / BELT_RATE


def test_an_emg_block_is_stamped_with_its_first_sample_and_logged_with_its_newest():
    rate, blocks = None, []
    for topic, _, log_ns, msg in generate_emg.emg_session_messages(0, short=True):
        if topic == generate_emg.RAW_TOPIC:
            rate = msg.sample_rate
            blocks.append((log_ns, msg))
        if len(blocks) == 40:
            break
    assert rate == 2048.0
    for log_ns, block in blocks:
        first = int(block.sequence) * generate_emg.BLOCK
        assert stamp_to_nanoseconds(block.header.stamp) == START_NS + round(first * 1e9 / rate)
        assert log_ns == START_NS + round((first + generate_emg.BLOCK - 1) * 1e9 / rate)


@pytest.mark.parametrize('bag', sorted(p.name for p in BAGS.iterdir() if (p / 'metadata.yaml').is_file()))
def test_the_bundled_bag_records_the_qos_its_topics_have_live(bag):
    # As `ros2 bag record` of the live graph would: `ros2 bag play` of it then latches
    # /gaze/targets for gaze/breath (metadata.yaml read as plain YAML, not by rosbags).
    with SessionBag(BAGS / bag) as reader:
        offered = reader.offered_qos
    assert offered and all(offered[topic] == live_offered_qos(topic) != [] for topic in offered)
    metadata = yaml.safe_load((BAGS / bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    for entry in metadata['topics_with_message_count']:
        topic = entry['topic_metadata']
        [profile] = topic['offered_qos_profiles']
        name = topic['name']
        latched = name in ('/gaze/targets', '/srl/estop') or name.endswith('/robot_description')
        assert profile['durability'] == ('transient_local' if latched else 'volatile'), topic['name']
        assert profile['reliability'] == 'reliable'
