"""emg_node offline (no rclpy node, no DDS): the ``emg`` core and a recorded session's calibration.

``EmgCore`` is what ``emg_node`` does, for ``srl_common.offline``: each ``/emg/raw`` block
through ``EmgRunner.block`` at its log time (the node's clock under ``use_sim_time``), the
runner's ``tick`` every ``input_timeout / 2`` of bag time (the node's timer), the same
outputs: ``/srl/command`` (invalid ones included) and, with ``publish_envelope``,
``/emg/envelope``. Parameters are the node's (``emg_node.parameters.resolve``: defaults,
``params_files`` with ``emg_node`` or ``/**`` keys, ``--set emg.<name>:=<value>``);
``calibration_file`` is required, and a file made with other preprocessing is refused as the
node refuses it.

``calibrate_bag`` recomputes a calibration from a recorded session: its blocks and emg phase
markers through the runner's collection (a session started at the first message), then the
runner's ``compute``; used by ``emg_calibrate`` (``srl calibrate emg``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from emg_node.core.runner import EmgRunner, Problem, Step
from emg_node.core.settings import EmgSettings
from emg_node.core.synergies import EmgCalibration
from emg_node.parameters import resolve
from srl_common.bags import BagError, MessageFactory, SessionBag
from srl_common.offline import Output
from srl_common.parameters import ParameterError

RAW_TOPIC = '/emg/raw'
PHASE_TOPIC = '/srl/calibration/phase'
COMMAND_TOPIC = '/srl/command'
ENVELOPE_TOPIC = '/emg/envelope'
SAMPLE_BLOCK = 'srl_interfaces/msg/SampleBlock'


class EmgCore:
    """``emg_node`` offline: ``/emg/raw`` blocks in, commands (and envelope blocks) out."""

    name = 'emg'

    def __init__(self, typestore: Typestore, params_files: Sequence[str] = (), raw_topic: str = RAW_TOPIC,
                 command_topic: str = COMMAND_TOPIC, envelope_topic: str = ENVELOPE_TOPIC,
                 **overrides: Any) -> None:
        try:
            settings = resolve(list(params_files), overrides)
        except ParameterError as error:
            raise BagError(f'emg core: {error}') from None
        if not settings.calibration_file:
            raise BagError('emg core: no calibration_file: give one with --set emg.calibration_file:=FILE '
                           '(written by `calibrate emg SESSION FILE`)')
        self.runner = EmgRunner(settings)
        try:
            self.runner.load_calibration()
        except ValueError as error:
            raise BagError(f'emg core: {error}') from None
        self.make = MessageFactory(typestore)
        self._block_type = typestore.types[SAMPLE_BLOCK]
        self.command_topic, self.envelope_topic = command_topic, envelope_topic
        self.inputs = {raw_topic: SAMPLE_BLOCK}
        self.outputs = {command_topic: 'srl_interfaces/msg/SrlCommand'}
        if settings.publish_envelope:
            self.outputs[envelope_topic] = SAMPLE_BLOCK
        # rclpy's create_timer(period_s) runs every int(period_s * 1e9) ns: the same ticks.
        self.period_ns = int(float(settings.tick_period_s) * 1_000_000_000)

    @property
    def rejected(self) -> dict[str, int]:
        """Refused blocks per cause."""
        return self.runner.refused

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        return self._outputs(self.runner.block(msg, time_ns))

    def tick(self, time_ns: int) -> list[Output]:
        return self._outputs(self.runner.tick(time_ns))

    def _outputs(self, step: Step) -> list[Output]:
        # The node's publication order: envelope blocks, then commands.
        outputs: list[Output] = []
        for envelope in step.envelopes:
            # fill_envelope_message's fields, given to the constructor (not set on an empty message).
            frames = np.ascontiguousarray(envelope.frames, dtype=np.float64)
            count, channels = frames.shape
            msg = self._block_type(header=self.make.header(envelope.stamp_ns, envelope.frame_id),
                                   sample_rate=float(envelope.frame_rate), channel_count=int(channels),
                                   sample_count=int(count), sequence=int(envelope.sequence), channel_names=[],
                                   data=frames.reshape(-1).copy())
            outputs.append((self.envelope_topic, msg))
        outputs += [(self.command_topic, self.make.command(command)) for command in step.commands]
        return outputs


def calibrate_bag(bag: Path | str, settings: EmgSettings, raw_topic: str = RAW_TOPIC,
                  phase_topic: str = PHASE_TOPIC) -> tuple[EmgCalibration, list[Problem]]:
    """The calibration of a recorded session and the problems met reading it (first per cause).

    Raises ``CalibrationError`` for a session that gives no usable decoder and ``BagError``
    for a bag without ``raw_topic``.
    """
    runner = EmgRunner(settings)
    runner.start_calibration(Path(bag).name)
    problems: dict[str, Problem] = {}
    with SessionBag(bag) as reader:
        present = {topic.name for topic in reader.topics}
    if raw_topic not in present:
        raise BagError(f'{bag}: no {raw_topic} in this bag (topics: {", ".join(sorted(present))}): '
                       'not an EMG session')
    topics = [raw_topic] + ([phase_topic] if phase_topic in present else [])
    with SessionBag(bag, topics=topics) as reader:
        for topic, time_ns, msg in reader.messages():
            step = runner.phase(msg, time_ns) if topic == phase_topic else runner.block(msg, time_ns)
            for problem in step.problems:
                problems.setdefault(problem.cause, problem)
    return runner.compute(), list(problems.values())
