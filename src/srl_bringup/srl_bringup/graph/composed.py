"""A graph file composed in one process: every node built from its package, one executor.

``python -m srl_bringup graph FILE --composed`` runs the same graph file as the process
runner (``srl_bringup.graph.runner``), but in this process: each node's executable is the console
script ``<package>.<module>:main`` made by ``srl_common.node_main.main_for(NodeClass)``,
whose ``main.node_factory`` is the node class. The node is built from it on one rclpy
context with the node's ``--ros-args`` as its own ``cli_args`` (name, params files in
order, inline parameters such as ``use_sim_time``, remappings: exactly what the process
would get on its command line), and all nodes spin on ONE ``EventsExecutor`` (the
MultiThreadedExecutor loses messages in this rclpy, ros2/rclpy#1452). Lifecycle nodes
configure and activate themselves on the first spin when ``autostart`` is true
(``srl_common.lifecycle``), as they do in their own process.

What differs from processes: a node that refuses its configuration stops the whole graph
at start (one line naming the node); a callback that raises ends the process; ``arguments``
(argv before ``--ros-args``) do not exist for a node built in-process and are refused.
"""

from __future__ import annotations

import inspect
import itertools
import signal
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from srl_bringup.graph.runner import Graph, GraphError, GraphNode, node_ros_args, unknown_package
from srl_common.node_main import ConfigurationError
from srl_common.parameters import ParameterError
from srl_common.processes import announce_sigint_handled

NodeFactory = Callable[..., Node]


def entry_point_factory(graph: Graph, node: GraphNode) -> NodeFactory:
    """The node class behind ``node``'s executable (its console script's ``main.node_factory``)."""
    where = f'{graph.path}: node {node.label}'
    try:
        scripts = [e for e in distribution(node.package).entry_points if e.group == 'console_scripts']
    except PackageNotFoundError:
        raise unknown_package(graph, node) from None
    entry = next((e for e in scripts if e.name == node.executable), None)
    if entry is None:
        raise GraphError(f'{where}: package {node.package} has no executable {node.executable!r}; '
                         f'it has {sorted(e.name for e in scripts)}')
    try:
        factory = getattr(entry.load(), 'node_factory', None)
    except (ImportError, AttributeError) as error:
        raise GraphError(f'{where}: cannot load {entry.value} ({error})') from None
    if factory is None:
        raise GraphError(f'{where}: {entry.value} is not a node main made with main_for; '
                         'run this graph as processes (without --composed)')
    try:
        inspect.signature(factory).bind(context=None, cli_args=[])
    except TypeError:
        raise GraphError(f'{where}: {factory.__qualname__} takes no node options (context, cli_args); '
                         'run this graph as processes (without --composed)') from None
    return factory


def node_cli_args(graph: Graph, node: GraphNode) -> list[str]:
    """The node's ``--ros-args`` (as its process gets them); refuses what cannot be composed."""
    where = f'{graph.path}: node {node.label}'
    if node.arguments:
        raise GraphError(f'{where}: arguments {list(node.arguments)} cannot be passed to a node built '
                         'in-process; run this graph as processes (without --composed)')
    args = node_ros_args(node, graph.path.parent, graph=graph)
    for flag, value in itertools.pairwise(args):
        if flag == '--params-file' and not Path(value).is_file():
            raise GraphError(f'{where}: params file {value} does not exist')
    return args


class ComposedGraph:
    """A graph's nodes on one context and one EventsExecutor; ``stop()`` destroys them."""

    def __init__(self, graph: Graph, context: Context) -> None:
        self.graph, self.context = graph, context
        # Every node's class and arguments first: a bad entry refuses the graph before any node runs.
        self.plan = [(node, entry_point_factory(graph, node), node_cli_args(graph, node))
                     for node in graph.nodes]
        self.nodes: list[Node] = []
        self.executor = EventsExecutor(context=context)

    def start(self) -> None:
        label = ''
        try:
            for node, factory, cli_args in self.plan:
                label = node.label
                built = factory(context=self.context, cli_args=cli_args)
                self.nodes.append(built)
                self.executor.add_node(built)
        except (ParameterError, ConfigurationError) as error:
            self.stop()
            raise GraphError(f'{self.graph.path}: node {label}: {error}') from None
        except BaseException:
            self.stop()
            raise

    def spin_once(self, timeout_sec: float = 0.05) -> None:
        try:
            self.executor.spin_once(timeout_sec=timeout_sec)
        except RuntimeError:
            if self.context.ok():
                raise  # a real error, not the context going away under the wait

    def stop(self) -> None:
        self.executor.shutdown()
        for built in reversed(self.nodes):
            built.destroy_node()
        self.nodes = []

    def __enter__(self) -> ComposedGraph:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def run_composed(graph: Graph, duration: float = 0.0, report: Callable[[str], None] = lambda line: None,
                 ros_args: list[str] | None = None) -> int:
    """Run ``graph`` in this process until SIGINT/SIGTERM or ``duration`` s (0: no limit); 0 when
    every node was built and stopped cleanly. ``ros_args`` (the command line's ``--ros-args``
    sections, program name first; default ``sys.argv``'s) are the context's global arguments:
    they apply to every node, as they would to each node's process."""
    from srl_bringup.cli.ros import ros_arguments

    context = Context()
    rclpy.init(args=ros_args if ros_args is not None else ros_arguments(), context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    stop: list[bool] = []
    handlers = {s: signal.signal(s, lambda *_: stop.append(True)) for s in (signal.SIGINT, signal.SIGTERM)}
    announce_sigint_handled()
    try:
        with ComposedGraph(graph, context) as composed:
            report(f'graph {graph.path.name}: composed {len(composed.nodes)} nodes in one process '
                   f'({", ".join(n.label for n in graph.nodes)}) on one EventsExecutor')
            end = time.monotonic() + duration if duration > 0 else float('inf')
            while not stop and context.ok() and time.monotonic() < end:
                composed.spin_once(0.05)
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        rclpy.try_shutdown(context=context)
    report('graph: stopped; every composed node destroyed')
    return 0
