"""emg_node with real rclpy messages: calibration replayed from phase markers, decoding,
services, bad input reported once per cause, stale input, a calibration file refused at
configure, the lifecycle, and the installed executable (a smoke test). Exact equality with
the offline core is test_emg_offline_live.py's."""

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter

from emg_node.core.calibration_io import save_emg_calibration
from emg_node.core.preprocessing import GridLayout
from emg_node.core.synergies import CalibrationSettings, calibrate
from emg_node.core.synthetic import (
    CalibrationProtocol,
    SyntheticEmg,
    protocol_activations,
    synthetic_synergies,
)
from emg_node.emg_node import EmgNode
from srl_common import qos
from srl_common.conversions import fill_sample_block, set_stamp
from srl_common.node_main import EXIT_BAD_CONFIGURATION
from srl_common.processes import NodeProcess, executable_path, ros_args
from srl_interfaces.msg import CalibrationPhase, SampleBlock, SrlCommand
from srl_interfaces.srv import ComputeCalibration, LoadCalibration, StartCalibration, StopCalibration

sys.path.insert(0, str(Path(__file__).resolve().parent))
from emg_fixtures import FS, LAYOUT, PREPROCESSING, envelope_frames

BASE_NS = 1_000_000_000_000
BLOCK = 64
PROTOCOL = CalibrationProtocol(repetitions=2, hold_s=1.0, ramp_s=0.2, pause_s=0.6, rest_s=2.0)


class Rig:
    """The node under test and a peer node that streams blocks, markers and calls services."""

    def __init__(self, ros_node, **parameters):
        overrides = [Parameter('autostart', value=False), Parameter('nmf_layers', value=10)]
        overrides += [Parameter(k, value=v) for k, v in parameters.items()]
        self.emg = EmgNode(context=ros_node.context, parameter_overrides=overrides)
        self.peer, self.executor, self.spin_until = ros_node.node, ros_node.executor, ros_node.spin_until
        self.executor.add_node(self.emg)
        self.emg.trigger_configure()
        self.emg.trigger_activate()
        self.blocks = self.peer.create_publisher(SampleBlock, 'emg/raw', qos.SENSOR_PUBLICATION)
        self.markers = self.peer.create_publisher(CalibrationPhase, 'srl/calibration/phase',
                                                  qos.CALIBRATION_PHASE)
        self.commands, self.envelopes = [], []
        self.peer.create_subscription(SrlCommand, 'srl/command', self.commands.append, qos.COMMAND)
        self.peer.create_subscription(SampleBlock, 'emg/envelope', self.envelopes.append,
                                      qos.SENSOR_SUBSCRIPTION)
        self.sequence, self.sample = 0, 0
        assert self.spin_until(lambda: self.blocks.get_subscription_count() > 0
                               and self.markers.get_subscription_count() > 0
                               and self.peer.count_publishers('srl/command') > 0)

    def block_message(self, samples, rate=FS, channels=None):
        msg = fill_sample_block(SampleBlock(), samples, rate, self.sequence)
        if channels is not None:
            msg.channel_count = channels
        set_stamp(msg.header.stamp, BASE_NS + round(self.sample * 1e9 / FS))
        return msg

    def send(self, msg, advance=True):
        received = self.emg.runner.blocks_received
        self.blocks.publish(msg)
        assert self.spin_until(lambda: self.emg.runner.blocks_received > received, timeout=20.0), 'block lost'
        if advance:
            self.sequence += 1
            self.sample += int(msg.sample_count)

    def stream(self, raw, markers=()):
        pending = sorted(markers, key=lambda m: m.time_s)
        for start in range(0, raw.shape[0] - BLOCK + 1, BLOCK):
            block_end_s = (self.sample + BLOCK) / FS
            while pending and pending[0].time_s < block_end_s:
                self.mark(pending.pop(0))
            self.send(self.block_message(raw[start:start + BLOCK]))
        for marker in pending:
            self.mark(marker)

    def mark(self, marker):
        msg = CalibrationPhase(hmi=marker.hmi, phase=marker.phase, index=marker.index,
                               repetition=marker.repetition, event=marker.event)
        set_stamp(msg.header.stamp, BASE_NS + round(marker.time_s * 1e9))
        self.markers.publish(msg)
        before = self.marker_state()
        assert self.spin_until(lambda: self.marker_state() not in (None, before)), marker

    def marker_state(self):
        session = self.emg.runner.session
        return None if session is None else (len(session.segments.segments), session.segments.open_phase)

    def call(self, service_type, name, **fields):
        client = self.peer.create_client(service_type, f'/emg_node/{name}')
        assert self.spin_until(client.service_is_ready)
        future = client.call_async(service_type.Request(**fields))
        assert self.spin_until(future.done, timeout=30.0)
        return future.result()

    def settle(self):
        """Wait until every command the node published has arrived."""
        assert self.spin_until(lambda: len(self.commands) == self.emg.commands_published)
        return len(self.commands)

    def close(self):
        self.executor.remove_node(self.emg)
        self.emg.destroy_node()


@pytest.fixture
def rig_factory(ros_node):
    rigs = []

    def make(**parameters):
        rigs.append(Rig(ros_node, **parameters))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


@pytest.fixture(scope='module')
def world():
    synergies = synthetic_synergies(LAYOUT, 2, seed=2)
    return synergies, SyntheticEmg(LAYOUT, synergies, seed=2, flat_channels=(7,))


def hold(dof, direction, seconds=1.5, level=1.0):
    activations = np.zeros((int(seconds * FS), 4))
    activations[:, 2 * dof + direction] = level
    return activations


def test_calibration_replayed_from_phase_markers_then_decoding(rig_factory, world, tmp_path):
    _, generator = world
    path = tmp_path / 'emg_calibration.npz'
    rig = rig_factory(calibration_file=str(path))
    activations, markers = protocol_activations(PROTOCOL, FS)
    rig.stream(generator.generate(activations), markers)
    assert rig.emg.runner.collecting and rig.emg.runner.session.frame_count > 1000
    assert rig.spin_until(lambda: len(rig.commands) > 100)
    assert not any(c.valid for c in rig.commands), 'valid command before calibration'

    result = rig.call(ComputeCalibration, 'compute_calibration')
    assert result.success, result.message
    assert Path(result.calibration_path) == path and path.is_file()
    assert 'excluded_channels:\n- 7' in result.summary

    for dof, direction, sign in ((0, 0, 1.0), (1, 1, -1.0), (0, 1, -1.0)):
        count = rig.settle()
        rig.stream(generator.generate(hold(dof, direction)))
        assert rig.spin_until(lambda c=count: len(rig.commands) >= c + 40)
        last = rig.commands[-20:]
        assert all(c.valid and c.source == 'emg' and list(c.dof_names) == ['dof1', 'dof2'] for c in last)
        values = np.array([c.values for c in last])
        assert (sign * values[:, dof] > 0.5).all(), values[:, dof]
        assert (np.abs(values[:, 1 - dof]) < 0.1).all(), values[:, 1 - dof]
        assert (np.abs(values) <= 1.0).all()
    # Commands carry the time of the newest decoded sample.
    newest_ns = BASE_NS + round((rig.sample - 1) * 1e9 / FS)

    def stamp_ns(command):
        return command.header.stamp.sec * 10**9 + command.header.stamp.nanosec

    assert rig.spin_until(lambda: abs(stamp_ns(rig.commands[-1]) - newest_ns) < 1000)
    assert rig.spin_until(lambda: rig.envelopes)
    assert rig.envelopes[-1].channel_count == 192 and rig.envelopes[-1].sample_rate == FS / 32

    statuses = []
    rig.peer.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
        {v.key: v.value for v in s.values} for s in m.status if s.name == '/emg_node'), qos.DIAGNOSTICS)
    count = rig.settle()
    frames, saturated = rig.emg.runner.frames_decoded, rig.emg.runner.saturated_frames
    rig.stream(generator.generate(hold(0, 0, level=3.0)))   # far beyond the calibrated extreme
    # The decoder's own count (the node's diagnostics report it per 1 s window of its clock).
    decoded = rig.emg.runner.frames_decoded - frames
    assert decoded > 0 and (rig.emg.runner.saturated_frames - saturated) / decoded > 0.5
    assert rig.spin_until(lambda: any('saturation_fraction' in v for v in statuses), timeout=20)
    values = next(v for v in statuses if 'saturation_fraction' in v)
    assert 0.0 <= float(values['saturation_fraction']) <= 1.0 and float(values['input_rate_hz']) >= 0
    assert values['excluded_channels'] == '[7]' and values['dropped_blocks'] == '0'
    last_valid = [c for c in rig.commands if c.valid][-1]
    assert (np.array(last_valid.values) == [1.0, 0.0]).all()
    assert len(rig.commands) > count


@pytest.fixture(scope='module')
def calibration_file(tmp_path_factory, world):
    synergies, _ = world
    frames, phases, indices = envelope_frames(synergies)
    calibration = calibrate(frames, phases, indices, LAYOUT, PREPROCESSING, CalibrationSettings(nmf_layers=5))
    return save_emg_calibration(tmp_path_factory.mktemp('emg') / 'good.npz', calibration), calibration


def test_bad_channels_of_a_13x5_grid_reach_diagnostics_with_their_cause(rig_factory):
    layout = GridLayout(['GR08MM1305'])
    synergies = synthetic_synergies(layout, 2, seed=3)
    generator = SyntheticEmg(layout, synergies, seed=3, emg_spectrum=True,
                             channel_gains={10: 0.03, 30: 5.0}, white_noise_volts={40: 40e-6},
                             line_hum={52: (2e-3, 50.0)})
    rig = rig_factory(electrode_grids=['GR08MM1305'])
    statuses = []
    rig.peer.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
        s for s in m.status if s.name == '/emg_node'), qos.DIAGNOSTICS)
    activations, markers = protocol_activations(PROTOCOL, FS)
    rig.stream(generator.generate(activations), markers)
    result = rig.call(ComputeCalibration, 'compute_calibration')
    assert result.success, result.message
    assert rig.emg.runner.calibration.excluded_channels == [10, 30, 40, 52]
    causes = {'bad_channel_dead': 'dead electrode', 'bad_channel_gain': 'a gain fault',
              'bad_channel_noise': 'noise, not muscle signal', 'bad_channel_line_noise': '50 Hz line noise'}

    def reported():
        if not statuses:
            return False
        values = {v.key: v.value for v in statuses[-1].values}
        return all(f'count.{cause}' in values for cause in causes)

    assert rig.spin_until(reported, timeout=20.0)
    status = statuses[-1]
    values = {v.key: v.value for v in status.values}
    assert values['bad_channels'] == '10: dead, 30: gain, 40: noise, 52: line_noise'
    for words in causes.values():
        assert words in status.message
    assert 'channel 52 (grid 0 GR08MM1305, row 11, col 0)' in status.message


def test_services_start_stop_compute_refuse_and_load(rig_factory, world, calibration_file, tmp_path):
    _, generator = world
    rig = rig_factory(calibrate_from_markers=False)
    started = rig.call(StartCalibration, 'start_calibration', session_label='subject-7')
    assert started.success and 'dof_negative index 1' in started.summary
    activations, markers = protocol_activations(CalibrationProtocol(
        repetitions=1, hold_s=0.5, ramp_s=0.1, pause_s=0.3, rest_s=0.5), FS)
    # Only DoF 0 and rest: DoF 1's phases are missing.
    rig.stream(generator.generate(activations), [m for m in markers if m.index == 0])
    stopped = rig.call(StopCalibration, 'stop_calibration')
    assert stopped.success and 'dof_positive: 1' in stopped.summary
    refused = rig.call(ComputeCalibration, 'compute_calibration', output_path=str(tmp_path / 'x.npz'))
    assert not refused.success and 'dof_positive index 1' in refused.message
    assert not (tmp_path / 'x.npz').exists() and rig.emg.runner.decoder is None

    other_layout = tmp_path / 'two_grids.npz'
    _, calibration = calibration_file
    from dataclasses import replace
    save_emg_calibration(other_layout, replace(calibration, layout=GridLayout(['GR10MM0808', 'GR10MM0808'])))
    wrong = rig.call(LoadCalibration, 'load_calibration', path=str(other_layout))
    assert not wrong.success and 'this node has 3 grid(s)' in wrong.message
    missing = rig.call(LoadCalibration, 'load_calibration', path=str(tmp_path / 'none.npz'))
    assert not missing.success and 'does not exist' in missing.message
    loaded = rig.call(LoadCalibration, 'load_calibration', path=str(calibration_file[0]))
    assert loaded.success and rig.emg.runner.decoder is not None


def test_bad_blocks_leave_the_node_running_and_publish_nothing_invalid(rig_factory, world, calibration_file):
    _, generator = world
    rig = rig_factory(calibration_file=str(calibration_file[0]))
    assert rig.emg.runner.decoder is not None
    good = generator.generate(hold(0, 0, seconds=0.5))
    rig.stream(good)
    nan_block = good[:BLOCK].copy()
    nan_block[3, 9] = np.nan
    count = rig.settle()
    rig.send(rig.block_message(nan_block), advance=False)
    rig.send(rig.block_message(good[:BLOCK, :128], channels=128), advance=False)
    rig.send(rig.block_message(good[:BLOCK], rate=1000.0), advance=False)
    assert rig.spin_until(lambda: len(rig.commands) >= count + 3)
    assert not any(c.valid for c in rig.commands[count:count + 3])
    totals = rig.emg.diagnostics.tracker.total
    assert totals['non_finite'] == totals['channel_count'] == totals['sample_rate'] == 1
    for command in rig.commands:
        assert np.isfinite(command.values).all() and (np.abs(command.values) <= 1.0).all()
    # Still decoding; a sequence gap counts as dropped blocks.
    rig.sequence += 3
    count = rig.settle()
    rig.stream(good[:4 * BLOCK])
    assert rig.spin_until(lambda: len(rig.commands) >= count + 4)
    assert rig.commands[-1].valid and rig.emg.runner.dropped_blocks == 3
    # A replay that restarts (sequence and time back to the start) restarts the filters.
    rig.sequence, rig.sample = 0, 0
    count = rig.settle()
    rig.stream(good[:8 * BLOCK])
    # After the restart the first envelope frame needs a full RMS window (4 blocks) again.
    assert rig.spin_until(lambda: len(rig.commands) == count + 5)
    assert totals['stream_restart'] == 1 and rig.commands[-1].valid and rig.emg.runner.dropped_blocks == 3


def test_a_calibration_file_that_cannot_be_used_fails_configure(ros_node, calibration_file, tmp_path, capfd):
    from dataclasses import replace

    from rclpy.lifecycle import TransitionCallbackReturn
    _, calibration = calibration_file
    hop64 = save_emg_calibration(tmp_path / 'hop64.npz', replace(
        calibration, preprocessing=replace(calibration.preprocessing, rms_hop=64)))
    garbage = tmp_path / 'garbage.npz'
    garbage.write_bytes(b'not a calibration')
    expected = {hop64: 'rms_hop_s = 0.03125 (here 0.015625)', garbage: 'garbage.npz'}
    for path, reason in expected.items():
        node = EmgNode(context=ros_node.context, parameter_overrides=[
            Parameter('autostart', value=False), Parameter('calibration_file', value=str(path))])
        try:
            assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
            assert node.runner.decoder is None
            err = capfd.readouterr().err
            assert 'cannot configure: ' in err and reason in err and 'set calibration_file to another' in err
        finally:
            node.destroy_node()
    # A file that does not exist yet is the one compute_calibration will write: configure succeeds.
    node = EmgNode(context=ros_node.context, parameter_overrides=[
        Parameter('autostart', value=False), Parameter('calibration_file', value=str(tmp_path / 'new.npz'))])
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert 'does not exist yet' in capfd.readouterr().err
    finally:
        node.destroy_node()


def test_a_damaged_calibration_file_fails_configure_naming_the_file_in_the_log_and_diagnostics(
        ros_node, calibration_file, tmp_path, capfd):
    from rclpy.lifecycle import TransitionCallbackReturn

    good = Path(calibration_file[0]).read_bytes()
    for name, data in {'truncated': good[:len(good) // 2], 'empty': b''}.items():
        path = tmp_path / f'{name}.npz'
        path.write_bytes(data)
        statuses = []
        subscription = ros_node.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m, out=statuses: out.extend(m.status), qos.DIAGNOSTICS)
        node = EmgNode(context=ros_node.context, parameter_overrides=[
            Parameter('autostart', value=False), Parameter('calibration_file', value=str(path))])
        ros_node.executor.add_node(node)
        try:
            assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
            err = capfd.readouterr().err
            assert 'cannot configure: ' in err and str(path) in err and 'is not a valid calibration' in err
            assert 're-run the calibration' in err
            message = node.configure_failure.status().message
            assert node.configure_failure.status().level == bytes([2])
            assert 'not configured' in message and str(path) in message
            assert ros_node.spin_until(lambda out=statuses, text=message: any(
                s.name == '/emg_node' and s.message == text for s in out), 10.0)
            path.write_bytes(good)  # repaired: configure again
            assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
            assert node.configure_failure is None and node.runner.decoder is not None
        finally:
            ros_node.executor.remove_node(node)
            node.destroy_node()
            ros_node.node.destroy_subscription(subscription)


def test_stale_input_invalidates_the_command(rig_factory, world, calibration_file):
    _, generator = world
    rig = rig_factory(calibration_file=str(calibration_file[0]), input_timeout=0.1)
    rig.stream(generator.generate(hold(0, 0, seconds=0.5)))
    # Any valid command (the last may already be the hold, if the machine was slow after it).
    assert rig.spin_until(lambda: any(c.valid for c in rig.commands))
    assert rig.spin_until(lambda: not rig.commands[-1].valid, timeout=20.0)
    assert 'stale' in rig.emg.diagnostics.tracker.problems


@pytest.mark.graph
def test_executable_decodes_with_a_calibration_file(ros_node, node_process, world, calibration_file):
    _, generator = world
    params_file = Path(get_package_share_directory('emg_node')) / 'config' / 'emg.yaml'
    node_process('emg_node', 'emg_node', params_file=str(params_file),
                 parameters={'calibration_file': str(calibration_file[0])},
                 ready=lambda: ros_node.wait_for_node('/emg_node', timeout=0.5))
    commands = []
    ros_node.node.create_subscription(SrlCommand, '/srl/command', commands.append, qos.COMMAND)
    publisher = ros_node.node.create_publisher(SampleBlock, '/emg/raw', qos.SENSOR_PUBLICATION)
    assert ros_node.spin_until(lambda: publisher.get_subscription_count() > 0
                               and ros_node.node.count_publishers('/srl/command') > 0, timeout=15)
    raw = generator.generate(hold(0, 0, seconds=1.0))
    # Paced as the amplifier sends them, the recording again and again (stamps and sequence
    # numbers rising) until the process has decoded a valid command: a node process on a loaded
    # machine may drop blocks or take a while (a wait bounded at 60 s, not a bound on speed).
    deadline = time.monotonic() + 60.0
    sequence = 0
    while not any(c.valid for c in commands) and time.monotonic() < deadline:
        start = sequence * BLOCK % (raw.shape[0] - raw.shape[0] % BLOCK)
        msg = fill_sample_block(SampleBlock(), raw[start:start + BLOCK], FS, sequence)
        set_stamp(msg.header.stamp, BASE_NS + round(sequence * BLOCK * 1e9 / FS))
        publisher.publish(msg)
        sequence += 1
        ros_node.spin_for(BLOCK / FS)
    assert any(c.valid for c in commands)
    assert all(c.source == 'emg' and len(c.values) == 2 for c in commands)


def test_executable_refuses_an_rms_hop_that_does_not_divide_the_window(tmp_path):
    proc = NodeProcess([str(executable_path('emg_node', 'emg_node')),
                        *ros_args({'rms_hop_s': 0.03})], tmp_path)
    assert proc.wait(timeout=30) == EXIT_BAD_CONFIGURATION
    assert 'rms_hop_s' in proc.output() and 'Traceback' not in proc.output()


def test_inactive_node_ignores_blocks_and_cleans_up(rig_factory, world):
    from rclpy.lifecycle import TransitionCallbackReturn
    _, generator = world
    rig = rig_factory()
    rig.stream(generator.generate(hold(0, 0, seconds=0.1)))
    received = rig.emg.runner.blocks_received
    assert rig.emg.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    witness = []
    rig.peer.create_subscription(SampleBlock, 'emg/raw', witness.append, qos.SENSOR_SUBSCRIPTION)
    assert rig.spin_until(lambda: rig.blocks.get_subscription_count() >= 2)
    rig.blocks.publish(rig.block_message(generator.generate(hold(0, 0, seconds=0.05))[:BLOCK]))
    # The block reached another subscriber in the same executor; the inactive node ignored it.
    assert rig.spin_until(lambda: witness)
    rig.executor.spin_once(timeout_sec=0.05)
    assert rig.emg.runner.blocks_received == received
    assert rig.emg.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert rig.spin_until(lambda: rig.peer.count_publishers('srl/command') == 0)
