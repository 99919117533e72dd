"""Two hosts: the HMI side and the robot side in two network namespaces joined by a veth pair.

Labs run the HMIs on one computer and the robots on another. Here the HMI host (a command
source publishing what the decoders publish, and a recorder of everything) and the robot host
(extra_finger, planar_xra and panda as processes, and a recorder of what reaches them) are
two network namespaces with private addresses, discovering each other over the veth with
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` and ``ROS_STATIC_PEERS`` (Fast DDS over UDP only:
shared memory would bypass the network, as namespaces share /dev/shm). The test cuts the
link at the HMI's end (``ip link set ... down``) and checks, on the robots' own streams:

* every robot holds within 200 ms + one control period of the last command it received (its
  joint-state stamps and the receipt time its diagnostics report, both on its node clock) and
  its diagnostics say why (watchdog);
* while the link is down and after it is restored, a robot does not move until fresh
  commands come: the source is muted before the restore (its DDS history turns stale), and a
  robot resumes only on commands at most ``max_command_age`` old;
* the HMI host's recorder loses nothing of the topics published on its host.

Every bound is on message stamps; waits between steps have timeouts that fail the test,
never a time that passes it. The namespaces are removed in a ``finally``. Needs root and
``ip netns``; skipped with the reason elsewhere.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from srl_bringup.graph.runner import share_directory
from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.conversions import as_float_array, stamp_to_nanoseconds
from srl_common.processes import NodeProcess, executable_path, ros_args
from srl_common.recording import read_intact

HERE = Path(__file__).resolve().parent
STORE = srl_typestore()
JOINT_STATE = 'sensor_msgs/msg/JointState'
DIAGNOSTICS = 'diagnostic_msgs/msg/DiagnosticArray'
COMMAND = 'srl_interfaces/msg/SrlCommand'
#: robot node -> (its command topic, the joint whose velocity shows it moving, that velocity
#: under two_hosts_hmi's command: the fraction of the axis's max speed in sim_robots' config/<robot>.yaml)
ROBOTS = {
    'extra_finger': ('/srl/command/ikns', 0, 0.05 * 2.0 * np.pi / 2),   # flexion rad/s: closure/s x pi/2
    'planar_xra': ('/srl/command/gaze_breath', 0, np.deg2rad(0.1 * 30.0)),  # rad/s
    'panda': ('/srl/command/emg', 6, np.deg2rad(0.3 * 30.0)),            # rad/s, joint 7
}
#: A robot follows its command while its joint's speed is within this fraction of the commanded
#: one (the extra finger's speed is a finite difference over its ticks and jitters with them), and
#: has begun to hold once below it.
FOLLOWING = 0.9
CONTROL_PERIOD_S = 0.01  # control_rate 100 Hz (sim_robots' config/<robot>.yaml)
WATCHDOG_S = 0.2  # input_timeout (sim_robots' config/<robot>.yaml)
HOLD_BOUND_NS = round((WATCHDOG_S + CONTROL_PERIOD_S) * 1e9)  # DESIGN: 200 ms + one control period
MAX_COMMAND_AGE_S = 0.5  # max_command_age (sim_robots' config/<robot>.yaml)
STEP_TIMEOUT_S = 30.0  # a step that takes longer fails the test


def netns_unavailable() -> str | None:
    """Why two network namespaces cannot be made here, or None."""
    if os.geteuid() != 0:
        return 'needs root for ip netns (network namespaces and a veth pair)'
    if shutil.which('ip') is None:
        return 'no ip command (iproute2)'
    probe = f'srl_probe_{os.getpid()}'
    made = subprocess.run(['ip', 'netns', 'add', probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f'ip netns is not available: {made.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'delete', probe], capture_output=True)
    return None


def ip(*arguments: str) -> None:
    subprocess.run(['ip', *arguments], check=True, capture_output=True, text=True)


class TwoHosts:
    """Two network namespaces, HMI and robots, joined by a veth pair on a private /24."""

    def __init__(self) -> None:
        tag = os.getpid() % 100_000
        self.hmi, self.robots = f'srl_hmi_{tag}', f'srl_rob_{tag}'
        self.hmi_link, self.robot_link = f'srlh{tag}', f'srlr{tag}'
        subnet = f'10.{200 + tag % 50}.{tag % 250}'
        self.hmi_address, self.robot_address = f'{subnet}.1', f'{subnet}.2'

    def __enter__(self) -> TwoHosts:
        try:
            ip('netns', 'add', self.hmi)
            ip('netns', 'add', self.robots)
            ip('link', 'add', self.hmi_link, 'type', 'veth', 'peer', 'name', self.robot_link)
            for ns, link, address in ((self.hmi, self.hmi_link, self.hmi_address),
                                      (self.robots, self.robot_link, self.robot_address)):
                ip('link', 'set', link, 'netns', ns)
                ip('-n', ns, 'addr', 'add', f'{address}/24', 'dev', link)
                ip('-n', ns, 'link', 'set', 'lo', 'up')
                ip('-n', ns, 'link', 'set', link, 'up')
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        # Deleting a namespace deletes its end of the veth, and so the pair.
        for ns in (self.hmi, self.robots):
            subprocess.run(['ip', 'netns', 'delete', ns], capture_output=True)

    def cut(self) -> None:
        ip('-n', self.hmi, 'link', 'set', self.hmi_link, 'down')

    def restore(self) -> None:
        ip('-n', self.hmi, 'link', 'set', self.hmi_link, 'up')

    def command(self, ns: str, command: list[str]) -> list[str]:
        return ['ip', 'netns', 'exec', ns, *command]

    def environment(self, ns: str) -> dict[str, str]:
        peer = self.robot_address if ns == self.hmi else self.hmi_address
        return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': peer,
                'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}


def record_command(bag: Path, topics: dict[str, str], flush_interval: float) -> list[str]:
    return [sys.executable, '-m', 'srl_bringup', 'record', str(bag), *topics, '--reliable',
            '--flush-interval', str(flush_interval), '--types', *(f'{t}:={m}' for t, m in topics.items())]


class RobotStreams:
    """The robot host's recording read while it grows (the recorder flushes every 0.1 s)."""

    def __init__(self, mcap: Path) -> None:
        self.mcap = mcap
        self.read = 0
        self.velocity: dict[str, list[tuple[int, float]]] = {name: [] for name in ROBOTS}
        self.safety: dict[str, list[tuple[int, str]]] = {name: [] for name in ROBOTS}

    def update(self) -> None:
        messages = read_intact(self.mcap)[0] if self.mcap.is_file() else []
        for topic, msgtype, _, data in messages[self.read:]:
            robot = topic.split('/')[1]
            if msgtype == JOINT_STATE and robot in ROBOTS:
                msg = STORE.deserialize_cdr(data, msgtype)
                velocity = as_float_array(msg.velocity)[ROBOTS[robot][1]]
                self.velocity[robot].append((stamp_to_nanoseconds(msg.header.stamp), float(velocity)))
            elif msgtype == DIAGNOSTICS:
                msg = STORE.deserialize_cdr(data, msgtype)
                for status in msg.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.name.lstrip('/') in ROBOTS:
                        self.safety[status.name.lstrip('/')].append(
                            (stamp_to_nanoseconds(msg.header.stamp), values.get('safety_state', '')))
        self.read = len(messages)

    def moving(self, robot: str) -> bool:
        """The robot follows its constant command: its last 10 speeds near the commanded one."""
        expected = ROBOTS[robot][2]
        recent = [v for _, v in self.velocity[robot][-10:]]
        return len(recent) == 10 and all(FOLLOWING * expected <= v <= expected / FOLLOWING for v in recent)

    def still(self, robot: str) -> bool:
        recent = [v for _, v in self.velocity[robot][-10:]]
        return len(recent) == 10 and not any(recent)

    def says(self, state: str, after_ns: int):
        """A predicate: the robot's diagnostics stamped after ``after_ns`` report ``state``."""
        return lambda robot: any(t > after_ns and s == state for t, s in self.safety[robot])

    def wait(self, predicate, what: str) -> None:
        deadline = time.monotonic() + STEP_TIMEOUT_S
        while True:
            self.update()
            if all(predicate(robot) for robot in ROBOTS):
                return
            if time.monotonic() > deadline:
                states = {r: self.velocity[r][-3:] for r in ROBOTS}
                raise AssertionError(f'not every robot {what} within {STEP_TIMEOUT_S} s: {states}')
            time.sleep(0.1)


def diagnostics_of(messages, robot: str) -> list[tuple[int, str, str, str]]:
    """``(stamp ns, safety_state value, message, last_fresh_command_s value)`` of the robot's
    /diagnostics statuses."""
    out = []
    for topic, _, msg in messages:
        if topic != '/diagnostics':
            continue
        for status in msg.status:
            if status.name == f'/{robot}':
                values = {kv.key: kv.value for kv in status.values}
                out.append((stamp_to_nanoseconds(msg.header.stamp), values.get('safety_state', ''),
                            status.message, values.get('last_fresh_command_s', '')))
    return out


def analyse_robot(messages, sent_stamps: list[int], robot: str, restore_ns: int, unmute_ns: int) -> dict:
    """The hold and the resumption of one robot, from the robot host's recording.

    ``sent_stamps`` are the stamps of every command the source published on the robot's topic
    (the HMI host's recording, which loses nothing): whether a fresh command existed before the
    robot moved is decided on them, as the robot host's recorder is another DDS participant that
    may re-match after the robot does and so miss the first commands the robot acted on.
    """
    topic, joint, expected = ROBOTS[robot]
    commands = [(t, stamp_to_nanoseconds(m.header.stamp)) for tp, t, m in messages if tp == topic]
    states = [(stamp_to_nanoseconds(m.header.stamp), as_float_array(m.velocity).copy())
              for tp, _, m in messages if tp == f'/{robot}/joint_states']
    before_cut = [c for c in commands if c[0] < restore_ns]
    # The last command that reached the robot host before the cut (its receipt and its stamp).
    last_receipt, last_stamp = max(before_cut)
    steady = next(v[joint] for t, v in reversed(states) if t <= last_receipt)
    hold = next(t for t, v in states if t > last_receipt and v[joint] < FOLLOWING * expected)
    stopped = next(t for t, v in states if t >= hold and not v.any())
    after = [c for c in commands if c[0] >= restore_ns]
    moved = next(t for t, v in states if t > stopped and v.any())
    fresh_before_move = [s for s in sent_stamps if unmute_ns <= s <= moved]
    diagnostics = diagnostics_of(messages, robot)
    # When the robot itself last received a fresh valid command (its diagnostics while it holds):
    # what its watchdog counts from. The recorder beside it may get the same message earlier.
    held_receipts = {float(d[3]) for d in diagnostics if stopped < d[0] < restore_ns and d[1] == 'watchdog'}
    robot_receipt = round(min(held_receipts) * 1e9) if held_receipts else None
    return {
        'last_receipt': last_receipt, 'last_stamp': last_stamp, 'steady': steady, 'hold': hold,
        'stopped': stopped, 'moved': moved, 'robot_receipt': robot_receipt,
        'held_receipts': sorted(held_receipts),
        # The first command published after the unmute: the earliest a robot may resume on.
        'first_fresh_stamp': fresh_before_move[0] if fresh_before_move else None,
        'still_until_move': all(not v.any() for t, v in states if stopped <= t < moved),
        # States the robot stamped later than the bound and still following the last command:
        # a robot decides to hold at its own control tick, on the clock it stamps with.
        'following_after_bound': None if robot_receipt is None else [
            t for t, v in states if restore_ns > t > robot_receipt + HOLD_BOUND_NS
            and v[joint] >= FOLLOWING * expected],
        'stale_redelivered': sum(1 for r, s in after if r - s > MAX_COMMAND_AGE_S * 1e9),
        'fresh_before_move': fresh_before_move,
        'diagnostics': diagnostics,
    }


@pytest.mark.graph
def test_robots_on_another_host_hold_when_the_link_is_cut_and_resume_only_on_fresh_commands(tmp_path):
    reason = netns_unavailable()
    if reason:
        pytest.skip(reason)
    logs = tmp_path / 'logs'
    robot_bag, hmi_bag = tmp_path / 'robots', tmp_path / 'hmi'
    robot_topics = {f'/{r}/joint_states': JOINT_STATE for r in ROBOTS}
    command_topics = {topic: COMMAND for topic, _, _ in ROBOTS.values()}
    processes: list[NodeProcess] = []
    with TwoHosts() as hosts:
        try:
            def start(ns: str, command: list[str]) -> NodeProcess:
                process = NodeProcess(hosts.command(ns, command), logs, env=hosts.environment(ns))
                processes.append(process)
                return process

            config = share_directory('sim_robots') / 'config'
            for robot, (topic, _, _) in ROBOTS.items():
                start(hosts.robots, [str(executable_path('sim_robots', robot)), *ros_args(
                    params_file=config / f'{robot}.yaml', remappings={'srl/command': topic}, name=robot)])
            start(hosts.robots, record_command(
                robot_bag, {**robot_topics, '/diagnostics': DIAGNOSTICS, **command_topics}, 0.1))
            start(hosts.hmi, record_command(hmi_bag, {**command_topics, **robot_topics}, 0.5))
            source = start(hosts.hmi, [sys.executable, str(HERE / 'two_hosts_hmi.py'), '--subscribers', '3'])

            streams = RobotStreams(robot_bag / 'robots.mcap')
            streams.wait(streams.moving, 'followed the commands from the HMI host')
            hosts.cut()
            cut_ns = time.time_ns()
            streams.wait(streams.still, 'held after the cut')
            streams.wait(streams.says('watchdog', cut_ns), 'reported the watchdog hold')
            source.process.send_signal(signal.SIGUSR1)  # mute: what is left in DDS turns stale
            time.sleep(MAX_COMMAND_AGE_S + 0.5)
            restore_ns = time.time_ns()
            hosts.restore()
            time.sleep(2.0)  # reconnection and any redelivery happen while the source is mute
            unmute_ns = time.time_ns()
            source.process.send_signal(signal.SIGUSR1)
            streams.wait(streams.moving, 'resumed on fresh commands')
            streams.wait(streams.says('active', unmute_ns), 'reported acting again')
            stop_ns = time.time_ns()
            source.process.send_signal(signal.SIGINT)
            assert source.wait(20) == 0, source.output()
        finally:
            codes = [(' '.join(p.command[4:8]), p.stop(20)) for p in reversed(processes)]
    sent = json.loads(source.output().strip().splitlines()[-1])['sent']
    assert all(code == 0 for _, code in codes), (codes, [p.output()[-2000:] for p in processes])

    with SessionBag(hmi_bag, typestore=STORE) as bag:
        hmi_commands = [(topic, msg) for topic, _, msg in bag.messages() if topic in command_topics]
    with SessionBag(robot_bag, typestore=STORE) as bag:
        messages = list(bag.messages())
    sent_stamps = {robot: [stamp_to_nanoseconds(msg.header.stamp) for topic, msg in hmi_commands
                           if topic == ROBOTS[robot][0]] for robot in ROBOTS}
    report = {robot: analyse_robot(messages, sent_stamps[robot], robot, restore_ns, unmute_ns)
              for robot in ROBOTS}
    (tmp_path / 'two_hosts.json').write_text(json.dumps(
        {'cut_ns': cut_ns, 'restore_ns': restore_ns, 'unmute_ns': unmute_ns, 'stop_ns': stop_ns, **report}))
    for robot, a in report.items():  # the figures, in ms (shown with -s)
        pairs = (('hold', 'last_receipt'), ('last_stamp', 'hold'), ('stopped', 'hold'))
        ms = {key: (a[key] - a[base]) * 1e-6 for key, base in pairs}
        own = ('' if a['robot_receipt'] is None else
               f", {(a['hold'] - a['robot_receipt']) * 1e-6:.1f} ms after the robot's own receipt")
        fresh = ('no command published before it' if a['first_fresh_stamp'] is None else
                 f"{(a['moved'] - a['first_fresh_stamp']) * 1e-6:.1f} ms after the first fresh command")
        print(f"{robot}: hold {ms['hold']:.1f} ms after the last command reached its host's recorder"
              f"{own} ({-ms['last_stamp']:.1f} ms after its stamp), "
              f"zero velocity {ms['stopped']:.1f} ms later; "
              f"moved {(a['moved'] - unmute_ns) * 1e-6:.0f} ms after the unmute, {fresh}; "
              f"{a['stale_redelivered']} stale commands redelivered after the restore")
    for robot, a in report.items():
        watchdog = [d for d in a['diagnostics'] if a['stopped'] < d[0] < restore_ns]
        assert watchdog and all(d[1] == 'watchdog' for d in watchdog), (robot, watchdog)
        assert all('watchdog' in d[2] for d in watchdog)
        # The watchdog was not fed while the robot held: one last receipt in every report.
        assert len(a['held_receipts']) == 1 and a['robot_receipt'] < a['hold'], (robot, a)
        # Hold within 200 ms + one control period of the last command the robot received (its
        # joint-state stamps and its reported receipt time, one node clock).
        assert a['following_after_bound'] == [], (robot, a)
        # Still from the stop until it moved again, and moved only after the source spoke again,
        # on a command at most max_command_age old.
        assert a['still_until_move'] and a['moved'] > unmute_ns, (robot, a)
        # ... on a fresh command: one stamped after the unmute and before the robot moved.
        assert a['fresh_before_move'], (robot, a)
        active = [d for d in a['diagnostics'] if a['moved'] + CONTROL_PERIOD_S * 1e9 < d[0] < stop_ns]
        assert active and all(d[1] == 'active' for d in active), (robot, active)

    # The HMI host's recorder lost nothing published on its host, across the cut.
    recorded = {}
    for topic, msg in hmi_commands:
        recorded.setdefault(topic, []).append(int(msg.header.frame_id))
    for topic in command_topics:
        assert recorded[topic] == list(range(sent[topic])), topic
