"""The offline engine queues only the outputs some core consumes (``run_cores``'s ``emit``);
the engine as it was, which queued every output, is kept verbatim below. Over random input
streams and chains of ticking cores (outputs consumed by a later core, by an earlier one, by
the producer itself, and by nobody), both give the same written messages in the same order,
the same counts, the same deliveries to every core (topic, time, message) in the same order."""

import heapq
import itertools

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.offline import BagError, OfflineResult, check_command, deferred_collection, run_cores

STORE = srl_typestore()
FLOAT = STORE.types['std_msgs/msg/Float64']
SRL_COMMAND = 'srl_interfaces/msg/SrlCommand'


def reference_run_cores(messages, cores, typestore, copy_inputs=True):
    with deferred_collection():
        return _reference_run_cores(messages, cores, copy_inputs)


def _reference_run_cores(messages, cores, copy_inputs):  # srl_common.offline._run_cores as it was
    result = OfflineResult()
    consumers = {}
    for core in cores:
        for topic in core.inputs:
            consumers.setdefault(topic, []).append(core)
    msgtypes = {topic: t for core in cores for topic, t in core.outputs.items()}
    checked = {topic for topic, t in msgtypes.items() if t == SRL_COMMAND}
    sequence = itertools.count()
    queue = []
    source = iter(messages)
    first_ns = last_ns = None
    ticks = []
    written = result.messages
    counts = result.output_counts
    push = heapq.heappush

    def pull():
        nonlocal first_ns, last_ns
        item = next(source, None)
        if item is not None:
            topic, time_ns, msg = item[:3]
            push(queue, (time_ns, next(sequence), topic, msg, item[3] if len(item) > 3 else ()))
            first_ns = time_ns if first_ns is None else first_ns
            last_ns = time_ns

    def emit(core, outputs, time_ns):
        for topic, msg in outputs:
            if topic in checked:
                check_command(core, topic, time_ns, msg)
            written.append((topic, msgtypes[topic], time_ns, msg))
            counts[topic] = counts.get(topic, 0) + 1
            push(queue, (time_ns, next(sequence), topic, msg, None))

    def run_tick():
        tick_ns, index = heapq.heappop(ticks)
        core = cores[index]
        push(ticks, (tick_ns + core.period_ns, index))
        emit(core, core.tick(tick_ns), tick_ns)

    pull()
    if first_ns is None:
        raise BagError('the bag has no messages on the topics the cores consume')
    ticks = [(first_ns, index) for index, core in enumerate(cores) if core.period_ns > 0]
    heapq.heapify(ticks)
    input_types = {}
    while queue:
        time_ns, _, topic, msg, record = queue[0]
        if ticks and ticks[0][0] < time_ns:
            run_tick()
            continue
        heapq.heappop(queue)
        if record is not None:
            result.input_messages += 1
            pull()
            if copy_inputs and topic not in msgtypes:
                if record:
                    written.append((topic, record[0], time_ns, record[1]))
                else:
                    msgtype = input_types.get(topic) or type(msg).__msgtype__
                    input_types[topic] = msgtype
                    written.append((topic, msgtype, time_ns, msg))
        for core in consumers.get(topic, ()):
            emit(core, core.receive(topic, time_ns, msg), time_ns)
    while ticks and ticks[0][0] <= last_ns:
        run_tick()
    result.messages.sort(key=lambda m: m[2])
    result.duration_s = (last_ns - first_ns) * 1e-9
    return result


class ToyCore:
    """Consumes ``inputs``; each receive and tick emits on some of ``outputs`` (a seeded choice,
    values from what it saw), so deliveries change what is written."""

    def __init__(self, name, inputs, outputs, period_ns, seed):
        self.name, self.period_ns = name, period_ns
        self.inputs = dict.fromkeys(inputs, 'std_msgs/msg/Float64')
        self.outputs = dict.fromkeys(outputs, 'std_msgs/msg/Float64')
        self.rng = np.random.default_rng(seed)
        self.seen = []
        self.value = 0.0

    def _emit(self):
        chosen = [t for t in self.outputs if self.rng.random() < 0.6]
        return [(t, FLOAT(data=self.value + k)) for k, t in enumerate(chosen)]

    def receive(self, topic, time_ns, msg):
        self.seen.append(('receive', topic, time_ns, msg.data))
        self.value = 0.5 * self.value + msg.data
        return self._emit()

    def tick(self, time_ns):
        self.seen.append(('tick', time_ns))
        self.value += 1.0
        return self._emit()


def chain(seed):
    return [
        ToyCore('a', ['/in/x', '/c/back'], ['/a/used', '/a/unused', '/a/self'], 7_000_000, seed),
        ToyCore('b', ['/a/used', '/in/y'], ['/b/used', '/b/unused'], 10_000_000, seed + 1),
        ToyCore('c', ['/b/used', '/a/self'], ['/c/back', '/c/unused'], 0, seed + 2),
        ToyCore('d', ['/in/y'], ['/d/unused'], 25_000_000, seed + 3),
    ]


def stream(seed):
    rng = np.random.default_rng(seed)
    times = np.sort(rng.integers(0, 3_000_000_000, 300))
    times[10:20] = times[10]  # simultaneous inputs
    return [(str(rng.choice(['/in/x', '/in/y', '/in/z'])), int(t), FLOAT(data=float(rng.normal())))
            for t in times]


@pytest.mark.parametrize('seed', range(8))
@pytest.mark.parametrize('copy_inputs', [True, False])
def test_queueing_only_consumed_outputs_changes_nothing(seed, copy_inputs):
    messages = stream(seed)
    new_cores, old_cores = chain(seed), chain(seed)
    new = run_cores(messages, new_cores, STORE, copy_inputs=copy_inputs)
    old = reference_run_cores(messages, old_cores, STORE, copy_inputs=copy_inputs)
    assert new.output_counts == old.output_counts
    assert new.input_messages == old.input_messages and new.duration_s == old.duration_s
    assert [(t, m, tm, msg.data) for t, m, tm, msg in new.messages] == [
        (t, m, tm, msg.data) for t, m, tm, msg in old.messages]
    for a, b in zip(new_cores, old_cores, strict=True):
        assert a.seen == b.seen
    assert new.output_counts.get('/c/back', 0) > 0 and new.output_counts.get('/a/unused', 0) > 0
