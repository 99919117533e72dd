"""Graph files: which nodes make up a graph, and a runner that starts them as processes.

A graph file is YAML (the same file is read by ``launch/graph.launch.py`` on ROS machines)::

    description: what the graph does
    nodes:
      - package: sim_robots            # required
        executable: panda              # required
        name: panda                    # optional node name (__node:=)
        params_files:                  # optional; 'pkg://<package>/<path>' is in the
          - pkg://sim_robots/config/panda.yaml        # package's share directory, other
        parameters: {mode: planar}     # relative paths are relative to the graph file
        remappings: {srl/command: /srl/robots/command}
        arguments: []                  # optional arguments before --ros-args
      - package: robot_state_publisher # apt machines: TF of a robot of this graph
        executable: robot_state_publisher
        description_of: panda          # robot_description := the URDF node 'panda' publishes
        remappings: {joint_states: /panda/joint_states}

``description_of`` names a ``sim_robots`` robot node of the same graph: the node gets the
parameter ``robot_description``, the URDF that robot publishes with its params files and
parameters (``sim_robots.offline.robot_description``), as robot_state_publisher needs it at
start (in Jazzy it takes the description as a parameter only).

A graph is given as a path or by the name of an installed graph (``full_system`` or
``full_system.yaml``: ``share/srl_bringup/graphs/``, ``find_graph``).

The runner (``run_graph``) starts every node as a separate process
(``srl_common.processes.NodeProcess``) in the file's order and stops them all with SIGINT
in reverse order. ``srl_bringup.graph.composed`` runs the same file in one process instead.
This module has no rclpy import.
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from srl_common.processes import NodeProcess, executable_path, ros_args

PACKAGE_PREFIX = 'pkg://'
NODE_KEYS = {'package', 'executable', 'name', 'params_files', 'parameters', 'remappings', 'arguments',
             'description_of'}
#: Executables of ``sim_robots`` that publish a robot description (``description_of``).
DESCRIBED_ROBOTS = ('panda', 'extra_finger', 'planar_xra')


class GraphError(ValueError):
    """A graph file that cannot be run; the message names the file, node and fix."""


@dataclass(frozen=True)
class GraphNode:
    package: str
    executable: str
    name: str = ''
    params_files: tuple[str, ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)
    remappings: dict[str, str] = field(default_factory=dict)
    arguments: tuple[str, ...] = ()
    description_of: str = ''

    @property
    def label(self) -> str:
        return self.name or self.executable


@dataclass(frozen=True)
class Graph:
    path: Path
    description: str
    nodes: tuple[GraphNode, ...]


def share_directory(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package))


def resolve_params_file(entry: str, graph_dir: Path, share: Callable[[str], Path] = share_directory) -> Path:
    """A params file path: ``pkg://<package>/<path>`` or relative to the graph file."""
    if entry.startswith(PACKAGE_PREFIX):
        package, _, rest = entry[len(PACKAGE_PREFIX) :].partition('/')
        return share(package) / rest
    path = Path(entry)
    return path if path.is_absolute() else graph_dir / path


def installed_graphs(share: Callable[[str], Path] = share_directory) -> dict[str, Path]:
    """The graphs srl_bringup installs (``share/srl_bringup/graphs/*.yaml``), by name (no suffix)."""
    try:
        folder = share('srl_bringup') / 'graphs'
    except Exception:
        return {}
    return {p.stem: p for p in sorted(folder.glob('*.yaml'))}


def find_graph(name: Path | str, share: Callable[[str], Path] = share_directory) -> Path:
    """``name`` if it is a file, else the installed graph of that name (with or without
    ``.yaml``); ``GraphError`` listing the installed graphs when neither exists."""
    path = Path(name)
    if path.is_file():
        return path
    graphs = installed_graphs(share)
    if len(path.parts) == 1:
        stem = path.name[:-5] if path.name.endswith('.yaml') else path.name
        if stem in graphs:
            return graphs[stem]
    known = ', '.join(graphs) or 'none (build the workspace and source install/setup.bash)'
    raise GraphError(f'{path}: no such graph file, nor an installed graph of that name; give a path '
                     f'or one of the installed graphs: {known}')


def load_graph(path: Path | str) -> Graph:
    """Read and check a graph file (a path or an installed graph's name, ``find_graph``);
    ``GraphError`` for anything that does not fit the format."""
    path = find_graph(path) if not Path(path).exists() else Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except OSError as error:
        raise GraphError(f'{path}: cannot read ({error.strerror})') from None
    except yaml.YAMLError as error:
        raise GraphError(f'{path}: not valid YAML ({error})') from None
    if not isinstance(document, dict) or not isinstance(document.get('nodes'), list) or not document['nodes']:
        raise GraphError(f'{path}: needs a non-empty list "nodes"')
    nodes = []
    for index, entry in enumerate(document['nodes']):
        where = f'{path}: node {index}'
        if not isinstance(entry, dict):
            raise GraphError(f'{where}: must be a mapping with package and executable')
        unknown = set(entry) - NODE_KEYS
        if unknown:
            raise GraphError(f'{where}: unknown keys {sorted(unknown)}; allowed: {sorted(NODE_KEYS)}')
        if not entry.get('package') or not entry.get('executable'):
            raise GraphError(f'{where}: package and executable are required')
        for key, kind in (
            ('parameters', dict),
            ('remappings', dict),
            ('params_files', list),
            ('arguments', list),
        ):
            if not isinstance(entry.get(key, kind()), kind):
                raise GraphError(f'{where}: {key} must be a {kind.__name__}')
        nodes.append(
            GraphNode(
                str(entry['package']),
                str(entry['executable']),
                str(entry.get('name') or ''),
                tuple(str(p) for p in entry.get('params_files', [])),
                dict(entry.get('parameters', {})),
                {str(k): str(v) for k, v in entry.get('remappings', {}).items()},
                tuple(str(a) for a in entry.get('arguments', [])),
                str(entry.get('description_of') or ''),
            )
        )
    labels = [n.label for n in nodes]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    if duplicates:
        raise GraphError(f'{path}: node names {duplicates} appear twice; give each a unique name')
    by_label = {n.label: n for n in nodes}
    for node in nodes:
        robot = by_label.get(node.description_of)
        if node.description_of and (robot is None or robot.package != 'sim_robots'
                                    or robot.executable not in DESCRIBED_ROBOTS):
            robots = sorted(n.label for n in nodes
                            if n.package == 'sim_robots' and n.executable in DESCRIBED_ROBOTS)
            raise GraphError(f'{path}: node {node.label}: description_of {node.description_of!r} is not a '
                             'robot '
                             f'of this graph; its robots are {robots}')
    return Graph(path, str(document.get('description', '')), tuple(nodes))


def description_parameters(graph: Graph, node: GraphNode, share: Callable[[str], Path] = share_directory
                           ) -> dict[str, str]:
    """``{'robot_description': URDF}`` for a node with ``description_of`` (else empty): the text
    the named robot node publishes, from its params files and parameters in this graph."""
    if not node.description_of:
        return {}
    from sim_robots.offline import robot_description
    from srl_common.parameters import ParameterError

    robot = next(n for n in graph.nodes if n.label == node.description_of)
    files = [str(resolve_params_file(f, graph.path.parent, share)) for f in robot.params_files]
    try:
        text = robot_description(robot.executable, files, robot.label, **robot.parameters)
    except (ParameterError, ValueError, OSError) as error:
        raise GraphError(f'{graph.path}: node {node.label}: cannot describe robot {robot.label}: '
                         f'{error}') from None
    return {'robot_description': text}


def node_ros_args(
    node: GraphNode, graph_dir: Path, share: Callable[[str], Path] = share_directory,
    graph: Graph | None = None
) -> list[str]:
    """``node``'s ``--ros-args`` list: name, params files (in order), parameters (with
    ``description_of``'s ``robot_description`` when ``graph`` is given), remappings."""
    args = ros_args(node.parameters, node.remappings, None, node.name or None)
    files = []
    for entry in node.params_files:
        files += ['--params-file', str(resolve_params_file(entry, graph_dir, share))]
    described = []
    if node.description_of:
        if graph is None:
            raise GraphError(f'node {node.label}: description_of needs the graph it is in')
        for name, value in description_parameters(graph, node, share).items():
            # A JSON string is a YAML double-quoted scalar: rcl reads the URDF back exactly.
            described += ['-p', f'{name}:={json.dumps(value)}']
    return [args[0], *files, *described, *args[1:]]


def node_command(
    node: GraphNode, graph_dir: Path, share: Callable[[str], Path] = share_directory,
    graph: Graph | None = None
) -> list[str]:
    """The command line that starts ``node``: executable, arguments, ``--ros-args``."""
    args = node_ros_args(node, graph_dir, share, graph)
    return [str(executable_path(node.package, node.executable)), *node.arguments, *args]


#: Packages graph files name that come from a ROS apt installation only (not on PyPI).
APT_ONLY = {'robot_state_publisher': 'ros-jazzy-robot-state-publisher'}


def unknown_package(graph: Graph, node: GraphNode) -> GraphError:
    if node.package in APT_ONLY:
        return GraphError(
            f'{graph.path}: node {node.label}: no package {node.package!r} is installed: it comes with ROS '
            f'from apt (sudo apt install {APT_ONLY[node.package]}); this graph is for apt machines')
    return GraphError(
        f'{graph.path}: node {node.label}: no package {node.package!r} is installed '
        '(check the name; build the workspace and source install/setup.bash)'
    )


class GraphRunner:
    """Starts a graph's nodes as processes; ``stop()`` SIGINTs them all (reverse order).

    ``ros_args`` (``--ros-args`` sections, e.g. ``['--ros-args', '--log-level', 'debug']``) end
    every node's command line, after the graph's own: rcl reads every section, later wins."""

    def __init__(self, graph: Graph, log_dir: Path, ros_args: Sequence[str] = ()) -> None:
        self.graph, self.log_dir, self.ros_args = graph, Path(log_dir), list(ros_args)
        self.processes: list[tuple[GraphNode, NodeProcess]] = []
        self.unstarted: list[str] = []

    def start(self) -> None:
        from ament_index_python.packages import PackageNotFoundError

        for node in self.graph.nodes:
            try:
                command = [*node_command(node, self.graph.path.parent, graph=self.graph), *self.ros_args]
            except PackageNotFoundError:
                self.stop()
                raise unknown_package(self.graph, node) from None
            except GraphError:
                self.stop()
                raise
            if not Path(command[0]).exists():
                self.stop()
                raise GraphError(
                    f'{self.graph.path}: node {node.label}: no executable {command[0]} '
                    '(build the workspace and source install/setup.bash)'
                )
            self.processes.append((node, NodeProcess(command, self.log_dir)))

    def exited(self) -> list[tuple[GraphNode, int]]:
        """Nodes whose process has ended, with the exit code."""
        return [(n, p.process.returncode) for n, p in self.processes if not p.running()]

    def stop(self, timeout: float = 10.0) -> dict[str, int]:
        """Stop every node (reverse order); their exit codes, 0 for a node interrupted while it
        was still starting (``NodeProcess.interrupted_while_starting``), listed in ``self.unstarted``."""
        codes = {}
        for node, process in reversed(self.processes):
            code = process.stop(timeout)
            if process.interrupted_while_starting:
                self.unstarted.append(node.label)
                code = 0
            codes[node.label] = code
        self.processes = []
        return codes

    def __enter__(self) -> GraphRunner:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def run_graph(
    graph: Graph, log_dir: Path, duration: float = 0.0, report: Callable[[str], None] = lambda line: None,
    ros_args: Sequence[str] = ()
) -> int:
    """Run until SIGINT/SIGTERM, ``duration`` s (0: no limit) or a node exits; 0 when every
    node then stops with exit code 0. ``ros_args``: see ``GraphRunner``."""
    stop = []
    handlers = {s: signal.signal(s, lambda *_: stop.append(True)) for s in (signal.SIGINT, signal.SIGTERM)}
    runner = GraphRunner(graph, log_dir, ros_args)
    try:
        runner.start()
        report(
            f'graph {graph.path.name}: started {len(graph.nodes)} nodes '
            f'({", ".join(n.label for n in graph.nodes)}); logs in {log_dir}'
        )
        end = time.monotonic() + duration if duration > 0 else float('inf')
        while not stop and time.monotonic() < end and not runner.exited():
            time.sleep(0.05)
        for node, code in runner.exited():
            report(f'graph: node {node.label} exited early with code {code}')
        early = bool(runner.exited())
        codes = runner.stop()
    finally:
        runner.stop()
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    failed = {label: code for label, code in codes.items() if code != 0}
    if runner.unstarted:
        report(f'graph: stopped while still starting (a clean stop): {", ".join(runner.unstarted)}')
    report('graph: stopped; ' + (f'exit codes {failed}' if failed else 'every node exited with 0'))
    return 1 if failed or early else 0
