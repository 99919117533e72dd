"""The per-message glue of the HD-EMG decoder (no rclpy, no rosbags): the node and the offline
core are thin adapters over ``EmgRunner``, so offline == live by construction.

- ``block(msg, now_ns)``: one ``emg/raw`` SampleBlock (read with ``srl_common.conversions``,
  so an rclpy message and a rosbags one read the same). A refused block (``InvalidMessage``:
  ``empty``, ``shape``, ``channel_count``, ``sample_rate``, ``non_finite``, ``implausible``: a
  sample beyond +-10 V) gives one invalid command stamped with the block's stamp; a block
  stamped more than ``time_jump_tolerance`` ahead of the node clock (``time_future``,
  ``srl_common.input_monitor.check_stamp``) gives one stamped ``now_ns``, and leaves the stream
  as it was, so a clock glitch never locks it. An accepted block goes through the restart rule (a
  sequence that does not increase, or a first-sample stamp more than 1 ms before the end of
  the previous block, is a replay restarting or a clock jump: the filters and the 62.5 ms
  mean restart, with a ``stream_restart`` warning; a sequence gap counts dropped blocks), the
  envelope stream (seed 001 section 6.3; the frames it completes go to a collecting
  calibration session and, with ``publish_envelope``, out as one envelope block stamped with
  its first frame), then the synergy decoder (eqs. 6.4-6.8): one command per block that
  completes a frame, the last frame's velocity stamped with its newest sample, or an invalid
  one while no calibration is in use. Envelope frames or velocities that are not finite (an
  absurd calibration overflowing) are never published: the command is invalid, the filters and
  the mean restart (``non_finite_output``).
- ``tick(now_ns)``: the node's timer (every ``input_timeout / 2``): once no good block came
  for ``input_timeout`` (``srl_common.input_monitor.InputMonitor``, node clock), one invalid
  command stamped ``now_ns`` and a ``stale`` warning; the next good block resolves it.
- ``phase(msg, now_ns)``: a calibration phase marker (hmi ``emg``); with
  ``calibrate_from_markers`` the first BEGIN marker starts a collection (a replayed session).
- Calibration: ``start_calibration`` / ``stop_calibration`` / ``compute_calibration`` /
  ``load_calibration`` are the ``srl_common.calibration_service`` handler (``ValueError``
  refuses); ``compute()`` gives the calibration of the collected session without using it.

Every call returns a ``Step``: commands (``srl_common.commands.CommandOutput``), envelope
blocks, problems to report once per cause, causes resolved, the refusal, log notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from emg_node.core.calibration_io import load_emg_calibration, save_emg_calibration
from emg_node.core.decoder import SynergyDecoder
from emg_node.core.session import HMI, CalibrationSession, EnvelopeStream
from emg_node.core.settings import DOF_NAMES, EmgSettings
from emg_node.core.synergies import CalibrationError, EmgCalibration
from srl_common.calibration_phases import EVENT_BEGIN, PhaseError
from srl_common.commands import CommandOutput
from srl_common.conversions import (
    MODE_VELOCITY,
    InvalidMessage,
    sample_block_to_array,
    set_stamp,
    stamp_to_nanoseconds,
    to_float64_sequence,
)
from srl_common.input_monitor import InputMonitor, check_stamp

SOURCE = 'emg'
#: A block starting this much before the previous block's end is time going backwards
#: (stamps carry rounding of the sample period, well below this).
TIME_BACK_NS = 1_000_000
#: The largest plausible EMG sample (V): surface EMG stays below ~10 mV, amplifier inputs below
#: ~1 V; a block beyond this comes from a broken source or wrong units, never from a muscle.
PLAUSIBLE_EMG_V = 10.0
#: ``sample_block_to_array``'s refusal of a block with NaN or infinite samples (checked here).
NON_FINITE_BLOCK = 'sample block contains NaN or infinite samples'
#: Both DoFs are velocities (``CommandOutput.make``'s conversions, done once).
VELOCITY_MODES = (MODE_VELOCITY,) * len(DOF_NAMES)


@dataclass(frozen=True)
class Problem:
    """A condition to report once per ``cause`` (diagnostics, log)."""

    cause: str
    message: str


@dataclass(frozen=True)
class EnvelopeOutput:
    """One ``emg/envelope`` SampleBlock: ``F x C`` frames at the frame rate."""

    stamp_ns: int  # the first frame's newest sample
    frame_id: str
    frames: np.ndarray
    frame_rate: float
    sequence: int


@dataclass
class Step:
    """What one call produced, in publication order per list."""

    commands: list[CommandOutput] = field(default_factory=list)
    envelopes: list[EnvelopeOutput] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    resolved: list[str] = field(default_factory=list)
    refusal: InvalidMessage | None = None
    notes: list[str] = field(default_factory=list)


def fill_envelope_message(msg: Any, envelope: EnvelopeOutput, numpy_sequences: bool = False) -> Any:
    """Write ``envelope`` into a SampleBlock (rclpy, or rosbags with ``numpy_sequences``)."""
    frames = np.ascontiguousarray(envelope.frames, dtype=np.float64)
    set_stamp(msg.header.stamp, envelope.stamp_ns)
    msg.header.frame_id = envelope.frame_id
    msg.sample_count, msg.channel_count = (int(n) for n in frames.shape)
    msg.sample_rate = float(envelope.frame_rate)
    msg.sequence = int(envelope.sequence)
    msg.channel_names = []
    msg.data = frames.reshape(-1).copy() if numpy_sequences else to_float64_sequence(frames)
    return msg


class EmgRunner:
    """Block checks, restart rule, envelope stream, calibration session and decoder."""

    def __init__(self, settings: EmgSettings, name: str = 'emg_node') -> None:
        self.settings = settings
        self.name = name
        self.stream = EnvelopeStream(settings.layout, settings.preprocessing)
        self.monitor = InputMonitor(settings.input_timeout)
        self.calibration: EmgCalibration | None = None
        self.decoder: SynergyDecoder | None = None
        self.session: CalibrationSession | None = None
        self.collecting = False
        self.refused: dict[str, int] = {}
        self.blocks_received = self.samples_received = self.dropped_blocks = 0
        self.frames_decoded = self.saturated_frames = 0
        self._envelope_sequence = 0
        self._last_sequence: int | None = None
        self._next_stamp_ns: int | None = None

    # -- messages --------------------------------------------------------------------------

    def block(self, msg: Any, now_ns: int) -> Step:
        step = Step()
        self.blocks_received += 1
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        s = self.settings
        try:
            check_stamp(stamp_ns, None, now_ns, round(s.time_jump_tolerance * 1e9), 'emg/raw block')
        except InvalidMessage as error:
            # Not stamped with the block's stamp: a 2038 command would outlive every later one.
            return self._refuse(step, error, now_ns)
        try:
            block = sample_block_to_array(msg, expected_channels=s.layout.channels,
                                          expected_rate=s.sample_rate, rate_tolerance=1e-3, finite=False)
            # Both checks from max x and min x (no temporary): the peak max(max x, -min x) = max |x|
            # is NaN or infinite exactly when a sample is not finite (NaN propagates through numpy's
            # max and min, and a NaN first argument through Python's max); else refused beyond 10 V.
            peak = max(float(block.max()), -float(block.min()))
            if not math.isfinite(peak):
                raise InvalidMessage('non_finite', NON_FINITE_BLOCK)
            if peak > PLAUSIBLE_EMG_V:
                raise InvalidMessage('implausible', f'samples up to {peak:.3g} V, beyond the plausible '
                                     f'{PLAUSIBLE_EMG_V:g} V of EMG (check the source\'s units: volts)')
        except InvalidMessage as error:
            return self._refuse(step, error, stamp_ns)
        self._continuity(int(msg.sequence), stamp_ns, step)
        if self.monitor.received(now_ns, stamp_ns):
            step.resolved.append('stale')
        if self.collecting:
            self.session.add_samples(block)  # the spectra of bad-channel detection
        frames, stamps = self.stream.push(block, stamp_ns)
        self.samples_received += block.shape[0]
        self._next_stamp_ns = stamp_ns + round(block.shape[0] * 1e9 / s.sample_rate)
        if frames.shape[0] == 0:
            return step
        if not np.isfinite(frames).all():
            return self._non_finite(step, int(stamps[-1]), 'envelope')
        if self.collecting and not self.session.add_frames(frames, stamps):
            self.collecting = False
            step.problems.append(Problem('calibration_full', 'calibration session reached max_calibration_s '
                                         f'= {s.max_calibration_s} s: collection stopped'))
        if s.publish_envelope:
            step.envelopes.append(EnvelopeOutput(int(stamps[0]), str(msg.header.frame_id), frames,
                                                 s.frame_rate, self._envelope_sequence))
            self._envelope_sequence += 1
        if self.decoder is None:
            step.commands.append(self.command(int(stamps[-1]), None))
            return step
        with np.errstate(over='ignore', invalid='ignore'):  # an overflow is caught right below
            velocity, saturated = self.decoder.decode_latest(frames)
        if not all(map(math.isfinite, velocity.tolist())):  # (np.isfinite(...).all() of M values)
            return self._non_finite(step, int(stamps[-1]), 'velocity')
        self.frames_decoded += frames.shape[0]
        self.saturated_frames += saturated
        # What command(stamp, velocity) makes of a finite velocity, without its conversions.
        step.commands.append(CommandOutput(int(stamps[-1]), SOURCE, DOF_NAMES, VELOCITY_MODES, velocity,
                                           True))
        return step

    def _refuse(self, step: Step, error: InvalidMessage, stamp_ns: int) -> Step:
        self.refused[error.cause] = self.refused.get(error.cause, 0) + 1
        step.refusal = error
        step.problems.append(Problem(error.cause, f'emg/raw block dropped: {error}'))
        step.commands.append(self.command(stamp_ns, None))
        return step

    def _non_finite(self, step: Step, stamp_ns: int, what: str) -> Step:
        # NaN or infinity in the filters' or the mean's state would stay there: restart both.
        self.stream.reset()
        if self.decoder is not None:
            self.decoder.reset()
        step.problems.append(Problem('non_finite_output', f'the decoded {what} is not finite (the '
                                     'calibration overflows on this input): command invalid, filters '
                                     'restarted; check the calibration\'s tau, c_max and W'))
        step.commands.append(self.command(stamp_ns, None))
        return step

    def _continuity(self, sequence: int, stamp_ns: int, step: Step) -> None:
        """The restart rule: sequence or time going back restarts the filters; gaps count drops."""
        last, expected_ns = self._last_sequence, self._next_stamp_ns
        went_back = last is not None and sequence <= last
        time_back = expected_ns is not None and stamp_ns < expected_ns - TIME_BACK_NS
        if went_back or time_back:
            step.problems.append(Problem('stream_restart', f'emg/raw went back (sequence {last} -> '
                                         f'{sequence}, or time went backwards): filters restarted'))
            self.stream.reset()
            if self.decoder is not None:
                self.decoder.reset()
        elif last is not None and sequence > last + 1:
            self.dropped_blocks += sequence - last - 1
            step.problems.append(Problem('dropped_blocks', f'emg/raw lost {sequence - last - 1} block(s) '
                                         f'before sequence {sequence}'))
        self._last_sequence = sequence

    def tick(self, now_ns: int) -> Step:
        step = Step()
        if self.monitor.check(now_ns):
            age = self.monitor.age_s(now_ns)
            step.problems.append(Problem('stale', f'no good emg/raw block for {age:.2f} s: command invalid'))
            step.commands.append(self.command(now_ns, None))
        return step

    def command(self, stamp_ns: int, velocity: np.ndarray | None) -> CommandOutput:
        # The last guard before publishing: a non-finite velocity is never a valid command.
        valid = velocity is not None and bool(np.isfinite(velocity).all())
        return CommandOutput.make(stamp_ns, SOURCE, DOF_NAMES, [MODE_VELOCITY] * len(DOF_NAMES),
                                  velocity if valid else np.zeros(len(DOF_NAMES)), valid)

    def phase(self, msg: Any, now_ns: int) -> Step:
        step = Step()
        if msg.hmi != HMI:
            return step
        if not self.collecting and self.settings.calibrate_from_markers and msg.event == EVENT_BEGIN:
            # A replayed session: its first marker starts a new collection.
            self._new_session('', now_ns)
            step.notes.append('calibration collection started by a phase marker')
        if self.session is None:
            return step
        try:
            self.session.add_marker(msg, stamp_to_nanoseconds(msg.header.stamp))
        except PhaseError as error:
            step.problems.append(Problem('phase_markers', f'calibration marker refused: {error}'))
        return step

    # -- calibration -----------------------------------------------------------------------

    def _new_session(self, label: str, now_ns: int) -> None:
        max_frames = math.ceil(self.settings.max_calibration_s * self.settings.frame_rate)
        self.session = CalibrationSession(self.settings.layout.channels, max_frames,
                                          label or f'{self.name}@{now_ns}', self.settings.sample_rate)
        self.collecting = True

    def start_calibration(self, session_label: str, now_ns: int = 0) -> tuple[str, dict[str, Any]]:
        self._new_session(session_label, now_ns)
        s = self.settings
        return (f'collecting calibration frames for session {self.session.label}', {
            'phases': s.calibration.phases(),
            'sample_rate_hz': s.sample_rate, 'frame_rate_hz': s.frame_rate,
            'max_seconds': s.max_calibration_s})

    def stop_calibration(self) -> tuple[str, dict[str, Any]]:
        if self.session is None:
            return 'no calibration was started: nothing to stop', {}
        self.collecting = False
        return (f'stopped; {self.session.frame_count} frames kept',
                self.session.summary(self.settings.frame_rate))

    def compute(self) -> EmgCalibration:
        """The calibration of the collected session (collection stops); ``CalibrationError``."""
        if self.session is None:
            raise CalibrationError('no calibration session: call ~/start_calibration (or replay a session '
                                   'with phase markers) while emg/raw streams, then compute')
        self.collecting = False
        s = self.settings
        return self.session.compute(s.layout, s.preprocessing, s.calibration)

    def compute_calibration(self, output_path: str = '') -> tuple[str, dict[str, Any], str]:
        calibration = self.compute()
        path, written = output_path or self.settings.calibration_file, ''
        if path:
            try:
                written = str(save_emg_calibration(path, calibration))
            except OSError as error:
                raise ValueError(f'calibration computed but not saved to {path}: {error}') from None
        self.use(calibration)
        return ('calibration computed and in use' +
                (f', saved to {path}' if path else ' (not saved: no output_path or calibration_file)'),
                calibration.summary(), written)

    def load_calibration(self, path: str = '') -> tuple[str, dict[str, Any]]:
        """Load and use ``path`` (default ``calibration_file``); ``CalibrationFileError`` refuses."""
        path = path or self.settings.calibration_file
        if not path:
            raise ValueError('no path given and calibration_file is empty')
        calibration = load_emg_calibration(path, self.settings.layout, self.settings.preprocessing)
        self.use(calibration)
        return f'loaded {path}', calibration.summary()

    def use(self, calibration: EmgCalibration) -> None:
        self.calibration = calibration
        self.decoder = SynergyDecoder(calibration, self.settings.v_max)
