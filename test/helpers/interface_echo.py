"""A second process for interface round trips: echoes every srl_interfaces message type
and serves every srl_interfaces service type.

For each message type ``T`` it republishes what arrives on ``/roundtrip/T/in`` on
``/roundtrip/T/out``; for each service type ``S`` it answers ``/roundtrip/S`` with
``fill_message(S.Response, seed=len(request fields))`` so the caller can predict the reply.
"""

import sys

from rclpy.node import Node

import srl_interfaces.msg
import srl_interfaces.srv
from srl_common.node_main import main_for
from srl_common.testing import fill_message


def interface_types(module, kind: str) -> list[type]:
    """Message types (kind 'msg') or service types (kind 'srv') defined in ``module``."""
    types = [getattr(module, name) for name in sorted(dir(module)) if not name.startswith('_')]
    if kind == 'srv':
        return [t for t in types if hasattr(t, 'Request') and hasattr(t, 'Response')]
    return [t for t in types if hasattr(t, 'get_fields_and_field_types')]


class InterfaceEcho(Node):
    def __init__(self) -> None:
        super().__init__('interface_echo')
        self._keep = []
        for msg_type in interface_types(srl_interfaces.msg, 'msg'):
            name = msg_type.__name__
            publisher = self.create_publisher(msg_type, f'/roundtrip/{name}/out', 10)
            self._keep.append(self.create_subscription(
                msg_type, f'/roundtrip/{name}/in', publisher.publish, 10))
        for srv_type in interface_types(srl_interfaces.srv, 'srv'):
            self._keep.append(self.create_service(
                srv_type, f'/roundtrip/{srv_type.__name__}', self._answer(srv_type)))

    @staticmethod
    def _answer(srv_type):
        def answer(request, response):
            return fill_message(srv_type.Response, seed=len(request.get_fields_and_field_types()))
        return answer


if __name__ == '__main__':
    main_for(InterfaceEcho)()
    sys.exit(0)
