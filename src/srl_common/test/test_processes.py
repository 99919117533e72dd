"""NodeProcess: stopping a process with SIGINT, and telling a clean stop from a failure."""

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
