"""NodeProcess: stopping a process with SIGINT, and telling a clean stop from a failure."""

import sys
import time

from srl_common.processes import NodeProcess

#: A Python process without a SIGINT handler of its own: one still importing, as far as a
#: signal is concerned (Python exits with -SIGINT on an uncaught KeyboardInterrupt).
STARTING = [sys.executable, '-c', 'import time; time.sleep(60)']


def handling(code: int) -> list[str]:
    """A process that handles SIGINT by exiting with ``code``, and says so once it can."""
    return [sys.executable, '-c', 'import signal, sys, time\n'
            f'signal.signal(signal.SIGINT, lambda *_: sys.exit({code}))\n'
            "print('ready', flush=True)\ntime.sleep(60)"]


def wait_ready(process: NodeProcess, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while 'ready' not in process.output():
        assert time.monotonic() < deadline and process.running(), process.output()
        time.sleep(0.02)


def test_a_process_stopped_before_it_handles_sigint_is_interrupted_while_starting(tmp_path):
    process = NodeProcess(STARTING, tmp_path)
    assert process.stop(20) == -2
    assert process.interrupted_while_starting


def test_a_process_that_handles_sigint_reports_its_own_exit_code(tmp_path):
    for code in (0, 3):
        process = NodeProcess(handling(code), tmp_path)
        wait_ready(process)
        assert process.stop(20) == code
        assert not process.interrupted_while_starting


def test_a_process_that_died_of_sigint_on_its_own_is_not_a_stop(tmp_path):
    process = NodeProcess([sys.executable, '-c', 'import os, signal; os.kill(os.getpid(), signal.SIGINT)'],
                          tmp_path)
    assert process.wait(20) == -2
    assert process.stop(20) == -2   # it had already ended: stop() sent nothing
    assert not process.interrupted_while_starting
