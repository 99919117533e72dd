"""Test harness for the workspace: isolated ROS domains, node processes, message fillers.

launch_testing is not installable here, so the process handling is written once, in this
pytest plugin (loaded by the workspace's root ``conftest.py``):

* ``pytest_configure`` claims a free ``ROS_DOMAIN_ID`` for the whole run (an exclusive lock
  file per id) and sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, so parallel runs on one
  machine never hear each other; child processes inherit both.
* ``ros_node`` gives a test an rclpy node on its own context with an EventsExecutor.
* ``node_process`` starts a node executable as a separate process with ``--ros-args``
  (parameters, remaps), waits until it is in the graph, and at teardown stops it with
  SIGINT and checks that it exited cleanly.
"""

from __future__ import annotations

import dataclasses
import fcntl
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings as hypothesis_settings

from srl_common.processes import NodeProcess, executable_path, ros_args

# Every property-based test draws the same examples on every machine and run: derandomized (from
# a hash of the test), no example database carried between runs, no deadline (no wall clock).
# A test's own @settings override only what it names.
hypothesis_settings.register_profile('srl', derandomize=True, database=None, deadline=None, print_blob=False)
hypothesis_settings.load_profile('srl')

DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / 'srl_ros_domain_locks'
#: Domain ids this harness may claim (0 is left to interactive use).
DOMAIN_IDS = range(1, 101)
_domain_lock = None


def claim_domain_id() -> int:
    """Lock and return a ROS domain id no other test run on this machine holds."""
    global _domain_lock
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = os.getpid() % len(DOMAIN_IDS)
    for offset in range(len(DOMAIN_IDS)):
        domain = DOMAIN_IDS[(start + offset) % len(DOMAIN_IDS)]
        handle = open(DOMAIN_LOCK_DIR / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        _domain_lock = handle  # held (and so the id kept) until this process exits
        return domain
    raise RuntimeError(f'all ROS domain ids {DOMAIN_IDS} are held by other test runs')


def pytest_configure(config: pytest.Config) -> None:
    os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')


def pytest_report_header(config: pytest.Config) -> str:
    return (f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}")


# ---------------------------------------------------------------------------------------
# In-process node


class RosTestNode:
    """An rclpy node on a private context, with bounded spinning helpers."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 20.0) -> bool:
        """Spin until ``predicate()`` is true or ``timeout`` seconds pass; return it."""
        deadline = time.monotonic() + timeout
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return predicate()
            self.executor.spin_once(timeout_sec=min(0.05, remaining))
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.05, deadline - time.monotonic()))

    def wait_for_node(self, fully_qualified_name: str, timeout: float = 15.0) -> bool:
        """Wait until a node of that name (e.g. ``/ns/talker``) is in the ROS graph."""

        def present() -> bool:
            names = {(ns.rstrip('/') + '/' + n) for n, ns in
                     self.node.get_node_names_and_namespaces()}
            return fully_qualified_name in names

        return self.spin_until(present, timeout)

    def wait_for_publisher(self, topic: str, timeout: float = 15.0) -> bool:
        return self.spin_until(lambda: self.node.count_publishers(topic) > 0, timeout)

    def wait_for_subscriber(self, topic: str, timeout: float = 15.0) -> bool:
        return self.spin_until(lambda: self.node.count_subscribers(topic) > 0, timeout)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros_context() -> Iterator[Any]:
    """A private, initialised rclpy Context for one test (for nodes the test builds itself)."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def ros_node(request: pytest.FixtureRequest) -> Iterator[RosTestNode]:
    """An in-process rclpy node (private context, EventsExecutor) for one test."""
    node = RosTestNode('test_' + ''.join(c if c.isalnum() else '_' for c in request.node.name)[:50])
    yield node
    node.close()


# ---------------------------------------------------------------------------------------
# Honest parameters

#: Declared by rclpy itself (its clock takes use_sim_time at run time; the type description
#: service is rclpy's), not by a node's table.
RCLPY_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})


def check_parameters_honest(node: Any, effects: Mapping[str, tuple[Any, Callable[[], Any]]],
                            after_set: Callable[[], None] | None = None) -> dict[str, str]:
    """Set every parameter of a running ``node`` and check that it is honest.

    ``effects[name] = (new_value, probe)``: ``probe()`` reads what the node uses for ``name``
    (a runner's derived object, or the namespace the runner reads at use time); after the set
    it must equal ``new_value`` (floats within 1e-12 relative). Every writable parameter needs
    an entry (a new writable row without one fails here: give it an effect or make it
    read-only); every read-only one must be refused with a reason naming it. ``after_set`` runs
    after each set (e.g. a spin). Returns the refusal reasons by name.
    """
    from rclpy.parameter import Parameter

    names = sorted(n for n in node._parameters
                   if n not in RCLPY_PARAMETERS and not n.startswith('qos_overrides.'))
    descriptors = dict(zip(names, node.describe_parameters(names), strict=True))
    writable = [n for n in names if not descriptors[n].read_only]
    missing = sorted(set(writable) - set(effects))
    assert not missing, f'writable parameters without a checked effect: {missing}'
    unknown = sorted(set(effects) - set(writable))
    assert not unknown, f'effects given for parameters that are not writable: {unknown}'
    reasons = {}
    for name in names:
        current = node._parameters[name].value  # an empty list declared by type has no value
        if current is None:
            current = {Parameter.Type.STRING_ARRAY.value: ['x'], Parameter.Type.DOUBLE_ARRAY.value: [1.0],
                       Parameter.Type.INTEGER_ARRAY.value: [1]}[descriptors[name].type]
        if name in effects:
            value, probe = effects[name]
            assert value != current, f'{name}: pick a value other than the current {current!r}'
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert result.successful, f'{name} := {value!r} refused: {result.reason}'
            if after_set is not None:
                after_set()
            observed = probe()
            if isinstance(value, float):
                assert observed == pytest.approx(value, rel=1e-12), (
                    f'{name}: set {value!r}, node uses {observed!r}')
            else:
                observed = list(observed) if isinstance(observed, (tuple, list)) or hasattr(
                    observed, 'tolist') else observed
                assert observed == value, f'{name}: set {value!r}, node uses {observed!r}'
        else:
            result = node.set_parameters([Parameter(name, value=current)])[0]
            assert not result.successful, f'read-only {name} accepted a run-time set'
            assert name in result.reason and 'read-only' in result.reason, result.reason
            reasons[name] = result.reason
    return reasons


# ---------------------------------------------------------------------------------------
# Node processes


class NodeProcesses:
    """Factory behind the ``node_process`` fixture; stops everything it started."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: list[NodeProcess] = []

    def __call__(self, package: str, executable: str, *, parameters: Mapping[str, Any] | None = None,
                 remappings: Mapping[str, str] | None = None, params_file: str | None = None,
                 name: str | None = None, extra_args: Sequence[str] = (),
                 ready: Callable[[], bool] | None = None, timeout: float = 60.0) -> NodeProcess:
        """Start ``ros2 run package executable --ros-args ...``; wait until ``ready()``."""
        command = [str(executable_path(package, executable)), *extra_args,
                   *ros_args(parameters, remappings, params_file, name)]
        return self.command(command, ready=ready, timeout=timeout)

    def command(self, command: Sequence[str], *, ready: Callable[[], bool] | None = None,
                timeout: float = 60.0) -> NodeProcess:
        """Start any command as a node process; wait until ``ready()`` (polled) is true.

        ``timeout`` only bounds a process that never gets ready: a loaded machine may take tens
        of seconds to import and match, and how fast it does is not what a test checks."""
        proc = NodeProcess(command, self.log_dir)
        self.started.append(proc)
        if ready is not None:
            deadline = time.monotonic() + timeout
            while not ready():
                name = Path(command[0]).name
                if not proc.running():
                    raise AssertionError(
                        f'{name} exited with {proc.process.returncode} before it was ready:'
                        f'\n{proc.output()}')
                if time.monotonic() > deadline:
                    raise AssertionError(f'{name} not ready after {timeout} s:\n{proc.output()}')
        return proc

    def stop_all(self) -> list[tuple[NodeProcess, int]]:
        return [(proc, proc.stop()) for proc in self.started if not proc._log.closed]


@pytest.fixture
def node_process(tmp_path: Path) -> Iterator[NodeProcesses]:
    """Start node executables as processes; at teardown SIGINT them and require exit 0."""
    processes = NodeProcesses(tmp_path / 'node_logs')
    yield processes
    failures = [f'{Path(p.command[0]).name} exited with {code}:\n{p.output()}'
                for p, code in processes.stop_all() if code != 0]
    assert not failures, '\n'.join(failures)


# ---------------------------------------------------------------------------------------
# Message fillers


def fill_message(msg_class: type, seed: int = 0) -> Any:
    """An instance of ``msg_class`` with every field set to a deterministic non-default value.

    Used to check that every field survives a round trip (process to process, through a bag).
    """
    msg = msg_class()
    for index, (name, type_name) in enumerate(msg_class.get_fields_and_field_types().items()):
        setattr(msg, name, _value_for(type_name, seed + 7 * index + 1))
    return msg


def _value_for(type_name: str, seed: int) -> Any:
    import importlib
    from array import array

    if type_name.startswith('sequence<') or type_name.endswith(']'):
        if type_name.startswith('sequence<'):
            inner = type_name[len('sequence<'):-1].split(',')[0]
            count = 3
        else:
            inner, _, size = type_name[:-1].partition('[')
            count = int(size)
        values = [_value_for(inner, seed + k) for k in range(count)]
        codes = {'double': 'd', 'float': 'f', 'uint8': 'B', 'octet': 'B', 'int8': 'b',
                 'uint16': 'H', 'int16': 'h', 'uint32': 'I', 'int32': 'i', 'uint64': 'Q',
                 'int64': 'q'}
        if inner in codes and type_name.startswith('sequence<'):
            return array(codes[inner], values)
        return values
    if type_name in ('double', 'float'):
        return float(seed) + 0.25
    if type_name == 'boolean':
        return seed % 2 == 1
    if type_name in ('uint8', 'octet', 'int8', 'uint16', 'int16', 'uint32', 'int32', 'uint64',
                     'int64', 'char'):
        return seed % 100
    if type_name.startswith('string'):
        return f'value_{seed}'
    package, _, name = type_name.partition('/')
    module = importlib.import_module(f'{package}.msg')
    return fill_message(getattr(module, name), seed)


def message_to_dict(msg: Any) -> Any:
    """A plain-Python view of a message (rclpy, rosbags or mcap_ros2), for comparisons."""
    from array import array

    import numpy as np

    if isinstance(msg, (bool, int, float, str)):
        return msg
    if isinstance(msg, bytes):
        return list(msg)
    if isinstance(msg, (list, tuple, array, np.ndarray)):
        return [message_to_dict(v) for v in (msg.tolist() if isinstance(msg, np.ndarray) else msg)]
    if hasattr(msg, 'get_fields_and_field_types'):
        names = list(msg.get_fields_and_field_types())
    elif dataclasses.is_dataclass(msg):
        names = [f.name for f in dataclasses.fields(msg)
                 if not f.name.startswith('__') and not f.name.isupper()]  # constants, __msgtype__
    else:
        names = [n for n in dir(msg) if not n.startswith('_') and not n.isupper()
                 and not callable(getattr(msg, n))]
    return {name: message_to_dict(getattr(msg, name)) for name in names}
