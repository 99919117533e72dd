"""A node with declared parameters, for testing refusal of bad values at start-up."""

import sys

from rclpy.node import Node

from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec, declare_parameters

SPECS = [
    ParameterSpec('gain', 1.0, 'output gain', minimum=0.0, maximum=2.0),
    ParameterSpec('mapping', 'closure', 'output mapping', choices=('closure', 'velocity')),
    ParameterSpec('weights', [0.5, 0.5], 'per-DoF weights', minimum=0.0, maximum=1.0),
]


class ParamNode(Node):
    def __init__(self) -> None:
        super().__init__('param_node')
        self.params = declare_parameters(self, SPECS)
        self.get_logger().info(f'started with gain={self.params.gain}')


if __name__ == '__main__':
    main_for(ParamNode)()
    sys.exit(0)
