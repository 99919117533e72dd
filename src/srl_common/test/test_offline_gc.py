"""The offline engine defers the cyclic garbage collector while it runs
(``srl_common.offline.deferred_collection``): the outputs are those of the engine run without
it, and the collector's thresholds and frozen objects are as before afterwards, after a
failed run too, and a process's own freeze (the live nodes freeze after start-up) is kept."""

import gc
from pathlib import Path

import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, SessionBag
from srl_common.offline import GC_THRESHOLD, _run_cores, deferred_collection, run_cores

ROOT = Path(__file__).resolve().parents[3]
BAG = ROOT / 'bags' / 'ikns_session'
STORE = srl_typestore()


class EchoCore:
    """Answers each joint state with a Float64 of its first position and ticks at 50 Hz with
    the tick's count; notes the collector's threshold and frozen count it runs under."""

    name = 'echo'
    period_ns = 20_000_000

    def __init__(self):
        self.inputs = {'/human/joint_states': 'sensor_msgs/msg/JointState'}
        self.outputs = {'/echo': 'std_msgs/msg/Float64', '/ticks': 'std_msgs/msg/Float64'}
        self.ticks = 0
        self.seen = set()

    def receive(self, topic, time_ns, msg):
        self.seen.add((gc.get_threshold()[0], gc.get_freeze_count() > 0))
        return [('/echo', STORE.types['std_msgs/msg/Float64'](data=float(msg.position[0])))]

    def tick(self, time_ns):
        self.ticks += 1
        return [('/ticks', STORE.types['std_msgs/msg/Float64'](data=float(self.ticks)))]


class FailingCore(EchoCore):
    def receive(self, topic, time_ns, msg):
        raise BagError('refused')


@pytest.fixture(scope='module')
def messages():
    with SessionBag(BAG, typestore=STORE) as bag:
        return [
            m for m in bag.messages() if m[0] == '/human/joint_states']


def serialised(result):
    return [(topic, msgtype, t, bytes(STORE.serialize_cdr(msg, msgtype)))
            for topic, msgtype, t, msg in result.messages]


def test_outputs_equal_those_of_the_engine_without_deferred_collection(messages):
    thresholds, frozen = gc.get_threshold(), gc.get_freeze_count()
    deferred, plain = EchoCore(), EchoCore()
    a = run_cores(messages, [deferred], STORE)
    assert gc.get_threshold() == thresholds and gc.get_freeze_count() == frozen
    b = _run_cores(messages, [plain], copy_inputs=True)
    assert a.output_counts == b.output_counts and a.input_messages == b.input_messages > 100
    assert a.duration_s == b.duration_s
    assert serialised(a) == serialised(b)
    assert deferred.seen == {(max(GC_THRESHOLD, thresholds[0]), True)}  # it ran deferred
    if frozen == 0:  # the run's outputs joined the oldest generation, not the youngest
        outputs = {id(msg) for _, _, _, msg in a.messages[-10:]}
        assert outputs <= {id(o) for o in gc.get_objects(generation=2)}
    assert plain.seen == {(thresholds[0], frozen > 0)}


def test_a_failed_run_restores_the_collector(messages):
    thresholds, frozen = gc.get_threshold(), gc.get_freeze_count()
    with pytest.raises(BagError, match='refused'):
        run_cores(messages, [FailingCore()], STORE)
    assert gc.get_threshold() == thresholds and gc.get_freeze_count() == frozen


def test_a_process_freeze_is_kept():
    thresholds = gc.get_threshold()
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        with deferred_collection(threshold=2000):
            assert gc.get_threshold() == (max(2000, thresholds[0]), *thresholds[1:])
        assert gc.get_threshold() == thresholds
        assert gc.get_freeze_count() >= frozen  # not unfrozen: the process froze first
    finally:
        gc.unfreeze()
