"""The offline engine trusts no core (every SrlCommand checked as a robot checks it), and
output bags are checked before a run and written whole or not at all."""

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, MessageFactory, SessionBag, check_output_path, write_bag
from srl_common.commands import CommandOutput
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY
from srl_common.offline import make_core, run_cores

STORE = srl_typestore()
MAKE = MessageFactory(STORE)
INT64 = 'std_msgs/msg/Int64'


class ScriptedCore:
    """A core that answers input k with ``commands[k]`` (a lab's own core, not a registered one)."""

    name = 'scripted'
    period_ns = 0

    def __init__(self, commands):
        self.inputs = {'/in': INT64}
        self.outputs = {'/srl/command': 'srl_interfaces/msg/SrlCommand'}
        self.commands = list(commands)

    def receive(self, topic, time_ns, msg):
        command = self.commands[int(msg.data)]
        return [('/srl/command', MAKE.command(command))]

    def tick(self, time_ns):
        return []


def inputs(count):
    return [('/in', 1_000 * k, STORE.types[INT64](data=k)) for k in range(count)]


def command(values, modes, target=None, valid=True):
    extra = {} if target is None else {'target': np.asarray(target, float), 'target_id': 'cube'}
    return CommandOutput.make(0, 'scripted', [f'dof{i}' for i in range(len(values))], modes, values, valid,
                              **extra)


GOOD = [command([0.0, 1.0], [MODE_POSITION, MODE_POSITION]), command([-1.0, 1.0], [MODE_VELOCITY] * 2),
        command([0.5], [MODE_VELOCITY], target=[0.1, 0.2, 0.3])]


def test_commands_inside_their_modes_ranges_pass():
    result = run_cores(inputs(3), [ScriptedCore(GOOD)], STORE, copy_inputs=False)
    assert result.output_counts == {'/srl/command': 3}


@pytest.mark.parametrize(('bad', 'cause'), [
    (command([50.0], [MODE_VELOCITY]), 'range'),          # the v_max = 50
    (command([-0.1], [MODE_POSITION]), 'range'),
    (command([1.0 + 1e-9], [MODE_POSITION]), 'range'),
    (command([np.nan], [MODE_VELOCITY]), 'non_finite'),
    (command([np.nan], [MODE_VELOCITY], valid=False), 'non_finite'),  # a hold carries no NaN either
    (command([np.inf], [MODE_POSITION]), 'non_finite'),
    (command([0.5], [7]), 'mode'),
    (command([0.5], [MODE_VELOCITY], target=[0.0, np.nan, 0.0]), 'non_finite'),
])
def test_the_first_invalid_command_stops_the_run_naming_the_core(bad, cause):
    with pytest.raises(BagError) as error:
        run_cores(inputs(4), [ScriptedCore([GOOD[0], GOOD[1], bad, GOOD[0]])], STORE)
    text = str(error.value)
    assert text.startswith('scripted core wrote an invalid command on /srl/command at 0.000002 s')
    assert f'({cause}:' in text


def test_a_core_that_cannot_start_is_one_bag_error_naming_it(tmp_path):
    empty = tmp_path / 'empty.npz'
    empty.write_bytes(b'')
    refusal = rf'^feedback core: calibration file {empty} is not a valid calibration \(.*EOFError'
    with pytest.raises(BagError, match=refusal):
        make_core('feedback', STORE, range_calibration_file=str(empty))


def test_an_output_path_is_checked_before_anything_is_written(tmp_path):
    bag = tmp_path / 'bag'
    messages = [('/in', INT64, 5, STORE.types[INT64](data=1))]
    write_bag(bag, messages, STORE)
    assert check_output_path(tmp_path / 'new' / 'deeper') == tmp_path / 'new' / 'deeper'
    assert check_output_path(bag, overwrite=True) == bag
    with pytest.raises(BagError, match='exists: choose another output'):
        check_output_path(bag)
    (bag / 'notes.txt').write_text('mine')
    with pytest.raises(BagError, match='is a directory that is not a bag: refusing to replace it'):
        write_bag(bag, messages, STORE, overwrite=True)
    assert (bag / 'notes.txt').read_text() == 'mine'


def test_a_failed_write_leaves_the_earlier_bag_and_no_partial_one(tmp_path):
    bag = tmp_path / 'bag'
    write_bag(bag, [('/in', INT64, 5, STORE.types[INT64](data=1))], STORE)

    def failing():
        yield '/in', INT64, 6, STORE.types[INT64](data=2)
        raise OSError(28, 'No space left on device')

    with pytest.raises(BagError, match='writing the bag failed'):
        write_bag(bag, failing(), STORE, overwrite=True)
    with SessionBag(bag) as reader:
        assert [t for _, t, _ in reader.raw_messages()] == [5]  # the old bag, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']  # no staging directory left
    write_bag(bag, [('/in', INT64, 7, STORE.types[INT64](data=3))], STORE, overwrite=True)
    with SessionBag(bag) as reader:
        assert [t for _, t, _ in reader.raw_messages()] == [7]


def test_an_offline_run_keeps_the_inputs_recorded_qos_and_gives_outputs_their_live_qos(tmp_path, monkeypatch):
    from rosbags.interfaces import QosReliability

    from srl_common import offline, qos

    recorded = [qos.bag_qos(qos.discovered_qos(qos.SENSOR_SUBSCRIPTION))]  # a best-effort source
    assert recorded[0].reliability == QosReliability.BEST_EFFORT
    write_bag(tmp_path / 'in', [(topic, INT64, t, m) for topic, t, m in inputs(3)], STORE,
              offered_qos=lambda topic: recorded)
    monkeypatch.setattr(offline, 'core_factory', lambda name: lambda typestore: ScriptedCore(GOOD))
    offline.run_offline(tmp_path / 'in', tmp_path / 'out', ['scripted'])
    with SessionBag(tmp_path / 'out') as bag:
        assert bag.offered_qos == {'/in': recorded, '/srl/command': qos.live_offered_qos('/srl/command')}
