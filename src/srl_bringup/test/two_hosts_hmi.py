"""The HMI host's command source of the two-host test (run as a script in its namespace).

Publishes what a decoder publishes, at ``--rate`` Hz on the node clock: a constant velocity
command per robot, stamped with the send time, ``header.frame_id`` = the message's sequence
number on its topic (so a recorder's losses can be counted). It starts once every topic has
``--subscribers`` subscribers (robot, local recorder, robot-side recorder) and a settle time
has passed; SIGUSR1 toggles a mute (the source stops publishing, the process and its DDS
participant keep running); SIGINT ends it with one JSON line ``{"sent": {topic: count}}``.
"""

import argparse
import json
import signal
import sys
import time

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from srl_common import qos
from srl_common.conversions import MODE_VELOCITY, fill_command
from srl_interfaces.msg import SrlCommand

#: topic -> (DoF names, velocities as fractions of each axis's max speed)
COMMANDS = {
    '/srl/command/ikns': (['closure'], [0.05]),                     # extra_finger
    '/srl/command/gaze_breath': (['rotation', 'extension'], [0.1, 0.2]),  # planar_xra
    '/srl/command/emg': (['velocity'], [0.3]),                     # panda, joint 7
}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--rate', type=float, default=100.0)
    parser.add_argument('--subscribers', type=int, default=1)
    parser.add_argument('--settle', type=float, default=1.0)
    args = parser.parse_args()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('two_hosts_hmi')
    executor = EventsExecutor()
    executor.add_node(node)
    publishers = {topic: node.create_publisher(SrlCommand, topic, qos.COMMAND) for topic in COMMANDS}
    sent = dict.fromkeys(COMMANDS, 0)
    state = {'stop': False, 'muted': False}
    signal.signal(signal.SIGINT, lambda *_: state.update(stop=True))
    signal.signal(signal.SIGUSR1, lambda *_: state.update(muted=not state['muted']))
    def matched() -> int:
        return min(p.get_subscription_count() for p in publishers.values())

    while not state['stop'] and matched() < args.subscribers:
        executor.spin_once(timeout_sec=0.05)
    settle_end = time.monotonic() + args.settle
    while not state['stop'] and time.monotonic() < settle_end:
        executor.spin_once(timeout_sec=0.05)
    print(json.dumps({'started': True}), flush=True)

    def publish() -> None:
        if state['muted']:
            return
        now = node.get_clock().now()
        for topic, (dofs, values) in COMMANDS.items():
            msg = SrlCommand()
            msg.header.stamp = now.to_msg()
            msg.header.frame_id = str(sent[topic])
            fill_command(msg, source='two_hosts_hmi', dof_names=dofs, dof_modes=[MODE_VELOCITY] * len(dofs),
                         values=values)
            publishers[topic].publish(msg)
            sent[topic] += 1

    node.create_timer(1.0 / args.rate, publish)
    while not state['stop']:
        executor.spin_once(timeout_sec=0.05)
    print(json.dumps({'sent': sent}), flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
