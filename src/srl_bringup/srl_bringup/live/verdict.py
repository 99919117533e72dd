"""The demo's verdict: per HMI, live against offline, each metric within a stated tolerance
(no rclpy, no bag: it reads the pair reports ``srl_bringup.live.report.evaluate_pair`` writes).

Offline is the reference: the same runner over the same input with no transport and no
timing, so it is what the decoder does by construction. Live runs through DDS between
processes with real timing; timers (threshold updates, stale/hold) fire between other inputs
than offline, so small differences are expected. A tolerance says how much WORSE live may
score than offline and still be "as offline"; better is never a failure. The tolerances
(``TOLERANCES``) and why each has its size are in README ("The demo's verdict"):

* a trial, a target or a pour that offline completes and live does not is never small: the
  count tolerances are 0;
* inputs lost live (offline commands whose stamp never came out live: the sensor topics are
  best effort, as a device's are) may be 2 % of them, spread samples the robots' rate limits
  smooth; more is a transport that cannot keep up, whatever the metrics say;
* continuous measures get the spread that timing alone produces, well below what a lost
  segment or a wrong calibration does (README gives the figures).

``verdict(pairs)`` is ``(ok, lines)``: ``ok`` is False when any check fails, and the lines
say per pair which metric differs, where (trial, time span) and by how much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

#: (hmi, metric) -> how much worse live may be than offline, in the metric's unit.
TOLERANCES: dict[tuple[str, str], float] = {
    ('ikns', '|r(command, true swivel)|'): 0.01,
    ('gaze_breath', 'UR successes'): 0.0,
    ('gaze_breath', 'contact pulses at their contact'): 0.0,
    ('emg', 'targets reached'): 0.0,
    ('emg', 'eq. 6.9 normalised trial time'): 0.05,
    ('ekns', 'pours'): 0.0,
    ('ekns', 'mean pour error [g]'): 2.6,
}
#: Share of the offline commands whose input never came out live (lost on a best-effort
#: sensor topic, as a device's samples can be, or not decoded in time). Measured here: 0-1.1 %
#: in runs where every task metric held, 5.6-11 % in the run that lost a trial and 22 g of pour
#: accuracy; 2 % lies between (README, "The demo's verdict").
LOST_INPUTS_TOLERANCE = 0.02
#: Share of matched commands that may differ from offline, per pair: open-loop decoders
#: (IKNS, EMG, EKNS: a command depends on its input only) differ only where a live timer
#: fires between inputs. The gaze/breath loop closes over the robot (its reach feedback), so
#: one timing difference carries into the later commands: reported, not judged (inf); its
#: trial outcomes are the criterion.
DIFFERING_COMMANDS_TOLERANCE = {'ikns': 0.01, 'emg': 0.01, 'ekns': 0.01, 'gaze_breath': math.inf}


@dataclass(frozen=True)
class Check:
    """One metric live against offline: ``higher_is_better`` says which way is worse."""

    hmi: str
    metric: str
    live: float | None
    offline: float | None
    tolerance: float
    higher_is_better: bool
    where: str = ''  # where they differ (trials, time span), empty when they agree

    @property
    def shortfall(self) -> float:
        """How much worse live is than offline (<= 0: as good or better); inf when live has
        no value and offline has one."""
        if self.offline is None:
            return 0.0
        if self.live is None or (isinstance(self.live, float) and math.isnan(self.live)):
            return math.inf
        return (self.offline - self.live) if self.higher_is_better else (self.live - self.offline)

    @property
    def ok(self) -> bool:
        return self.shortfall <= self.tolerance + 1e-12

    def line(self) -> str:
        def show(value: float | None) -> str:
            return 'none' if value is None else f'{value:.4g}'

        status = 'info' if math.isinf(self.tolerance) else 'ok' if self.ok else 'DIFFERS'
        text = f'{status:<7} {self.metric}: live {show(self.live)}, offline {show(self.offline)}'
        if self.shortfall > 0 and math.isfinite(self.shortfall):
            judged = 'not judged' if math.isinf(self.tolerance) else (
                f'tolerance {self.tolerance:g}' if not self.ok else f'within {self.tolerance:g}')
            text += f' (live worse by {self.shortfall:.4g}, {judged})'
        elif not math.isfinite(self.shortfall):
            text += f' (no live value; tolerance {self.tolerance:g})'
        return text + (f'; {self.where}' if self.where else '')


def _tolerance(hmi: str, metric: str) -> float:
    return TOLERANCES[(hmi, metric)]


def _trials_where(live: list, offline: list, name: str, unit: str = '') -> str:
    """``trial k: live X, offline Y`` for each trial whose value differs (or exists on one side)."""
    parts = []
    for k in range(max(len(live), len(offline))):
        a = live[k] if k < len(live) else None
        b = offline[k] if k < len(offline) else None
        if isinstance(a, float) and isinstance(b, float):
            if abs(a - b) > 1e-9:
                parts.append(f'{name} {k}: live {a:.3g}{unit}, offline {b:.3g}{unit}')
        elif a != b:
            parts.append(f'{name} {k}: live {a}, offline {b}')
    return ', '.join(parts)


def metric_checks(hmi: str, live: dict[str, Any], offline: dict[str, Any]) -> list[Check]:
    """The pair's seed metrics, live against offline (``evaluate_pair``'s ``live``/``offline``)."""
    if hmi == 'ikns':
        metric = '|r(command, true swivel)|'
        return [Check(hmi, metric, abs(live['swivel_correlation']), abs(offline['swivel_correlation']),
                      _tolerance(hmi, metric), True)]
    if hmi == 'gaze_breath':
        metric = 'UR successes'
        where = _trials_where(live.get('outcomes', []), offline.get('outcomes', []), 'trial')
        pulses = 'contact pulses at their contact'
        return [Check(hmi, metric, live['breakdown']['success'], offline['breakdown']['success'],
                      _tolerance(hmi, metric), True, where),
                Check(hmi, pulses, live['display']['pulses_at_their_contact'],
                      offline['display']['pulses_at_their_contact'], _tolerance(hmi, pulses), True)]
    if hmi == 'emg':
        reached, timed = 'targets reached', 'eq. 6.9 normalised trial time'
        where = _trials_where(live.get('trial_times_s', []), offline.get('trial_times_s', []), 'target',
                              ' s')
        return [Check(hmi, reached, live['score'], offline['score'], _tolerance(hmi, reached), True, where),
                # Eq. 6.9: the trial time over its limit, lower is faster.
                Check(hmi, timed, live['normalised_trial_time'], offline['normalised_trial_time'],
                      _tolerance(hmi, timed), False)]
    if hmi == 'ekns':
        pours, error = 'pours', 'mean pour error [g]'
        where = _trials_where(live.get('errors_g', []), offline.get('errors_g', []), 'pour', ' g')
        return [Check(hmi, pours, live['trials'], offline['trials'], _tolerance(hmi, pours), True),
                Check(hmi, error, live['error_mean_g'], offline['error_mean_g'], _tolerance(hmi, error),
                      False, where)]
    raise ValueError(f'no verdict for the HMI {hmi!r}')


def _span(agreement: dict[str, Any], key: str) -> str:
    first, last = agreement.get(f'first_{key}_s'), agreement.get(f'last_{key}_s')
    if first is None:
        return ''
    if last == first:
        return f', at {first:.1f} s of session time'
    return f', between {first:.1f} and {last:.1f} s of session time'


def command_checks(hmi: str, agreement: dict[str, Any]) -> list[Check]:
    """Inputs lost live, and the share of matched commands that differ (``CommandAgreement``)."""
    matched = agreement['identical'] + agreement['differing']
    share = agreement['differing'] / matched if matched else 0.0
    where = lost_where = ''
    if agreement['differing']:
        where = (f"{agreement['differing']} of {matched} differ by up to "
                 f"{agreement['max_abs_difference']:.3g}" + _span(agreement, 'difference'))
    lost = agreement['offline_only'] / agreement['offline'] if agreement['offline'] else 0.0
    if agreement['offline_only']:
        lost_where = (f"{agreement['offline_only']} of {agreement['offline']} inputs"
                      + _span(agreement, 'lost'))
    return [Check(hmi, 'share of inputs lost live', lost, 0.0, LOST_INPUTS_TOLERANCE, False, lost_where),
            Check(hmi, 'share of commands differing', share, 0.0, DIFFERING_COMMANDS_TOLERANCE[hmi], False,
                  where)]


def pair_checks(hmi: str, result: dict[str, Any]) -> list[Check]:
    return [*metric_checks(hmi, result['live'], result['offline']), *command_checks(hmi, result['agreement'])]


def verdict(pairs: dict[str, dict[str, Any]]) -> tuple[bool, list[str]]:
    """``(ok, lines)`` over every pair's checks: ``ok`` only when every check is within its tolerance."""
    ok, lines = True, []
    for hmi, result in pairs.items():
        checks = pair_checks(hmi, result)
        failed = [c for c in checks if not c.ok]
        ok = ok and not failed
        lines.append(f"{result.get('pair', hmi)}: " + ('live as offline' if not failed else
                     f'live differs from offline in {len(failed)} of {len(checks)} checks'))
        lines += [f'    {check.line()}' for check in checks]
    return ok, lines
