"""Hypothesis strategies of the messages the nodes take in, for the fuzz suites (tests only).

Each strategy draws a ``srl_common.fuzzing.Draft`` (a rosbags message stamped at delivery)
whose fields are healthy or hostile (``spoilt_fields``); what each field's hostile values are
is in its docstring. Strategies are built once per call (the sub-strategies a draw needs are
made up front, not inside the draw).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cache
from typing import Any

import numpy as np
from hypothesis import strategies as st

from srl_common.fuzzing import (
    NON_FINITE,
    Draft,
    Field,
    Stamp,
    drafts,
    good_arrays,
    good_names,
    header_fields,
    hostile_arrays,
    hostile_float32s,
    hostile_floats,
    hostile_names,
    just,
    spoilt_fields,
    texts,
    types,
    uint,
)


def point(x: float, y: float, z: float, kind: str = 'geometry_msgs/msg/Point') -> Any:
    return types()[kind](x=float(x), y=float(y), z=float(z))


@cache
def point_field(good: st.SearchStrategy[float], kind: str = 'geometry_msgs/msg/Point') -> Field:
    """A Point (or Vector3): ``good`` coordinates, or one to three of them hostile."""
    def build(values: list[float]) -> Any:
        return point(*values, kind)

    def spoil(drawn: tuple[list[float], list[tuple[int, float]]]) -> Any:
        values, replaced = drawn
        return build([dict(replaced).get(k, v) for k, v in enumerate(values)])

    healthy = st.lists(good, min_size=3, max_size=3)
    replaced = st.lists(st.tuples(st.integers(0, 2), hostile_floats()), min_size=1, max_size=3)
    return Field(healthy.map(build), st.tuples(healthy, replaced).map(spoil))


def quaternion(x: float = 0.0, y: float = 0.0, z: float = 0.0, w: float = 1.0) -> Any:
    return types()['geometry_msgs/msg/Quaternion'](x=x, y=y, z=z, w=w)


def pose_fields(position: Any, orientation: Any | None = None) -> dict[str, Any]:
    t = types()
    return {'pose': t['geometry_msgs/msg/Pose'](position=position, orientation=orientation or quaternion())}


def pose_stamped(good: st.SearchStrategy[float], frame_id: str = '',
                 ahead: bool = True) -> st.SearchStrategy[Draft]:
    """A ``PoseStamped``: position as ``point_field`` (the runners read it), orientation unit
    or hostile."""
    orientation = Field(st.just(quaternion()), st.builds(quaternion, *(hostile_floats(),) * 4))

    def pose(draft: Draft) -> Draft:
        body = pose_fields(draft.fields['position'], draft.fields['orientation'])
        return Draft(draft.msgtype, draft.stamp, draft.frame_id, body)

    fields = {'position': point_field(good), 'orientation': orientation}
    return drafts('geometry_msgs/msg/PoseStamped', fields, frame_id, ahead).map(pose)


def joint_states(known: Sequence[str], position: st.SearchStrategy[float],
                 velocity: st.SearchStrategy[float] | None = None,
                 effort: st.SearchStrategy[float] | None = None,
                 extra: Sequence[str] = ('other_joint',)) -> st.SearchStrategy[Draft]:
    """A ``JointState`` meant to carry ``known`` joints (``extra`` ones may come along); a field
    without a good strategy is healthy when empty, velocity and effort may be empty; spoilt:
    names missing, duplicated or unknown, arrays of another length or holding hostile values."""
    known, extra = tuple(known), tuple(extra)
    stamp, frame = header_fields()
    which = spoilt_fields(('stamp', 'frame_id', 'name', 'position', 'velocity', 'effort'))
    names = Field(good_names(known, extra), hostile_names(known))
    goods = {'position': position, 'velocity': velocity, 'effort': effort}

    @cache
    def arrays(key: str, size: int) -> Field:
        good = goods[key]
        if good is None:
            return Field(st.just(np.empty(0)), hostile_arrays(size, hostile_floats()))
        healthy = good_arrays(size, good)
        return Field(healthy if key == 'position' else st.one_of(healthy, st.just(np.empty(0))),
                     hostile_arrays(size, good))

    @st.composite
    def build(draw: Callable) -> Draft:
        spoilt = draw(which)
        body = {'name': names.draw(draw, spoilt, 'name')}
        for key in goods:
            body[key] = arrays(key, len(body['name'])).draw(draw, spoilt, key)
        return Draft('sensor_msgs/msg/JointState', stamp.draw(draw, spoilt, 'stamp'),
                     frame.draw(draw, spoilt, 'frame_id'), body)

    return build()


def calibration_phases(hmi: str, phases: Sequence[str],
                       other_hmis: Sequence[str] = ('ikns', 'emg')) -> st.SearchStrategy[Draft]:
    """A ``CalibrationPhase`` marker of ``hmi``: healthy (one of its ``phases``, index and
    repetition < 10, BEGIN or END) or with any HMI, phase, index, repetition or ``uint8`` event."""
    return drafts('srl_interfaces/msg/CalibrationPhase', {
        'hmi': Field(just(hmi), st.one_of(st.sampled_from(tuple(other_hmis)), texts())),
        'phase': Field(st.sampled_from(tuple(phases)), texts()),
        'index': Field(st.integers(0, 9), uint(32)),
        'repetition': Field(st.integers(0, 2), uint(32)),
        'event': Field(st.sampled_from((0, 1)), uint(8)),
    })


def sample_block_fields(data: np.ndarray, channels: int, samples: int, rate: float, sequence: int,
                        channel_names: Sequence[str] = ()) -> dict[str, Any]:
    return {'sample_rate': float(rate), 'channel_count': int(channels), 'sample_count': int(samples),
            'sequence': int(sequence), 'channel_names': list(channel_names),
            'data': np.asarray(data, dtype=np.float64).reshape(-1)}


@cache
def signals(size: int, amplitude: float, offset: float = 0.0, limit: float | None = None) -> Field:
    """``size`` samples of a sensor signal. Healthy: a sine of up to 2 ``amplitude`` about
    ``offset``; hostile: one whose amplitude is hostile, a constant hostile level, a good sine
    with one hostile sample, any short list (hostile values finite within +-``limit`` when given,
    or not finite). Drawn as a few parameters, not value by value: a block holds hundreds of
    samples."""
    values_of = hostile_floats() if limit is None else st.one_of(
        st.sampled_from((*NON_FINITE, limit, -limit)), st.floats(-limit, limit))
    t = np.arange(size)

    def sine(drawn: tuple[float, int, float]) -> np.ndarray:
        scale, period, phase = drawn
        with np.errstate(all='ignore'):
            return offset + scale * np.sin(2 * np.pi * t / period + phase)

    shape = (st.sampled_from((4, 16, 64, 1024)), st.floats(0.0, 6.3))
    healthy = st.tuples(st.floats(0.0, 2.0 * amplitude), *shape).map(sine)
    scaled = st.tuples(values_of, *shape).map(sine)
    constant = values_of.map(lambda v: np.full(size, v))
    short = st.lists(values_of, max_size=8).map(lambda v: np.array(v, dtype=np.float64))
    options = [scaled, constant, short]
    if size:
        def one_bad(drawn: tuple[np.ndarray, int, float]) -> np.ndarray:
            values, at, value = drawn
            values = values.copy()
            values[at] = value
            return values

        options.append(st.tuples(healthy, st.integers(0, size - 1), values_of).map(one_bad))
    return Field(healthy, st.one_of(*options))


def sample_blocks(channels: int, samples: int, rate: float, amplitude: float, offset: float = 0.0,
                  frame_id: str = '', ahead: bool = True,
                  limit: float | None = None) -> st.SearchStrategy[Draft]:
    """A ``SampleBlock`` meant to be ``samples`` x ``channels`` at ``rate`` (healthy: a ``signals``
    sine, a sequence counter 0..40); spoilt: other counts (0, +-1, the uint32 extremes), a rate
    off or not finite, hostile data (``signals`` with ``limit``), any ``uint64`` sequence, a
    hostile stamp (none ahead of the node clock unless ``ahead``)."""
    stamp, frame = header_fields(frame_id, ahead=ahead)
    which = spoilt_fields(('stamp', 'frame_id', 'sample_count', 'channel_count', 'sample_rate', 'data',
                           'sequence'))
    count = Field(just(samples), uint(32, (samples - 1, samples + 1)))
    width = Field(just(channels), uint(32, (channels - 1, channels + 1)))
    sample_rate = Field(just(rate), st.one_of(st.sampled_from((rate * (1 + 1e-2), rate / 2, 0.0, -rate)),
                                              hostile_floats()))
    sequence = Field(st.integers(0, 40), uint(64, (2**63,)))

    @st.composite
    def build(draw: Callable) -> Draft:
        spoilt = draw(which)
        n, c = count.draw(draw, spoilt, 'sample_count'), width.draw(draw, spoilt, 'channel_count')
        size = n * c if n * c <= 4 * samples * channels else samples * channels
        data = signals(size, amplitude, offset, limit).draw(draw, spoilt, 'data')
        return Draft('srl_interfaces/msg/SampleBlock', stamp.draw(draw, spoilt, 'stamp'),
                     frame.draw(draw, spoilt, 'frame_id'), sample_block_fields(
                         data, c, n, sample_rate.draw(draw, spoilt, 'sample_rate'),
                         sequence.draw(draw, spoilt, 'sequence')))

    return build()


def srl_commands(dofs: Sequence[str], sources: Sequence[str] = ('ikns', 'emg', 'gaze_breath'),
                 ) -> st.SearchStrategy[Draft]:
    """An ``SrlCommand`` meant to drive some of ``dofs`` (healthy: a subset of them in any order,
    modes 0/1, values inside their modes' ranges, valid, confidence in [0, 1], a finite target or
    none); spoilt: names missing, duplicated or unknown, modes of another count or any ``uint8``,
    values out of range or hostile or of another count, ``valid`` false, a hostile confidence,
    target or stamp."""
    dofs = tuple(dofs)
    stamp, frame = header_fields()
    which = spoilt_fields(('stamp', 'frame_id', 'source', 'dof_names', 'dof_modes', 'values', 'valid',
                           'confidence', 'target'))
    names = Field(st.lists(st.sampled_from(dofs), unique=True, min_size=1),
                  hostile_names(dofs, ('unknown', 'other', '')))
    source = Field(st.sampled_from(tuple(sources)), texts())
    confidence = Field(st.floats(0.0, 1.0, width=32), hostile_float32s())
    target = point_field(st.floats(-2.0, 2.0))
    outside = st.one_of(st.floats(1.0, 2.0, exclude_min=True), st.floats(-2.0, -1.0, exclude_max=True))

    @cache
    def sized(n: int) -> tuple[Field, Field, st.SearchStrategy]:
        modes = Field(st.lists(st.sampled_from((0, 1)), min_size=n, max_size=n),
                      st.lists(st.one_of(st.sampled_from((0, 1, 2)), uint(8)), max_size=n + 2))
        within = st.floats(-1.0, 1.0)
        values = Field(good_arrays(n, st.floats(0.0, 1.0)), st.one_of(
            hostile_arrays(n, within), good_arrays(n, within), good_arrays(n, outside)))
        return modes, values, good_arrays(n, st.floats(-1.0, 1.0))

    @st.composite
    def build(draw: Callable) -> Draft:
        spoilt = draw(which)
        dof_names = names.draw(draw, spoilt, 'dof_names')
        n = len(dof_names)
        modes, values, velocities = sized(n)
        dof_modes = modes.draw(draw, spoilt, 'dof_modes')
        numbers = values.draw(draw, spoilt, 'values')
        if 'values' not in spoilt:  # velocity-mode DoFs may be negative
            numbers = np.where([k < len(dof_modes) and dof_modes[k] == 1 for k in range(n)],
                               draw(velocities), numbers)
        return Draft('srl_interfaces/msg/SrlCommand', stamp.draw(draw, spoilt, 'stamp'),
                     frame.draw(draw, spoilt, 'frame_id'), {
                         'source': source.draw(draw, spoilt, 'source'), 'dof_names': dof_names,
                         'dof_modes': np.array(dof_modes, dtype=np.uint8), 'values': numbers,
                         'valid': 'valid' not in spoilt,
                         'confidence': np.float32(confidence.draw(draw, spoilt, 'confidence')),
                         'has_target': draw(st.booleans()), 'target_id': draw(texts()),
                         'target': target.draw(draw, spoilt, 'target')})

    return build()


def good_command(dof_names: Sequence[str], modes: Sequence[int], values: Sequence[float],
                 source: str = 'ikns', stamp: Stamp | None = None,
                 target: Sequence[float] | None = None) -> Draft:
    """A well-formed valid ``SrlCommand`` (stamped with the node clock unless ``stamp``)."""
    return Draft('srl_interfaces/msg/SrlCommand', stamp or Stamp(0), '', {
        'source': source, 'dof_names': list(dof_names), 'dof_modes': np.array(modes, dtype=np.uint8),
        'values': np.array(values, dtype=np.float64), 'valid': True, 'confidence': np.float32(1.0),
        'has_target': target is not None, 'target_id': 'goal' if target is not None else '',
        'target': point(*(target if target is not None else (0.0, 0.0, 0.0)))})

