"""NodeProcess: stopping a process with SIGINT, and telling a clean stop from a failure."""

import os
import sys
import time

from srl_common.processes import NodeProcess

#: A Python process without a SIGINT handler of its own: one still importing, as far as a
#: signal is concerned (Python exits with -SIGINT on an uncaught KeyboardInterrupt).
STARTING = [sys.executable, '-c', 'import time; time.sleep(60)']


def on_sigint(action: str, announce: bool = True) -> list[str]:
    """A process that runs ``action`` on SIGINT and, if ``announce``, says it handles SIGINT."""
    return [sys.executable, '-c', 'import signal, sys, time\n'
            f'signal.signal(signal.SIGINT, {action})\n'
            'from srl_common.processes import announce_sigint_handled\n'
            f'{"announce_sigint_handled()" if announce else ""}\n'
            "print('ready', flush=True)\ntime.sleep(60)"]


def handling(code: int, announce: bool = True) -> list[str]:
    """A process that handles SIGINT by exiting with ``code``."""
    return on_sigint(f'lambda *_: sys.exit({code})', announce)


def wait_ready(process: NodeProcess, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while 'ready' not in process.output():
        assert time.monotonic() < deadline and process.running(), process.output()
        time.sleep(0.02)


def test_a_process_stopped_before_it_handles_sigint_is_interrupted_while_starting(tmp_path):
    process = NodeProcess(STARTING, tmp_path)
    assert process.stop(20) == -2
    assert process.interrupted_while_starting


def test_a_process_stopped_while_python_imports_site_is_interrupted_while_starting(tmp_path):
    """A SIGINT during Python's ``site`` import ends it with exit code 1 ("Fatal Python error:
    init_import_site"), before any code of its own ran: stand-in, a handler exiting 1."""
    process = NodeProcess(handling(1, announce=False), tmp_path)
    wait_ready(process)
    assert not process.handles_sigint
    assert process.stop(20) == 1
    assert process.interrupted_while_starting


def test_a_process_that_handles_sigint_reports_its_own_exit_code(tmp_path):
    for code in (0, 1, 3):
        process = NodeProcess(handling(code), tmp_path)
        wait_ready(process)
        assert process.handles_sigint
        assert process.stop(20) == code
        assert not process.interrupted_while_starting


def test_a_process_killed_because_it_ignored_sigint_is_not_a_clean_stop(tmp_path):
    process = NodeProcess(on_sigint('signal.SIG_IGN', announce=False), tmp_path)
    wait_ready(process)
    assert process.stop(0.5) == -9
    assert not process.interrupted_while_starting


def test_a_process_that_died_of_sigint_on_its_own_is_not_a_stop(tmp_path):
    process = NodeProcess([sys.executable, '-c', 'import os, signal; os.kill(os.getpid(), signal.SIGINT)'],
                          tmp_path)
    assert process.wait(20) == -2
    assert process.stop(20) == -2   # it had already ended: stop() sent nothing
    assert not process.interrupted_while_starting


def test_a_node_run_by_run_node_announces_that_it_handles_sigint_and_stops_with_0(tmp_path):
    node = NodeProcess([sys.executable, '-c', 'import sys\nfrom rclpy.node import Node\n'
                        'from srl_common.node_main import run_node\n'
                        "sys.exit(run_node(lambda: Node('announcing')))"], tmp_path)
    deadline = time.monotonic() + 60
    while not node.handles_sigint:
        assert time.monotonic() < deadline and node.running(), node.output()
        time.sleep(0.02)
    assert node.stop(20) == 0
    assert not node.interrupted_while_starting


def test_an_inherited_name_without_its_pipe_writes_nothing(tmp_path, monkeypatch):
    """A process that got the variable but not the descriptor (a child of a child) must not
    write into whatever file has that number."""
    import os

    from srl_common.processes import SIGINT_HANDLED_FD, announce_sigint_handled

    with open(tmp_path / 'unrelated.txt', 'wb') as unrelated:
        monkeypatch.setenv(SIGINT_HANDLED_FD, str(unrelated.fileno()))
        announce_sigint_handled()
        assert SIGINT_HANDLED_FD not in os.environ
    assert (tmp_path / 'unrelated.txt').read_bytes() == b''
    monkeypatch.setenv(SIGINT_HANDLED_FD, 'not a number')
    announce_sigint_handled()  # ignored


def test_a_node_whose_owner_is_killed_stops_as_on_ctrl_c(tmp_path):
    """An owner (a graph runner, a test session) killed with SIGKILL cannot stop its nodes: each
    gets SIGINT from the kernel and stops through its own handler, instead of running on."""
    marker = tmp_path / 'stopped'
    node = on_sigint(f'lambda *_: (open({str(marker)!r}, "w").write("sigint"), sys.exit(0))')
    owner_script = ('import sys, time\nfrom pathlib import Path\n'
                    'from srl_common.processes import NodeProcess\n'
                    f'node = NodeProcess({node!r}, Path({str(tmp_path)!r}))\n'
                    "print('pid', node.process.pid, flush=True)\n"
                    "while not node.handles_sigint:\n    time.sleep(0.01)\n"
                    "print('ready', flush=True)\ntime.sleep(60)")
    owner = NodeProcess([sys.executable, '-c', owner_script], tmp_path / 'owner')
    wait_ready(owner)
    node_pid = int(owner.output().split('pid ')[1].split()[0])
    owner.process.kill()  # SIGKILL: no handler, no cleanup of its own
    owner.wait(20)
    deadline = time.monotonic() + 30
    while not marker.exists():
        assert time.monotonic() < deadline, 'the orphaned node did not get SIGINT'
        time.sleep(0.02)
    assert marker.read_text() == 'sigint'
    _wait_gone(node_pid)


def test_a_node_whose_owner_died_before_it_was_ready_stops_at_once(monkeypatch):
    """The owner gone (exited, or a zombie) before the node armed the signal: the node interrupts
    itself; a live parent that is not the owner (a wrapper) arms nothing."""
    import signal

    from srl_common import processes

    received = []
    monkeypatch.setattr(os, 'kill', lambda pid, sig: received.append((pid, sig)))
    monkeypatch.setattr(os, 'getppid', lambda: 1)
    monkeypatch.setattr(processes, '_alive', lambda pid: False)
    assert processes.stop_when_parent_exits(4242)
    assert received == [(os.getpid(), signal.SIGINT)]
    monkeypatch.setattr(processes, '_alive', lambda pid: True)
    assert not processes.stop_when_parent_exits(4242)
    assert received == [(os.getpid(), signal.SIGINT)]


def test_a_zombie_is_not_alive(tmp_path):
    import subprocess

    from srl_common.processes import _alive

    child = subprocess.Popen([sys.executable, '-c', 'pass'])
    assert _alive(os.getpid())
    deadline = time.monotonic() + 30
    while _alive(child.pid):  # exits, and stays a zombie until waited for
        assert time.monotonic() < deadline
        time.sleep(0.01)
    assert child.poll() == 0  # reaped only now: it was a zombie while not alive
    assert not _alive(child.pid)


def _wait_gone(pid: int, timeout: float = 30.0) -> None:
    """Until ``pid`` has exited: gone, or a zombie its new parent has not reaped (not every
    container's init reaps)."""
    from pathlib import Path

    deadline = time.monotonic() + timeout
    stat = Path(f'/proc/{pid}/stat')
    while True:
        try:
            if stat.read_text().rsplit(')', 1)[1].split()[0] in ('Z', 'X'):
                return
        except (FileNotFoundError, ProcessLookupError):
            return
        assert time.monotonic() < deadline, f'process {pid} still runs'
        time.sleep(0.02)
