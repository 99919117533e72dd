"""Executable ``lsl_inlet``: one LSL stream -> the graph's sensor topic (lifecycle node).

``kind`` picks the topic and message: ``belt`` -> ``breath/belt`` and ``emg`` -> ``emg/raw``
(SampleBlock of ``chunk_size`` samples, row-major S x C), ``gaze`` -> ``gaze/ray`` (GazeRay
per sample; channels origin x y z [m], direction x y z, confidence), ``mocap`` ->
``human/joint_states`` (JointState per sample; one channel per name in ``joint_names``, rad).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from srl_common import qos
from srl_common.conversions import fill_sample_block, set_stamp, to_float64_sequence
from srl_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import declare_autostart
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import ParameterSpec, declare_parameters, read_only_except
from srl_devices.chunking import Block, Chunker
from srl_devices.lsl_config import ensure_lsl_config
from srl_devices.polled_node import PolledNode
from srl_interfaces.msg import GazeRay, SampleBlock

TOPICS = {'belt': ('breath/belt', SampleBlock), 'emg': ('emg/raw', SampleBlock),
          'gaze': ('gaze/ray', GazeRay), 'mocap': ('human/joint_states', JointState)}
GAZE_CHANNELS = 7

SPECS = [
    ParameterSpec('kind', 'emg', 'what the stream is (sets topic and message type)',
                  choices=tuple(TOPICS), read_only=True),
    ParameterSpec('stream_name', '', 'LSL stream name to resolve (empty: any name)'),
    ParameterSpec('stream_type', '', 'LSL stream type to resolve, e.g. EMG, Gaze (empty: any type)'),
    ParameterSpec('channel_count', 192, 'channels the stream must have', '', 1, 4096),
    ParameterSpec('nominal_rate', 2048.0, 'nominal sample rate the stream must declare', 'Hz', 0.1, 100000.0),
    ParameterSpec('rate_tolerance', 0.02, 'accepted relative deviation of declared and measured rates',
                  '', 0.0, 1.0),
    ParameterSpec('chunk_size', 64, 'samples per SampleBlock (belt, emg)', '', 1, 65536),
    ParameterSpec('poll_rate', 200.0, 'rate at which the inlet is read', 'Hz', 1.0, 2000.0),
    ParameterSpec('stream_timeout', 1.0, 'no samples for this long: stream lost, resolve again',
                  's', 0.05, 60.0),
    ParameterSpec('dropout_tolerance', 0.01, 'a step between sample timestamps longer than 1 / nominal_rate '
                  'plus this is a dropout (outlets stamp chunks at push time, with jitter)', 's', 0.0, 10.0),
    ParameterSpec('frame_id', '', 'header.frame_id of the messages (the sensor or gaze frame)'),
    ParameterSpec('joint_names', [], 'joint per channel (mocap)', type=Parameter.Type.STRING_ARRAY),
    ParameterSpec('lsl_config', '', 'liblsl configuration file (empty: LSLAPICFG if set, else the '
                  "package's machine-local lsl_api.cfg)", read_only=True),
]


class LslInletNode(PolledNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('lsl_inlet', **kwargs)
        # Read-only: the inlet is resolved and opened from them.
        p = self.params = declare_parameters(self, read_only_except(SPECS))
        if not (p.stream_name or p.stream_type):
            raise ConfigurationError('lsl_inlet: set stream_name and/or stream_type to choose the LSL stream')
        if p.kind == 'gaze' and p.channel_count != GAZE_CHANNELS:
            raise ConfigurationError(f'lsl_inlet: kind gaze takes {GAZE_CHANNELS} channels (origin xyz, '
                                     f'direction xyz, confidence), channel_count is {p.channel_count}')
        if p.kind == 'mocap' and len(p.joint_names) != p.channel_count:
            raise ConfigurationError(f'lsl_inlet: kind mocap needs one joint name per channel: '
                                     f'{len(p.joint_names)} joint_names, channel_count {p.channel_count}')
        ensure_lsl_config(p.lsl_config)
        declare_autostart(self)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        from srl_devices.lsl_source import LslSource, StreamSpec  # after LSLAPICFG is set

        p = self.params
        self.source = LslSource(StreamSpec(p.stream_name, p.stream_type, p.channel_count, p.nominal_rate,
                                           p.rate_tolerance, p.stream_timeout,
                                           dropout_tolerance=p.dropout_tolerance))
        self.chunker = Chunker(p.chunk_size, p.channel_count)
        self._dropouts = 0
        topic, msg_type = TOPICS[p.kind]
        self.publisher = self.own(self.create_lifecycle_publisher(msg_type, topic, qos.SENSOR_PUBLICATION))
        self.diagnostics = self.own(DiagnosticsReporter(self, hardware_id=p.stream_name or p.stream_type))
        self.diagnostics.set_summary(WARN, f'resolving LSL stream {self.source.spec.predicate()}')
        self.create_poll_timer(p.poll_rate, self._on_timer)
        return TransitionCallbackReturn.SUCCESS

    def release(self) -> None:
        source = getattr(self, 'source', None)
        if source is not None:
            source.close()
        super().release()

    def _on_timer(self) -> None:
        chunk = self.source.poll(self.get_clock().now().nanoseconds)
        self._report()
        if chunk is None:
            return
        if self.params.kind in ('belt', 'emg'):
            gaps = self.source.gap_before(chunk.stamps_ns)
            for block in self.chunker.add(chunk.samples, chunk.stamps_ns, gaps):
                self._publish_block(block)
        elif self.params.kind == 'gaze':
            for sample, stamp in zip(chunk.samples, chunk.stamps_ns.tolist(), strict=False):
                self.publisher.publish(self._gaze(sample, stamp))
        else:
            for sample, stamp in zip(chunk.samples, chunk.stamps_ns.tolist(), strict=False):
                joints = JointState(name=list(self.params.joint_names), position=to_float64_sequence(sample))
                set_stamp(joints.header.stamp, stamp)
                joints.header.frame_id = self.params.frame_id
                self.publisher.publish(joints)

    def _publish_block(self, block: Block) -> None:
        if self.params.kind not in ('belt', 'emg'):
            return
        msg = fill_sample_block(SampleBlock(), block.samples, self.params.nominal_rate, block.sequence)
        set_stamp(msg.header.stamp, block.stamp_ns)
        msg.header.frame_id = self.params.frame_id
        self.publisher.publish(msg)

    def _gaze(self, sample: np.ndarray, stamp: int) -> GazeRay:
        ray = GazeRay()
        set_stamp(ray.header.stamp, stamp)
        ray.header.frame_id = self.params.frame_id
        ray.origin.x, ray.origin.y, ray.origin.z = (float(v) for v in sample[:3])
        ray.direction.x, ray.direction.y, ray.direction.z = (float(v) for v in sample[3:6])
        ray.confidence = float(sample[6]) if np.isfinite(sample[6]) else 0.0
        return ray

    def _report(self) -> None:
        s, d = self.source.status, self.diagnostics
        for event in s.events:
            if event == 'mismatch':
                d.problem('stream_mismatch', s.mismatch, ERROR)
            elif event == 'connected':
                d.resolve('stream_lost')
                self.get_logger().info(f'LSL stream {self.source.spec.predicate()} connected')
            elif event == 'stalled':
                d.problem('no_samples', f'LSL stream {self.source.spec.predicate()} sent nothing for '
                          f'{self.params.stream_timeout} s', WARN)
            elif event == 'resumed':
                d.resolve('no_samples')
                for block in self.chunker.gap():
                    self._publish_block(block)
            else:
                d.problem('stream_lost', f'LSL stream {self.source.spec.predicate()} {event}: '
                          'resolving again', WARN)
                d.resolve('no_samples')
                for block in self.chunker.gap():
                    self._publish_block(block)
        s.events.clear()
        if s.dropouts > self._dropouts:
            d.problem('dropout', f'{s.dropouts} dropouts, {s.samples_lost} samples lost', WARN)
        self._dropouts = s.dropouts
        if np.isfinite(s.measured_rate) and abs(s.drift) > self.params.rate_tolerance:
            d.problem('rate_drift', f'measured rate {s.measured_rate:.2f} Hz drifts {s.drift:+.2%} from '
                      f'{self.params.nominal_rate} Hz', WARN)
        else:
            d.resolve('rate_drift')
        for key in ('connections', 'samples', 'dropouts', 'samples_lost'):
            d.set_value(key, getattr(s, key))
        d.set_value('measured_rate', f'{s.measured_rate:.3f}')
        d.set_value('rate_drift', f'{s.drift:+.4f}')
        if s.connected:
            d.set_summary(OK, f'receiving {self.source.spec.predicate()}')
        elif s.mismatch:
            d.set_summary(ERROR, s.mismatch)
        else:
            d.set_summary(WARN, f'resolving LSL stream {self.source.spec.predicate()}')


main = main_for(LslInletNode)
