"""The subcommands that are glue over other modules: ``graph``, ``offline``, ``recover``,
``evaluate``, ``generate`` and the ``calibrate`` report (``srl_bringup.calibrate``).

Each is an ``add_arguments``/``run`` pair named in the subcommand table
(``srl_bringup.cli.table``). A ``run`` raises ``BagError``, ``GraphError`` or
``ParameterError`` for an unusable input; ``srl_bringup.cli.main`` turns that into one
``<tool>: <what is wrong>`` line on stderr and exit code 1, no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from srl_common.bags import BagError, SessionBag

DEFAULT_SESSION = 'bags/vipro_panda_session'
SESSIONS = ('vipro_panda', 'ikns', 'gaze_breath', 'emg')
#: seed 000's task sessions (srl_bringup.subjects.ikns_tasks) and their metrics (srl_bringup.evaluation.ikns)
IKNS_TASK_SESSIONS = ('ikns_radius', 'ikns_reaching', 'ikns_pick_place', 'ikns_pouring', 'ekns_pouring')
IKNS_TASKS = ('radius', 'reaching', 'pick_place', 'pouring')


def _report(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def graph_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('graph_file', help='graph YAML: a path, or an installed graph by name '
                        '(full_system or full_system.yaml: share/srl_bringup/graphs/)')
    parser.add_argument('--logs', default='out/graph/logs', help='directory for the node logs')
    parser.add_argument(
        '--duration', type=float, default=0.0, help='stop after this many seconds (0: Ctrl-C)'
    )
    parser.add_argument('--composed', action='store_true',
                        help='all nodes in this process on one EventsExecutor (srl_bringup.graph.composed)')


def run_graph(args: argparse.Namespace) -> int:
    from srl_bringup.graph.runner import load_graph, run_graph

    if args.composed:
        from srl_bringup.graph.composed import run_composed

        return run_composed(load_graph(args.graph_file), args.duration, report=_report,
                            ros_args=args.ros_args or None)
    return run_graph(load_graph(args.graph_file), Path(args.logs), args.duration, report=_report,
                     ros_args=args.ros_args[1:])


def offline_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', help='input bag')
    parser.add_argument('output', help='new output bag (MCAP)')
    from srl_common.offline import registered_cores

    cores = registered_cores()
    parser.add_argument('--cores', nargs='+', default=['panda', 'feedback'], choices=cores, metavar='CORE',
                        help=f'cores to run, in order (choices: {", ".join(cores)}; the default is the '
                        'ViPro Panda session\'s)')
    parser.add_argument(
        '--set',
        nargs='+',
        default=[],
        metavar='CORE.PARAM:=YAML',
        help="a core's node parameter, e.g. panda.mode:=planar panda.command_dofs:='[dof1, dof2]' "
        '(after the params files)',
    )
    parser.add_argument('--params-file', action='append', default=[], metavar='YAML',
                        help="a ROS 2 parameter file, as given to the nodes with --ros-args --params-file: "
                        "each core reads its node's key and /** (repeatable; later files win)")
    parser.add_argument('--no-inputs', action='store_true', help='do not copy the input topics')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing output bag')


def parse_options(items: list[str], cores: list[str] | None = None) -> dict[str, dict]:
    """``--set core.param:=value`` items as options per core; a core not run is refused."""
    import yaml

    options: dict[str, dict] = {}
    for item in items:
        key, sep, value = item.partition(':=')
        core, dot, name = key.partition('.')
        if not sep or not dot:
            raise BagError(f'--set {item!r}: write it as core.parameter:=value')
        if cores is not None and core not in cores:
            raise BagError(f'--set {item!r}: {core!r} is not among the cores run ({", ".join(cores)}): '
                           'add it to --cores or fix the name')
        parsed = yaml.safe_load(value)
        if name.endswith('_file') and isinstance(parsed, str) and parsed and not Path(parsed).is_file():
            # Offline runs never write calibrations, so a file that is not there is a mistake.
            raise BagError(f'--set {item!r}: no such file {parsed} (offline runs read calibrations, never '
                           'write them: make one with `srl calibrate`)')
        options.setdefault(core, {})[name] = parsed
    return options


def run_offline(args: argparse.Namespace) -> int:
    from srl_bringup.cli.hints import bag_topics, offline_hint
    from srl_common.offline import core_factory, run_offline

    hint = offline_hint(args.bag, args.cores, bag_topics(args.bag))

    for core in args.cores:
        core_factory(core)  # imports the cores: not part of the run's speed
    started = time.perf_counter()
    options = parse_options(args.set, args.cores)
    for path in args.params_file:
        if not Path(path).is_file():
            raise BagError(f'--params-file {path}: no such file')
    if args.params_file:
        options = {core: {'params_files': list(args.params_file), **options.get(core, {})}
                   for core in args.cores}
    try:
        result = run_offline(
            args.bag,
            args.output,
            args.cores,
            options,
            copy_inputs=not args.no_inputs,
            overwrite=args.overwrite,
        )
    except BagError as error:
        # The engine refuses a bag none of the cores reads once the cores are built (a bad
        # calibration file says so first); the hint adds the --cores that fit the bag.
        if hint and 'none of the topics the cores consume' in str(error):
            raise BagError(hint) from None
        raise
    elapsed = time.perf_counter() - started
    counts = ', '.join(f'{t} {n}' for t, n in sorted(result.output_counts.items()))
    print(
        f'offline: {result.input_messages} input messages over {result.duration_s:.1f} s of bag time '
        f'in {elapsed:.2f} s ({result.duration_s / max(elapsed, 1e-9):.0f}x real time); '
        f'wrote {args.output}: {counts}'
    )
    return 0


def recover_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', help='a killed recording: the bag directory (or its .mcap file)')
    parser.add_argument('output', nargs='?', default=None,
                        help='new bag directory (default: BAG_recovered beside it)')


def run_recover(args: argparse.Namespace) -> int:
    """``srl_common.recording.recover_bag``: every intact chunk into a new, complete bag."""
    from srl_common.recording import recover_bag

    source = Path(args.bag)
    if source.is_dir() and (source / 'metadata.yaml').is_file():
        try:
            with SessionBag(source) as bag:
                count = sum(1 for _ in bag.raw_messages())
        except BagError:
            pass  # damaged although closed: recover what is intact
        else:
            print(f'recover: {source} is complete ({count} messages, metadata.yaml and index readable): '
                  'nothing to recover')
            return 0
    bag_dir = source.parent if source.is_file() else source
    output = Path(args.output) if args.output else bag_dir.with_name(bag_dir.name + '_recovered')
    result = recover_bag(source, output)
    counts = ', '.join(f'{t} {n}' for t, n in sorted(result.counts.items()))
    print(f'recover: {result.messages} messages from {result.chunks} intact chunks of {source} '
          f'(left out the damaged last {result.dropped_bytes} bytes); wrote {output}: {counts}')
    return 0


def roundtrip_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--count', type=int, default=500, help='commands to send')
    parser.add_argument('--rate', type=float, default=100.0, help='send rate [Hz]')
    parser.add_argument('--out', default='out/roundtrip', help='output directory')


def run_roundtrip(args: argparse.Namespace) -> int:
    """``python -m srl_bringup roundtrip``: a DDS check for a lab machine; prints the result table."""
    import numpy as np

    from srl_bringup.live.roundtrip import COMMAND_TOPIC, ECHO_TOPIC, run_round_trip

    print(f'roundtrip: sending {args.count} shared commands (SrlCommand) at {args.rate:g} Hz on '
          f'{COMMAND_TOPIC} to command_echo in a second process and back on {ECHO_TOPIC} ...', flush=True)
    result = run_round_trip(Path(args.out), count=args.count, rate_hz=args.rate,
                            rclpy_args=getattr(args, 'ros_args', None))
    rtt = result.round_trip_us
    print('  commands sent / echoed back           '
          f'{result.sent} / {result.received}')
    if rtt.size:
        print(f'  round trip over rmw_fastrtps_cpp      median {np.median(rtt):.0f} us, '
              f'p99 {np.percentile(rtt, 99):.0f} us, max {rtt.max():.0f} us')
    for topic in (COMMAND_TOPIC, ECHO_TOPIC):
        print(f'  bag messages on {topic:<21} {result.bag_messages.get(topic, 0)}')
    print(f'  echoes differing from what was sent   {result.bag_mismatches}')
    print(f'  command_echo exit code after SIGINT   {result.echo_exit_code}')
    print(f'  MCAP bag: {result.bag_path}')
    if not result.ok:
        print('roundtrip: FAILED; command_echo log:\n' + result.echo_log, file=sys.stderr)
        return 1
    return 0


def evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', help='session or output bag')
    parser.add_argument('--task', choices=['vipro', 'ur', 'emg', *IKNS_TASKS], default='vipro',
                        help='vipro (ViPro Panda), ur (gaze/breath UR trials), emg (2D reaching); '
                        'seed 000: radius (exp. 1), reaching (exp. 2), pick_place (exp. 3), '
                        "pouring (exp. 4); a bag without the task's topics is refused with the tasks "
                        '(or offline cores) that fit it')
    parser.add_argument('--out', default='out/evaluate', help='directory for the JSON and PNG')


def run_evaluate(args: argparse.Namespace) -> int:
    from srl_bringup.cli.hints import bag_topics, evaluate_hint
    from srl_bringup.evaluation import tasks
    from srl_bringup.evaluation.vipro import evaluate_vipro

    hint = evaluate_hint(args.bag, args.task, bag_topics(args.bag))
    if hint:
        raise BagError(hint)

    task = {'vipro': evaluate_vipro, 'ur': tasks.evaluate_ur,
            'emg': tasks.evaluate_emg_reaching}.get(args.task)
    if task is None:
        from srl_bringup.evaluation.ikns import IKNS_EVALUATIONS

        task = IKNS_EVALUATIONS[args.task]
    report = task(args.bag, args.out)
    print(json.dumps(report['summary'], indent=2))
    print(f'evaluate: report and plot in {", ".join(report["files"])}')
    return 0


def generate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('output', nargs='?', default=DEFAULT_SESSION, help='new bag directory')
    parser.add_argument('--session', choices=SESSIONS + IKNS_TASK_SESSIONS, default='vipro_panda',
                        help='which virtual subject and protocol')
    parser.add_argument('--seed', type=int, default=0, help="the virtual subject's random seed")
    parser.add_argument('--trials', type=int, default=25,
                        help='vipro_panda: trials per encoding (a fifth of them catch trials)')
    parser.add_argument('--short', action='store_true', help='emg: the 1-repetition protocol')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing output bag')


def run_generate(args: argparse.Namespace) -> int:
    from srl_bringup.subjects.ikns import generate_ikns_session
    from srl_bringup.subjects.vipro import generate_vipro_session
    from srl_common.bags import check_output_path

    check_output_path(args.output, args.overwrite)  # before the seconds of generating, not after

    if args.session in IKNS_TASK_SESSIONS:
        from srl_bringup.subjects.ikns_tasks import generate_task_session

        counts = generate_task_session(args.output, args.session, seed=args.seed, overwrite=args.overwrite)
    elif args.session == 'ikns':
        counts = generate_ikns_session(args.output, seed=args.seed, overwrite=args.overwrite)
    elif args.session == 'gaze_breath':
        from srl_bringup.subjects.gaze_breath import generate_gaze_breath_session

        counts = generate_gaze_breath_session(args.output, seed=args.seed, overwrite=args.overwrite)
    elif args.session == 'emg':
        from srl_bringup.subjects.emg import generate_emg_session

        counts = generate_emg_session(args.output, seed=args.seed, short=args.short, overwrite=args.overwrite)
    else:
        counts = generate_vipro_session(args.output, seed=args.seed, trials=args.trials,
                                        overwrite=args.overwrite)
    print(f'generate: wrote {args.output}: ' + ', '.join(f'{t} {n}' for t, n in counts.items()))
    return 0


def run_calibrate(args: argparse.Namespace) -> int:
    """``srl_bringup.calibrate.run`` with its report lines printed as ``calibrate: <line>``."""
    from srl_bringup import calibrate

    try:
        code, lines = calibrate.run(args)
    except calibrate.ToolExit as stop:
        return stop.code  # the tool's help or usage error, already printed
    print('\n'.join(f'calibrate: {line}' for line in lines))
    return code
