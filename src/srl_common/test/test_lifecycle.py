"""srl_common.lifecycle: a managed node that starts itself unless told to wait."""

import time

import pytest
from rclpy.experimental import EventsExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import String

from srl_common.lifecycle import ManagedNode, declare_autostart


class Managed(LifecycleNode):
    def __init__(self, context, autostart, configure_ok=True):
        super().__init__('managed', context=context,
                         parameter_overrides=[Parameter('autostart', value=autostart)])
        self.configure_ok = configure_ok
        self.calls = []
        declare_autostart(self)

    def on_configure(self, state):
        self.calls.append('configure')
        return TransitionCallbackReturn.SUCCESS if self.configure_ok else TransitionCallbackReturn.FAILURE

    def on_activate(self, state):
        self.calls.append('activate')
        return super().on_activate(state)


@pytest.fixture
def context(ros_context):
    return ros_context


@pytest.mark.parametrize(('autostart', 'configure_ok', 'expected'), [
    (True, True, ['configure', 'activate']),
    (True, False, ['configure']),
    (False, True, []),
])
def test_autostart(context, autostart, configure_ok, expected):
    node = Managed(context, autostart, configure_ok)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    # Until the transitions expected have run (the autostart timer's event comes from the
    # executor's timer thread: late on a loaded machine), then a few more spins: no others.
    deadline = time.monotonic() + 20.0
    while len(node.calls) < len(expected) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    for _ in range(5):
        executor.spin_once(timeout_sec=0.05)
    assert node.calls == expected
    executor.shutdown()
    node.destroy_node()


def test_autostart_runs_once_even_if_its_timer_fires_twice(context):
    node = Managed(context, True)
    (timer,) = node.timers
    timer.callback()
    timer.callback()  # a second, queued expiry: must not configure an active node again
    assert node.calls == ['configure', 'activate']
    node.destroy_node()


class Owner(ManagedNode):
    def on_configure(self, state):
        self.own(self.create_subscription(String, 'in', lambda msg: None, 10))
        self.own(self.create_timer(1.0, lambda: None))
        self.own(self.create_lifecycle_publisher(String, 'out', 10))
        return TransitionCallbackReturn.SUCCESS


def test_managed_node_destroys_what_it_owns_and_can_configure_again(context):
    node = Owner('owner', context=context)
    for _ in range(2):
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.count_subscribers('/in') == 1 and node.count_publishers('/out') == 1
        assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert node.count_subscribers('/in') == 0 and node.count_publishers('/out') == 0
    node.destroy_node()


def test_declare_autostart_warns_once_about_names_the_node_does_not_declare(context, monkeypatch):
    """Called last in a managed node's constructor, after its tables: one warning, no timer."""
    warnings = []
    monkeypatch.setattr(LifecycleNode, 'get_logger',
                        lambda self: type('L', (), {'warning': staticmethod(warnings.append)})())
    node = LifecycleNode('managed', context=context, cli_args=['--ros-args', '-p', 'autostrat:=false'])
    declare_autostart(node)
    assert node.srl_unknown_parameters == ['autostrat']
    assert len(warnings) == 1 and 'autostrat' in warnings[0] and 'knows: autostart' in warnings[0]
    node.destroy_node()


def test_clock_ns_reads_the_node_clock_system_or_sim_time(context):
    from rclpy.time import Time
    from rosgraph_msgs.msg import Clock

    node = ManagedNode('clocked', context=context)
    before = node.get_clock().now().nanoseconds
    read = node.clock_ns()
    assert isinstance(read, int) and before <= read <= node.get_clock().now().nanoseconds
    node.destroy_node()
    sim = ManagedNode('sim_clocked', context=context,
                      parameter_overrides=[Parameter('use_sim_time', value=True)])
    assert sim.clock_ns() == 0 == sim.get_clock().now().nanoseconds  # no /clock yet
    # A /clock message sets it (the time source's callback, called directly: no executor here).
    sim._time_source.clock_callback(Clock(clock=Time(seconds=12, nanoseconds=345).to_msg()))
    assert sim.clock_ns() == 12_000_000_345 == sim.get_clock().now().nanoseconds
    sim.destroy_node()
