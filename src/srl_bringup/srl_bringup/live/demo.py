"""``python -m srl_bringup demo``: the full system live over DDS on the bundled sessions.

Calibrates, starts ``graphs/full_system.yaml`` as processes on ``use_sim_time``, records it
while the sessions play on one ``/clock``, then per HMI -> robot pair (IKNS -> extra finger,
gaze/breath -> planar XRA and its chest display, HD-EMG -> Panda and its ViPro feedback, EKNS
-> the pouring Panda): the output bag, the same input through the offline cores, the seeds'
metrics of both and how far live and offline commands agree (``srl_bringup.live.session``,
``srl_bringup.live.report``). The ViPro Panda session's test phase (seed 001 ch. 7, the
bundled bag) is scored as well. Everything lands in ``--out``: ``report.json``, per-pair bags
and plots, node logs, and the calibration files where the full graph file reads them (default
``--out``: ``srl_bringup.live.session.default_out``).

The verdict (``srl_bringup.live.verdict``) compares live with offline per HMI: "OK" only when
every process exited cleanly and no metric scores worse live than offline beyond its stated
tolerance; otherwise "DIFFERS", naming the metric, where (trial, time span) and by how much.
Exit code 0 for a run that completed (OK or DIFFERS), 1 for one that failed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from srl_bringup.evaluation.reports import write_json
from srl_bringup.live.report import agreement_line, evaluate_pair, metric_line, offline_options, split_pair
from srl_bringup.live.session import PAIRS, default_out, live_graph, prepare, run_live
from srl_bringup.live.verdict import verdict
from srl_common.bags import BagError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--out', default=None,
                        help='output directory (default: out/demo, the folder whose calibration/ the full '
                        'graph file reads, so `srl graph full_system` afterwards starts calibrated)')
    parser.add_argument('--bags', default='bags', help='folder of the bundled sessions')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback rate factor (1: real time, as a person would produce them)')


def _report(line: str) -> None:
    print(f'  {line}', flush=True)


def run(args: argparse.Namespace) -> int:
    from srl_bringup.evaluation.vipro import evaluate_vipro, summary_line
    from srl_common.offline import run_offline

    started = time.monotonic()
    print('srl demo: the full system live over DDS on the bundled sessions', flush=True)
    try:
        out, bags = Path(args.out) if args.out else default_out(), Path(args.bags)
        session = prepare(bags, out, _report)
        graph = live_graph(session)
        run_live(session, graph, args.rate, _report, ros_args=getattr(args, 'ros_args', ['demo'])[1:])
        _report(f'played {session.play_seconds:.0f} s; exit codes after SIGINT: '
                + ', '.join(f'{k} {v}' for k, v in session.exit_codes.items()))
        report = {'recording': str(session.recording), 'exit_codes': session.exit_codes, 'pairs': {}}
        for pair in PAIRS:
            pair_dir = out / pair.hmi
            live_bag, offline_bag = pair_dir / 'live', pair_dir / 'offline'
            split_pair(session.recording, pair, live_bag, session.sessions[pair.hmi])
            cores, options = offline_options(graph, pair)
            run_offline(session.sessions[pair.hmi], offline_bag, cores, options, overwrite=True)
            report['pairs'][pair.hmi] = evaluate_pair(pair, live_bag, offline_bag, pair_dir)
        report['vipro'] = evaluate_vipro(bags / 'vipro_panda_session', out / 'vipro')['summary']
    except BagError as error:
        print(f'srl demo: FAILED: {error}', file=sys.stderr)
        return 1
    ok, lines = verdict(report['pairs'])
    report['verdict'] = {'ok': ok, 'lines': lines}
    write_json(out / 'report.json', report)
    print()
    print(f'  {"pair":<30} {"live":<64} {"offline":<64} offline == live (commands)')
    for hmi, result in report['pairs'].items():
        print(f'  {result["pair"]:<30} {metric_line(hmi, result["live"]):<64} '
              f'{metric_line(hmi, result["offline"]):<64} {agreement_line(result["agreement"])}')
    vipro = report['vipro']
    print(f'  {"ViPro Panda task (bag)":<30} {vipro["trials"]} trials: {summary_line(vipro)}')
    print(f'\n  report: {out / "report.json"}')
    print(f'  per pair in {out}/<{"|".join(p.hmi for p in PAIRS)}>/: bags live/ and offline/, '
          'live_vs_offline.png, metrics (JSON) and plots (PNG) in {live,offline}_evaluation/; '
          f'ViPro in {out / "vipro"}/')
    print(f'  node logs: {out / "logs"}')
    print('\n  live against offline (tolerances: srl_bringup.live.verdict, README "The demo\'s verdict"):')
    print('\n'.join(f'  {line}' for line in lines))
    elapsed = time.monotonic() - started
    if not session.clean_exit:
        print('srl demo: FAILED: a process did not exit cleanly (exit codes above)', file=sys.stderr)
        return 1
    if not ok:
        # A finding, not a failure of the run: the exit code stays 0, the word is not OK.
        print(f'srl demo: DIFFERS in {elapsed:.0f} s: live scored worse than offline beyond a tolerance '
              '(the DIFFERS lines above; bags, plots and logs in the pair folders)')
        return 0
    print(f'srl demo: OK in {elapsed:.0f} s: every pair live as offline within the tolerances')
    return 0
