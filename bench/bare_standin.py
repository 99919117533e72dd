"""A bare rclpy stand-in for one decoder, the latency bench's reference (``srl_bringup_latency_bench``).

The same topology as the project's decoder process: it subscribes the decoder's input topic
with the decoder's QoS (``srl_common.qos.SENSOR_SUBSCRIPTION``), reads the input as a buffer
(``np.frombuffer`` of ``JointState.position`` or ``SampleBlock.data``, no copy) and publishes one
``SrlCommand`` on the decoder's command topic with the command QoS (``qos.COMMAND``), stamped
with the input's stamp, spun by the EventsExecutor as every node is (``srl_common.node_main``).
Nothing else: no lifecycle, parameters, diagnostics or decoding. The project's overhead over
the transport and rclpy itself is the ratio of the two latencies.

    python bench/bare_standin.py joint_state|sample_block INPUT_TOPIC COMMAND_TOPIC SOURCE
"""

from __future__ import annotations

import sys
from array import array

import numpy as np


def main(argv: list[str]) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from srl_common import qos
    from srl_common.node_main import spin
    from srl_interfaces.msg import SampleBlock, SrlCommand

    kind, input_topic, command_topic, source = argv
    msg_type, field = {'joint_state': (JointState, 'position'), 'sample_block': (SampleBlock, 'data')}[kind]
    rclpy.init(args=[])
    node = rclpy.create_node('bare_standin')
    publisher = node.create_publisher(SrlCommand, command_topic, qos.COMMAND)

    def on_input(msg) -> None:
        values = np.frombuffer(getattr(msg, field), dtype=np.float64)
        command = SrlCommand()
        command.header.stamp = msg.header.stamp
        command.source = source
        command.dof_names = ['value']
        command.dof_modes = array('B', [0])
        command.values = array('d', values[-1:].tobytes())
        command.valid = True
        command.confidence = 1.0
        publisher.publish(command)

    node.create_subscription(msg_type, input_topic, on_input, qos.SENSOR_SUBSCRIPTION)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
