"""``python -m srl_bringup``: the demo and the session tools (play, record, graph, offline,
evaluate, generate).

``demo`` is the workspace's main job on bundled defaults.

Until the decoders and robots land, the main job is the command round trip between two
processes (see ``srl_bringup.roundtrip``); it prints what it did and what it measured.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from srl_bringup.demo_sessions import run_sessions
from srl_bringup.roundtrip import COMMAND_TOPIC, ECHO_TOPIC, run_round_trip


def demo(args: argparse.Namespace) -> int:
    print(f'srl demo: sending {args.count} shared commands (SrlCommand) at {args.rate:g} Hz on '
          f'{COMMAND_TOPIC} to command_echo in a second process and back on {ECHO_TOPIC} ...',
          flush=True)
    result = run_round_trip(Path(args.out), count=args.count, rate_hz=args.rate)
    rtt = result.round_trip_us
    print()
    print('  what                                  result')
    print('  ------------------------------------  ------------------------------')
    print(f'  commands sent / echoed back           {result.sent} / {result.received}')
    if rtt.size:
        print(f'  round trip over rmw_fastrtps_cpp      median {np.median(rtt):.0f} us, '
              f'p99 {np.percentile(rtt, 99):.0f} us, max {rtt.max():.0f} us')
    for topic in (COMMAND_TOPIC, ECHO_TOPIC):
        print(f'  bag messages on {topic:<21} {result.bag_messages.get(topic, 0)}')
    print(f'  echoes differing from what was sent   {result.bag_mismatches}')
    print(f'  command_echo exit code after SIGINT   {result.echo_exit_code}')
    print()
    print(f'  MCAP bag (rosbags writer, read back with the srl_interfaces typestore): '
          f'{result.bag_path}')
    if not result.ok:
        print('srl demo: FAILED (see above); command_echo log:\n' + result.echo_log,
              file=sys.stderr)
        return 1
    print(f'\nsrl demo: the bundled sessions in {args.bags}/ through the decoders, robots and '
          'metrics offline (no DDS) ...', flush=True)
    stages = run_sessions(Path(args.bags), Path(args.out) / 'sessions')
    for stage in stages:
        print(f'  {stage.name:<40} {stage.summary}')
    print(f'\n  reports and plots (JSON, PNG): {Path(args.out) / "sessions"}')
    failed = [stage for stage in stages if not stage.ok]
    if failed:
        print('srl demo: FAILED:\n' + '\n'.join(stage.log for stage in failed), file=sys.stderr)
        return 1
    print('srl demo: OK. Live: the command round trip between two processes over DDS and a bag; '
          'offline: IKNS calibration and decoding, gaze/breath UR trials on the planar XRA, ViPro '
          'scoring. The full live graph over the bundled bags is issue #8.')
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m srl_bringup', description=__doc__)
    commands = parser.add_subparsers(dest='command', required=True)
    demo_parser = commands.add_parser('demo', help='run the main job on bundled defaults')
    demo_parser.add_argument('--count', type=int, default=500, help='commands to send')
    demo_parser.add_argument('--rate', type=float, default=100.0, help='send rate [Hz]')
    demo_parser.add_argument('--out', default='out/demo', help='output directory')
    demo_parser.add_argument('--bags', default='bags', help='folder of the bundled sessions')
    from srl_bringup import tools

    tools.add_subcommands(commands)
    args = parser.parse_args(argv)
    if args.command == 'demo':
        return demo(args)
    return tools.run_subcommand(args)


def demo_main() -> int:
    """``ros2 run srl_bringup demo [--count N ...]``: the demo subcommand alone."""
    return main(['demo', *sys.argv[1:]])


if __name__ == '__main__':
    sys.exit(main())
