"""Hypothesis strategies and output checks shared by the packages' fuzz suites (tests only).

The fuzz suites (``src/<pkg>/test/test_<pkg>_fuzz.py``) feed the ROS-free runners hostile
message sequences, built as real rosbags dataclasses of the srl typestore (the fields the
live node reads from an rclpy message, with values each field's ROS type can hold: an
``int32`` sec, a ``uint32`` nanosec up to 2^32 - 1, a ``float32`` confidence; the messages
are in ``srl_common.fuzz_messages``), and check what the runner returns against what may be
published: ``check_command`` (``command_arrays``: finite, inside the modes' ranges; a finite
target; a stamp a ``builtin_interfaces/Time`` can hold) and ``check_finite``.

Each field of a message is drawn healthy or hostile (``Field``, ``spoilt_fields``: none, one
or several spoilt), so sequences reach the code behind every check as well as the checks.

A hostile sequence is a list of ``Event`` s: the node clock advances by ``advance_ns`` (0 to
1.5 s: bursts, gaps beyond every input timeout), then one input arrives. A message's stamp is
a ``Stamp``: an offset from the node clock at delivery (out of order, a little ahead, far
back) or an absolute time (zero, 2038, the int32 extremes, a nanosec field of 10^9 or more).
Every suite runs with ``fuzz_settings`` (``derandomize``, no example database, no deadline):
the same examples on every machine and CI run, no wall-clock dependence. (Importing this module
also stops Hypothesis from mixing constants found in the session's loaded modules into its
draws, which would make a test's examples depend on which other tests were collected.)

Needs ``hypothesis`` (a test requirement); nothing at run time imports this module.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.commands import CommandOutput
from srl_common.conversions import command_arrays

S = 1_000_000_000
INT32_MIN, INT32_MAX, UINT32_MAX = -(2**31), 2**31 - 1, 2**32 - 1
UINT64_MAX = 2**64 - 1
#: 2038-01-01T00:00:00Z, the stamp of the issue's clock glitch.
Y2038_S = 2_145_916_800
#: The node clock's start in the suites (1000 s: a ``use_sim_time`` bag's time base is this small).
T0_NS = 1_000 * S

#: Floats every numeric field is tried with, besides Hypothesis' own (all of float64).
NON_FINITE = (math.nan, math.inf, -math.inf)
EXTREME_FLOATS = (0.0, -0.0, 1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308, 5e-324, 1e-12,
                  -1e-12, 1e12, -1e12, 1.0, -1.0, 0.5, 10.0)
#: Node clock steps between inputs (ns): a burst, 1 ms, a control period, the 0.2-0.25 s input
#: timeouts, a gap of 1.5 s.
ADVANCES_NS = (0, 1_000, 1_000_000, 10_000_000, 20_000_000, 100_000_000, 300_000_000, 1_500_000_000)


def _draw_without_local_constants() -> None:
    """Hypothesis (since 6.131) also draws constants it scrapes from the local modules loaded so
    far; the examples of a derandomized test then depend on what else the session imported (a
    test file run alone and in ``make test`` would see different ones). Its own pool of special
    values stays. (An internal of the pinned hypothesis; skipped where it does not exist.)"""
    from hypothesis.internal.conjecture import providers
    from hypothesis.internal.constants_ast import Constants

    if hasattr(providers, '_get_local_constants'):
        empty = Constants()
        providers._get_local_constants = lambda: empty
        providers.CONSTANTS_CACHE.cache.clear()


_draw_without_local_constants()


def fuzz_settings(max_examples: int) -> settings:
    """Deterministic settings: ``derandomize`` (examples from a hash of the test), no database
    (nothing carried between runs or machines), no deadline (no wall clock)."""
    return settings(max_examples=max_examples, deadline=None, derandomize=True, database=None,
                    print_blob=False, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                             HealthCheck.filter_too_much])


@cache
def factory() -> MessageFactory:
    """Message classes of the srl typestore (ROS 2 Jazzy + srl_interfaces)."""
    return MessageFactory(srl_typestore())


def types() -> dict[str, type]:
    return factory().types


# -- scalars -------------------------------------------------------------------------------
# Factories are cached: a strategy built once is validated once (Hypothesis validates each new
# strategy object at its first draw, which otherwise costs more than the runners under test).

@cache
def hostile_floats() -> st.SearchStrategy[float]:
    """Any float64: NaN or an infinity (a third of the draws), the extremes and subnormals, and
    everything between."""
    return st.one_of(st.sampled_from(NON_FINITE), st.sampled_from(EXTREME_FLOATS),
                     st.floats(allow_nan=True, allow_infinity=True))


@cache
def hostile_float32s() -> st.SearchStrategy[float]:
    """Any value a ``float32`` field holds (NaN, infinities, +-3.4e38, ...)."""
    return st.one_of(st.sampled_from((*NON_FINITE, 0.0, -1.0, 1.0, 3.4028234663852886e38)),
                     st.floats(width=32, allow_nan=True, allow_infinity=True))


def mostly(good: st.SearchStrategy, hostile: st.SearchStrategy) -> st.SearchStrategy:
    """``good`` two times in three, so that sequences reach the code past the checks."""
    return st.one_of(good, good, hostile)


@cache
def uint(bits: int, near: tuple[int, ...] = ()) -> st.SearchStrategy[int]:
    """An unsigned ``bits``-bit field: its extremes, values ``near``, or any."""
    top = 2**bits - 1
    return st.one_of(st.sampled_from((0, 1, top, *(n for n in near if 0 <= n <= top))), st.integers(0, top))


@cache
def texts() -> st.SearchStrategy[str]:
    return st.one_of(st.sampled_from(('', ' ', 'x' * 300, 'é', '\x00')), st.text(max_size=12))


@cache
def just(value: Any) -> st.SearchStrategy:
    return st.just(value)


# -- stamps ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Stamp:
    """A header stamp: ``offset_ns`` from the node clock at delivery, or absolute ``sec`` and
    ``nanosec`` (``offset_ns`` None)."""

    offset_ns: int | None = 0
    sec: int = 0
    nanosec: int = 0

    def at(self, now_ns: int) -> tuple[int, int]:
        """(sec, nanosec) delivered at node time ``now_ns``."""
        if self.offset_ns is None:
            return self.sec, self.nanosec
        return divmod(now_ns + self.offset_ns, S)

    def time(self, now_ns: int) -> Any:
        sec, nanosec = self.at(now_ns)
        return types()['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def absolute(sec: int, nanosec: int) -> Stamp:
    return Stamp(None, sec, nanosec)


@cache
def stamps(near_ns: int = 3 * S, ahead: bool = True) -> st.SearchStrategy[Stamp]:
    """Hostile stamps: absolute extremes (zero, 2038, the int32 ends, a nanosec field of 10^9 or
    more), around the node clock (out of order, a little ahead, seconds back), any absolute
    time; with ``ahead`` false none ahead of the node clock (which starts at ``T0_NS``)."""
    past = (0, 1, -1, INT32_MIN)
    secs = (*past, Y2038_S, INT32_MAX) if ahead else past
    top_s = INT32_MAX if ahead else T0_NS // S - 1
    nanosecs = (0, 999_999_999, S, UINT32_MAX) if ahead else (0, 999_999_999)
    return st.one_of(st.builds(absolute, st.sampled_from(secs), st.sampled_from(nanosecs)),
                     st.integers(-near_ns, near_ns if ahead else 0).map(Stamp),
                     st.builds(absolute, st.integers(INT32_MIN, top_s), st.integers(0, 999_999_999)))


@cache
def good_stamps() -> st.SearchStrategy[Stamp]:
    """Stamps a healthy source sends: now, or a few ms old."""
    return st.integers(-5_000_000, 0).map(Stamp)


# -- fields ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Field:
    """How a message field is drawn when it is left healthy (``good``) and when it is spoilt."""

    good: st.SearchStrategy
    hostile: st.SearchStrategy

    def draw(self, draw: Callable, spoilt: frozenset[str], name: str) -> Any:
        return draw(self.hostile if name in spoilt else self.good)


@cache
def spoilt_fields(names: tuple[str, ...]) -> st.SearchStrategy[frozenset[str]]:
    """Which fields of a message are hostile: none, one, or several (about a third each), so a
    sequence reaches the code behind each check as well as the checks themselves. The header
    stamp, where time jumps come from, is the one field twice as often as any other."""
    names = tuple(sorted(names))
    single = (*names, 'stamp') if 'stamp' in names else names
    return st.one_of(just(frozenset()), st.sampled_from(single).map(lambda n: frozenset((n,))),
                     st.sets(st.sampled_from(names), min_size=1).map(frozenset))


@cache
def header_fields(frame_id: str = '', near_ns: int = 3 * S, ahead: bool = True) -> tuple[Field, Field]:
    """The header's ``stamp`` and ``frame_id`` fields."""
    return Field(good_stamps(), stamps(near_ns, ahead)), Field(just(frame_id), texts())


def drafts(msgtype: str, fields: dict[str, Field], frame_id: str = '', ahead: bool = True,
           ) -> st.SearchStrategy[Draft]:
    """A ``Draft`` of ``msgtype`` whose header and ``fields`` are drawn healthy or hostile
    (``spoilt_fields``)."""
    stamp, frame = header_fields(frame_id, ahead=ahead)
    which = spoilt_fields(('stamp', 'frame_id', *fields))

    @st.composite
    def build(draw: Callable) -> Draft:
        spoilt = draw(which)
        values = {name: f.draw(draw, spoilt, name) for name, f in fields.items()}
        return Draft(msgtype, stamp.draw(draw, spoilt, 'stamp'), frame.draw(draw, spoilt, 'frame_id'), values)

    return build()


def _array(values: list[float]) -> np.ndarray:
    return np.array(values, dtype=np.float64)


@cache
def good_arrays(size: int, elements: st.SearchStrategy[float]) -> st.SearchStrategy[np.ndarray]:
    return st.lists(elements, min_size=size, max_size=size).map(_array)


@cache
def hostile_arrays(size: int, elements: st.SearchStrategy[float]) -> st.SearchStrategy[np.ndarray]:
    """A float64 sequence meant to hold ``size`` values: one of them hostile, all hostile, or
    another length (empty included)."""
    resized = st.lists(mostly(elements, hostile_floats()), max_size=size + 3).filter(lambda v: len(v) != size)
    if not size:
        return resized.map(_array)

    def one_bad(drawn: tuple[list[float], int, float]) -> list[float]:
        values, at, value = drawn
        return [value if k == at else v for k, v in enumerate(values)]

    one = st.tuples(st.lists(elements, min_size=size, max_size=size), st.integers(0, size - 1),
                    hostile_floats()).map(one_bad)
    return st.one_of(one, st.lists(hostile_floats(), min_size=size, max_size=size), resized).map(_array)


def float_arrays(size: int, elements: st.SearchStrategy[float]) -> st.SearchStrategy[np.ndarray]:
    """A float64 sequence field meant to hold ``size`` values: healthy or hostile."""
    return mostly(good_arrays(size, elements), hostile_arrays(size, elements))


@cache
def good_names(known: tuple[str, ...], extra: tuple[str, ...] = ()) -> st.SearchStrategy[list[str]]:
    """``known`` in any order, with names this node does not use mixed in (legitimate)."""
    if not extra:
        return st.permutations(list(known))
    return st.tuples(st.permutations([*known, *extra]), st.sets(st.sampled_from(extra))).map(
        lambda drawn: [n for n in drawn[0] if n not in drawn[1]])


@cache
def hostile_names(known: tuple[str, ...], others: tuple[str, ...] = ('unknown', '')) -> st.SearchStrategy:
    """Names of a message meant to carry ``known``: one missing, one duplicated, or any list of
    known and unknown names (empty included)."""
    any_name = st.one_of(st.sampled_from((*known, *others)), texts())
    anything = st.lists(any_name, max_size=len(known) + 3)
    if not known:
        return anything
    n = len(known)
    order = st.permutations(list(known))
    missing = st.tuples(order, st.integers(0, n - 1)).map(lambda d: d[0][:d[1]] + d[0][d[1] + 1:])
    duplicate = st.tuples(order, st.integers(0, n), st.integers(0, n - 1)).map(
        lambda d: [*d[0][:d[1]], d[0][d[2]], *d[0][d[1]:]])
    return st.one_of(missing, duplicate, anything)


# -- messages and sequences ----------------------------------------------------------------------

@dataclass(frozen=True)
class Draft:
    """A message to deliver: ``msgtype`` with ``header`` stamped by ``stamp`` at delivery."""

    msgtype: str
    stamp: Stamp
    frame_id: str = ''
    fields: dict[str, Any] = field(default_factory=dict)

    def at(self, now_ns: int) -> Any:
        """The rosbags message as delivered at node time ``now_ns``."""
        t = types()
        header = t['std_msgs/msg/Header'](stamp=self.stamp.time(now_ns), frame_id=self.frame_id)
        return t[self.msgtype](header=header, **self.fields)


@dataclass(frozen=True)
class Event:
    """The node clock advances by ``advance_ns``, then ``kind`` arrives (``payload``: a
    ``Draft`` for a message, a bool for a ``std_msgs/Bool``, a name for a call, None for a timer
    tick)."""

    advance_ns: int
    kind: str
    payload: Any = None


def events(inputs: dict[str, st.SearchStrategy], min_size: int = 6, max_size: int = 40,
           advances: st.SearchStrategy[int] | None = None) -> st.SearchStrategy[list[Event]]:
    """A hostile sequence over the runner's ``inputs`` (kind -> strategy of payloads): 6 to 40
    events (about 15 on average), so that one input's state meets the others' inputs.
    Messages come three times as often as ticks, calls and booleans (payloads of few values)."""
    advance = advances if advances is not None else st.sampled_from(ADVANCES_NS)
    kinds = st.sampled_from([kind for kind, payload in sorted(inputs.items())
                             for _ in range(1 if _trivial(payload) else 3)])
    by_kind = {kind: st.builds(Event, advance, just(kind), payload) for kind, payload in inputs.items()}

    @st.composite
    def one(draw: Callable) -> Event:
        return draw(by_kind[draw(kinds)])

    return st.lists(one(), min_size=min_size, max_size=max_size)


def _trivial(strategy: st.SearchStrategy) -> bool:
    return repr(strategy).startswith(('none()', 'just(', 'sampled_from(', 'booleans()'))


# -- output checks ---------------------------------------------------------------------------

def check_stamp_ns(stamp_ns: int, what: str = 'stamp') -> None:
    """A stamp a ``builtin_interfaces/Time`` (int32 sec, nanosec < 10^9) can hold."""
    sec = stamp_ns // S
    assert INT32_MIN <= sec <= INT32_MAX, f'{what} {stamp_ns} ns does not fit builtin_interfaces/Time'


def check_finite(*values: Any, what: str = 'output') -> None:
    for value in values:
        array = np.asarray(value, dtype=np.float64)
        assert np.isfinite(array).all(), f'{what} is not finite: {value!r}'


def check_command(command: CommandOutput) -> None:
    """What a runner publishes on ``srl/command``: the SrlCommand the node writes from it passes
    ``command_arrays`` (equal lengths, known modes, finite values inside their modes' ranges),
    valid or a hold; a finite target and confidence in [0, 1]; a stamp Time can hold."""
    msg = factory().command(command)
    command_arrays(msg)  # raises InvalidMessage (the test fails with its cause)
    assert len(set(command.dof_names)) == len(command.dof_names), f'duplicate DoF in {command}'
    assert math.isfinite(command.confidence) and 0.0 <= command.confidence <= 1.0, command
    if command.target is not None:
        check_finite(command.target, what='command target')
    check_stamp_ns(command.stamp_ns, 'command stamp')
