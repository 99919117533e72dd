"""Offline runs: ROS-free cores over a bag in stamp order, as fast as possible (no DDS).

A core (``OfflineCore``) consumes some topics and produces others, as its node would: it
``receive``s messages and ``tick``s at its node's timer period. The engine merges the bag's
messages and the cores' outputs into one time-ordered stream: a message at time t is
delivered to every core that consumes its topic (an output of one core feeds the next,
e.g. the Panda's joint states feed the feedback), and a core's ticks up to t run before it.
Every output is written, with its log time, to a new MCAP bag (inputs are copied too, as
recorded). Only the topics a core consumes are deserialised; joint-state streams by
``srl_common.fast_decode.JointStateDecoder`` (rosbags' messages, the repeated names decoded
once). Only outputs that some core consumes are queued for delivery.

The engine trusts no core: every ``SrlCommand`` a core produces is checked as a robot checks
it (``srl_common.conversions.command_arrays``: one mode per value, values finite and within
their mode's range; a target, when set, finite), and the first one that fails ends the run
with a ``BagError`` naming the core, the topic and the time; nothing is written. A core that
cannot start (a damaged or foreign calibration file, a bad parameter) is a ``BagError`` too,
and so is an output path that cannot be written, checked before the run.

A core may also define ``prepare(messages)``: given a list (not a stream) of the run's
inputs, ``run_cores`` calls it before the run, so that an open-loop core can compute in
batches what its per-message path would (results equal bit for bit, proven by its tests).

The built-in cores are listed by name in ``CORES`` (a static table, imported on demand).
Messages are rosbags dataclasses of the srl_interfaces typestore.
"""

from __future__ import annotations

import contextlib
import gc
import heapq
import importlib
import itertools
import math
import zipfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from rosbags.typesys.store import Typestore

from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, SessionBag, check_output_path, write_bag
from srl_common.conversions import MODE_RANGES, InvalidMessage, command_arrays
from srl_common.fast_decode import JOINT_STATE, JointStateDecoder
from srl_common.parameters import ParameterError
from srl_common.qos import live_offered_qos

#: ``(topic, message)`` produced by a core at the time of the call.
Output = tuple[str, Any]


class OfflineCore(Protocol):
    """What the engine needs of a core (times in ns on the bag's log-time base)."""

    name: str
    inputs: dict[str, str]  # topic -> message type consumed
    outputs: dict[str, str]  # topic -> message type produced
    period_ns: int  # timer period (0: no timer)

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]: ...

    def tick(self, time_ns: int) -> list[Output]: ...


#: The built-in cores: name -> ``module:factory``, imported when a run asks for the core, so
#: this layer names the packages above it without importing them (no cycle, no import side
#: effects). ``factory(typestore=, **options)`` builds the core; ``run_cores`` takes any object
#: with the ``OfflineCore`` shape, so a lab's own core needs no entry here.
CORES: dict[str, str] = {
    'ikns': 'ikns_node.offline:IknsCore',
    'ekns': 'ikns_node.offline:EknsCore',
    'emg': 'emg_node.offline:EmgCore',
    'gaze_breath': 'gaze_breath_node.offline:GazeBreathCore',
    'gaze_breath_markers': 'srl_bringup.live.gaze_breath_markers:GazeBreathMarkersCore',
    'feedback': 'vibrotactile_node.offline:FeedbackCore',
    'panda': 'sim_robots.offline:PandaCore',
    'extra_finger': 'sim_robots.offline:ExtraFingerCore',
    'planar_xra': 'sim_robots.offline:PlanarXraCore',
}


def registered_cores() -> list[str]:
    return sorted(CORES)


def core_factory(name: str) -> Callable[..., OfflineCore]:
    """The factory of the built-in core ``name``; ``BagError`` naming the known cores otherwise."""
    if name not in CORES:
        raise BagError(f'no offline core {name!r}; known cores: {", ".join(registered_cores())}')
    module, _, attribute = CORES[name].partition(':')
    return getattr(importlib.import_module(module), attribute)


#: What a core's constructor raises for a file it was given that does not read: numpy's npz
#: reader lets BadZipFile and EOFError through for truncated or empty archives.
_FILE_ERRORS = (OSError, EOFError, zipfile.BadZipFile, KeyError)


def make_core(name: str, typestore: Typestore, **options: Any) -> OfflineCore:
    """Build the core ``name``; a configuration it refuses is a ``BagError`` naming the core
    (and the files it was given), a bad parameter a ``ParameterError``."""
    factory = core_factory(name)
    try:
        return factory(typestore=typestore, **options)
    except (BagError, ParameterError):
        raise
    except (ValueError, *_FILE_ERRORS) as error:
        files = _files(options)
        text = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        if not isinstance(error, ValueError):
            text = f'a file it was given does not read ({type(error).__name__}: {text})'
        named = [f'{key} {value}' for key, value in files.items() if str(value) not in text]
        raise BagError(f'{name} core: {text}' + (f' ({", ".join(named)})' if named else '')
                       + ('' if isinstance(error, ValueError) else ': re-run the calibration or fix the path')
                       ) from None


SRL_COMMAND = 'srl_interfaces/msg/SrlCommand'


class InvalidOutput(BagError):
    """A core produced a message no consumer may receive; ``core`` names it."""

    def __init__(self, core: str, message: str) -> None:
        super().__init__(message)
        self.core = core


def _files(options: dict[str, Any]) -> dict[str, Any]:
    """A core's options that name files (``calibration_file``, ``range_calibration_file``, ...)."""
    return {key: value for key, value in options.items() if key.endswith('_file') and value}


def plainly_valid(msg: Any) -> bool:
    """True for a command whose numpy sequences (float64 values, uint8 modes, one per name)
    hold only known modes and values inside their mode's range: what ``command_arrays``
    accepts, checked without its conversions (one command per input message offline). False
    says nothing: ``command_arrays`` then decides (and says why)."""
    values, modes = msg.values, msg.dof_modes
    if not (type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1
            and type(modes) is np.ndarray and modes.dtype == np.uint8 and modes.ndim == 1
            and len(msg.dof_names) == modes.size == values.size):
        return False
    for mode, value in zip(modes.tolist(), values.tolist(), strict=True):
        bounds = MODE_RANGES.get(mode)
        if bounds is None or not bounds[0] <= value <= bounds[1]:  # NaN fails both comparisons
            return False
    return True


def check_command(core: OfflineCore, topic: str, time_ns: int, msg: Any) -> None:
    """Refuse a command no robot may receive: ``BagError`` naming the core (see the module doc)."""
    try:
        if not plainly_valid(msg):
            command_arrays(msg)
        if msg.has_target and not all(math.isfinite(v) for v in (msg.target.x, msg.target.y, msg.target.z)):
            raise InvalidMessage('non_finite', 'command target contains NaN or infinity')
    except InvalidMessage as error:
        name = core.name or type(core).__name__
        raise InvalidOutput(name, f'{name} core wrote an invalid command on {topic} at '
                       f'{time_ns * 1e-9:.6f} s ({error.cause}: {error}); stopped, nothing written: '
                       'check its calibration and parameters') from None


#: Generation-0 threshold of the collector while the engine runs (CPython's default: 700).
GC_THRESHOLD = 1_000_000


@contextlib.contextmanager
def deferred_collection(threshold: int = GC_THRESHOLD):
    """The cyclic garbage collector out of the engine's way, restored afterwards.

    A run keeps every output message (tens of thousands of objects, none of them garbage),
    and each collection of the older generations walks all of them again: about an eighth
    of a gaze/breath + XRA run. ``gc.freeze()`` moves what exists at the start (modules, the
    input messages) out of every collection, and a raised generation-0 threshold makes the
    collector run once per ``threshold`` allocations instead of once per 700; cycles are
    still collected. On leaving, what was frozen here and what the run made join the oldest
    generation (freeze, unfreeze: no young collection walks the run's outputs once more; a
    cycle made in the run waits for the next full collection) and the thresholds are
    restored. A process that had frozen objects itself (the live nodes freeze after start-up)
    keeps its freeze: nothing is unfrozen then.
    """
    thresholds = gc.get_threshold()
    frozen_before = gc.get_freeze_count()
    gc.freeze()
    gc.set_threshold(max(threshold, thresholds[0]), *thresholds[1:])
    try:
        yield
    finally:
        if frozen_before == 0:
            gc.freeze()
            gc.unfreeze()
        gc.set_threshold(*thresholds)


@dataclass
class OfflineResult:
    output_counts: dict[str, int] = field(default_factory=dict)
    input_messages: int = 0
    duration_s: float = 0.0  # bag time covered
    messages: list[tuple[str, str, int, Any]] = field(default_factory=list)


def run_cores(
    messages: Iterable[tuple],
    cores: Sequence[OfflineCore],
    typestore: Typestore,
    copy_inputs: bool = True,
) -> OfflineResult:
    """Run ``cores`` over time-ordered ``(topic, time_ns, msg)``; see the module docstring.

    Ticks run at first_time + k * period up to the last input's time; a tick at the same
    time as a message runs after it (a subscription callback before the timer). An item may
    carry a fourth element, the input's recorded ``(msgtype, CDR bytes)``: a copied input is
    then written as recorded (no serialisation), and its message may be None when no core
    consumes the topic (``SessionBag.messages_and_records``).
    """
    if isinstance(messages, Sequence):
        # A core may look at the whole run first (``prepare``: e.g. batches of an open-loop
        # computation whose results equal its per-message ones); a stream is not held for it.
        for core in cores:
            prepare = getattr(core, 'prepare', None)
            if prepare is not None:
                prepare(messages)
    with deferred_collection():
        return _run_cores(messages, cores, copy_inputs)


def _run_cores(messages: Iterable[tuple], cores: Sequence[OfflineCore], copy_inputs: bool) -> OfflineResult:
    result = OfflineResult()
    consumers: dict[str, list[OfflineCore]] = {}
    for core in cores:
        for topic in core.inputs:
            consumers.setdefault(topic, []).append(core)
    msgtypes = {topic: t for core in cores for topic, t in core.outputs.items()}
    checked = {topic for topic, t in msgtypes.items() if t == SRL_COMMAND}
    sequence = itertools.count()
    # time, order, topic, msg, and for an input its (msgtype, CDR bytes) or () (None: an output)
    queue: list[tuple[int, int, str, Any, Any]] = []
    source = iter(messages)
    first_ns = last_ns = None
    # The cores' next ticks as (time, core index): the earliest (ties: the first core) runs first.
    ticks: list[tuple[int, int]] = []
    written = result.messages
    counts = result.output_counts
    push = heapq.heappush

    def pull() -> None:
        nonlocal first_ns, last_ns
        item = next(source, None)
        if item is not None:
            topic, time_ns, msg = item[:3]
            push(queue, (time_ns, next(sequence), topic, msg, item[3] if len(item) > 3 else ()))
            first_ns = time_ns if first_ns is None else first_ns
            last_ns = time_ns

    def emit(core: OfflineCore, outputs: list[Output], time_ns: int) -> None:
        for topic, msg in outputs:
            if topic in checked:
                check_command(core, topic, time_ns, msg)
            written.append((topic, msgtypes[topic], time_ns, msg))
            counts[topic] = counts.get(topic, 0) + 1
            # Only what a core consumes is queued for delivery: an output nobody consumes would
            # be popped and handed to no one (the robots' joint states, the markers, ...).
            if topic in consumers:
                push(queue, (time_ns, next(sequence), topic, msg, None))

    def run_tick() -> None:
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
    # Last ticks up to (and at) the last input's time.
    while ticks and ticks[0][0] <= last_ns:
        run_tick()
    result.messages.sort(key=lambda m: m[2])
    result.duration_s = (last_ns - first_ns) * 1e-9
    return result


def decoded_records(bag: SessionBag, decoded: frozenset[str]
                    ) -> Iterator[tuple[str, int, Any, tuple[str, bytes]]]:
    """``bag.messages_and_records(decoded)``, with joint-state streams decoded by a
    ``JointStateDecoder`` (rosbags' messages, their repeated names decoded once; a record it
    does not take is the bag's to decode, and to refuse with the bag's error)."""
    decoders: dict[str, JointStateDecoder] = {}
    for connection, time_ns, data in bag.raw_messages():
        topic = connection.topic
        msg = None
        if topic in decoded:
            if connection.msgtype == JOINT_STATE:
                decoder = decoders.get(topic) or decoders.setdefault(topic, JointStateDecoder(bag.typestore))
                try:
                    msg = decoder.decode(data)
                except Exception:  # rosbags' error, reported as the bag reports it
                    msg = bag.decode(connection, data)
            else:
                msg = bag.decode(connection, data)
        yield topic, time_ns, msg, (connection.msgtype, data)


def run_offline(
    bag_path: Path | str,
    output_path: Path | str,
    core_names: Sequence[str],
    options: dict[str, dict[str, Any]] | None = None,
    copy_inputs: bool = True,
    overwrite: bool = False,
) -> OfflineResult:
    """Run the named cores over the bag at ``bag_path`` and write ``output_path`` (MCAP)."""
    check_output_path(output_path, overwrite)  # before the run, not after it
    typestore = srl_typestore()
    cores = [make_core(name, typestore, **(options or {}).get(name, {})) for name in core_names]
    produced = {t for c in cores for t in c.outputs}
    needed = sorted({t for c in cores for t in c.inputs} - produced)
    with SessionBag(bag_path, typestore=typestore) as bag:
        present = {t.name for t in bag.topics}
        if not set(needed) & present:
            raise BagError(
                f'{bag_path}: none of the topics the cores consume ({", ".join(needed)}) is in this bag'
            )
        wanted = sorted(present & set(needed)) + (
            sorted(present - set(needed) - produced) if copy_inputs else []
        )
        selected = bag.select(wanted)
        recorded = selected.offered_qos
        try:
            # Only what a core consumes is deserialised; copies are written as recorded.
            records = decoded_records(selected, frozenset(needed))
            result = run_cores(records, cores, typestore, copy_inputs=copy_inputs)
        except InvalidOutput as error:
            files = _files((options or {}).get(error.core, {}))
            if not files:
                raise
            given = ', '.join(f'{key} {value}' for key, value in files.items())
            raise BagError(f'{error} (it was given {given})') from None
    # Copied inputs keep the QoS recorded with them; the cores' outputs get their live QoS.
    write_bag(output_path, result.messages, typestore, overwrite=overwrite,
              offered_qos=lambda topic: recorded.get(topic) or live_offered_qos(topic))
    return result
