"""The demo's offline stage: the bundled virtual-subject sessions through the real decoders,
robots and metrics (no DDS), by the same commands a user runs (``python -m srl_bringup``).

* IKNS (seed 000): calibrate from ``bags/ikns_session``'s phase markers, decode its trial
  offline with the radius mapping;
* gaze + respiration (seed 002): ``bags/gaze_breath_session`` through ``gaze_breath`` and the
  ``planar_xra`` simulator, scored as UR trials (success, NE / TE / WE);
* ViPro (seed 001, chapter 7): ``bags/vipro_panda_session`` scored as normalised position error.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass
class StageResult:
    """One offline stage: what it reports, and the log of its commands on failure."""

    name: str
    ok: bool
    summary: str
    log: str = ''


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'srl_bringup', *args], capture_output=True,
                          text=True, timeout=300)


def _stage(name: str, steps: list[list[str]], summarise) -> StageResult:
    log = ''
    for step in steps:
        done = _run(*step)
        log += f'$ srl_bringup {" ".join(step)}\n{done.stdout}{done.stderr}'
        if done.returncode != 0:
            return StageResult(name, False, f'failed: srl_bringup {step[0]} exited {done.returncode}',
                               log)
    return StageResult(name, True, summarise(log), log)


def run_sessions(bags: Path, out: Path) -> list[StageResult]:
    """Run the three offline stages over the bundled bags; outputs under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    calibration = out / 'ikns_calibration.npz'

    def ikns_summary(log: str) -> str:
        lines = [line.removeprefix('calibrate: ') for line in log.splitlines()
                 if line.startswith(('calibrate: clusters', 'calibrate: PC1'))]
        decoded = [line for line in log.splitlines() if line.startswith('offline:')]
        return '; '.join(lines + [d.split('; wrote')[0].removeprefix('offline: ') for d in decoded])

    def ur_summary(_: str) -> str:
        summary = json.loads((out / 'ur_evaluation' / 'ur.json').read_text())['summary']
        b = summary['breakdown']
        return (f"{b['success']}/{summary['trials']} UR trials succeeded (NE {b['NE']}, TE {b['TE']}, "
                f"WE {b['WE']}), mean execution time {summary['execution_time_mean_s']:.2f} s")

    def vipro_summary(_: str) -> str:
        summary = json.loads((out / 'vipro_evaluation' / 'vipro.json').read_text())['summary']
        return (f"{summary['trials']} trials, normalised position error "
                f"{summary['normalised_position_error_mean']:.2f} +- "
                f"{summary['normalised_position_error_sd']:.2f}")

    return [
        _stage('IKNS -> radius (seed 000)', [
            ['calibrate', 'ikns', str(bags / 'ikns_session'), str(calibration)],
            ['offline', str(bags / 'ikns_session'), str(out / 'ikns_offline'), '--cores', 'ikns',
             '--set', f'ikns.calibration_file:={calibration}', 'ikns.output_mapping:=radius'],
        ], ikns_summary),
        _stage('gaze + breath -> planar XRA (seed 002)', [
            ['offline', str(bags / 'gaze_breath_session'), str(out / 'ur_offline'),
             '--cores', 'gaze_breath', 'planar_xra'],
            ['evaluate', str(out / 'ur_offline'), '--task', 'ur', '--out', str(out / 'ur_evaluation')],
        ], ur_summary),
        _stage('ViPro Panda task (seed 001 ch. 7)', [
            ['evaluate', str(bags / 'vipro_panda_session'), '--task', 'vipro',
             '--out', str(out / 'vipro_evaluation')],
        ], vipro_summary),
    ]
