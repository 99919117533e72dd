"""Node executables as separate processes: locate them, pass ``--ros-args``, stop with SIGINT.

Used by the test harness, the demo and graph runners (launch is not installable here).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import stat
import subprocess
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: The environment variable naming the pipe a child announces on that it handles SIGINT.
SIGINT_HANDLED_FD = 'SRL_SIGINT_HANDLED_FD'
#: The environment variable with the process id of the ``NodeProcess``'s owner.
PARENT_PID = 'SRL_PARENT_PID'
#: Linux prctl option: the signal the kernel sends this process when its parent exits.
_PR_SET_PDEATHSIG = 1


def executable_path(package: str, executable: str) -> Path:
    """Where ``ros2 run package executable`` finds the executable: ``<prefix>/lib/<pkg>/``."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(package)) / 'lib' / package / executable


def ros_args(parameters: Mapping[str, Any] | None = None,
             remappings: Mapping[str, str] | None = None,
             params_file: str | os.PathLike | None = None,
             name: str | None = None) -> list[str]:
    """A ``--ros-args`` argument list for parameters, a parameter file and remappings."""
    args = ['--ros-args']
    if name:
        args += ['-r', f'__node:={name}']
    if params_file:
        args += ['--params-file', str(params_file)]
    for key, value in (parameters or {}).items():
        args += ['-p', f'{key}:={_param_literal(value)}']
    for source, target in (remappings or {}).items():
        args += ['-r', f'{source}:={target}']
    return args


def _param_literal(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_param_literal(v) for v in value) + ']'
    if isinstance(value, str):
        return f"'{value}'" if value == '' or any(c in value for c in ' :,[]') else value
    return repr(value)


def announce_sigint_handled() -> None:
    """Tell the ``NodeProcess`` that started this process that a SIGINT is handled from now on,
    and ask for a SIGINT when that process ends (Linux).

    Called where a process's own stop handling begins (``srl_common.entry.DeferredMain``,
    ``srl_common.node_main.run_node``); nothing happens in a process not started by a
    ``NodeProcess``. The names leave the environment, so a child started later does not see them;
    a descriptor that is not a pipe (a name inherited without its pipe) is left alone.

    A parent killed without stopping its nodes (a runner or a test session ended with SIGKILL)
    would leave them running; with the kernel's parent-death signal each stops as on Ctrl-C. It
    is armed before the announcement, so an owner that has seen one can rely on it.
    """
    name = os.environ.pop(SIGINT_HANDLED_FD, None)
    parent = os.environ.pop(PARENT_PID, None)
    if name is None:
        return
    if parent is not None:
        stop_when_parent_exits(int(parent))
    try:
        fd = int(name)
        if stat.S_ISFIFO(os.fstat(fd).st_mode):
            os.write(fd, b'1')
            os.close(fd)
    except (OSError, ValueError):
        pass  # the parent is gone or the name is not ours: there is no one to tell


def stop_when_parent_exits(parent_pid: int) -> bool:
    """Have the kernel send SIGINT to this process when ``parent_pid``, the ``NodeProcess`` owner
    that started it, exits (``prctl(PR_SET_PDEATHSIG)``; Linux). An owner already gone sends it
    now. False where nothing was armed: not Linux, or the parent is another live process (a
    wrapper that forked), whose end says nothing about the owner's.

    The kernel signals when the thread that started the child ends: ``NodeProcess`` is started
    from a thread that lives as long as its processes (every runner and test here starts them
    from the main thread).
    """
    if os.getppid() != parent_pid:
        if not _alive(parent_pid):  # the owner died before this process could arm the signal
            os.kill(os.getpid(), signal.SIGINT)
            return True
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGINT), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != parent_pid:  # it died between the check and the prctl: no signal will come
        os.kill(os.getpid(), signal.SIGINT)
    return True


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (on Linux a zombie, exited but not yet reaped, does not)."""
    if Path('/proc/self').exists():
        try:
            return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] not in ('Z', 'X')
        except FileNotFoundError:
            return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


class NodeProcess:
    """A node executable running as a separate process, stopped with SIGINT.

    The child gets a pipe (its descriptor in ``SRL_SIGINT_HANDLED_FD``) on which it announces,
    with ``announce_sigint_handled()``, that it handles SIGINT from then on: ``stop()`` can then
    tell a node it stopped while it was still starting from one that failed to stop.
    """

    def __init__(self, command: Sequence[str], log_dir: Path, env: Mapping[str, str] | None = None
                 ) -> None:
        self.command = list(command)
        log_dir.mkdir(parents=True, exist_ok=True)
        stem = Path(self.command[0]).name
        self.stdout_path = log_dir / f'{stem}.{os.getpid()}.{time.monotonic_ns()}.out'
        self._log = open(self.stdout_path, 'wb')
        self._interrupted = False
        self._handled_sigint_when_interrupted = False
        self._killed = False
        self._handles_sigint = False
        self._announcement, announce = os.pipe()
        os.set_blocking(self._announcement, False)
        try:
            self.process = subprocess.Popen(
                self.command, stdout=self._log, stderr=subprocess.STDOUT, pass_fds=(announce,),
                env={**os.environ, 'PYTHONUNBUFFERED': '1', SIGINT_HANDLED_FD: str(announce),
                     PARENT_PID: str(os.getpid()), **(env or {})})
        finally:
            os.close(announce)

    @property
    def handles_sigint(self) -> bool:
        """Whether the process has announced that it handles SIGINT (``announce_sigint_handled``)."""
        if not self._handles_sigint and self._announcement >= 0:
            with contextlib.suppress(BlockingIOError):  # nothing announced yet
                self._handles_sigint = bool(os.read(self._announcement, 1))
        return self._handles_sigint

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.stdout_path.read_text(errors='replace')

    def running(self) -> bool:
        return self.process.poll() is None

    @property
    def interrupted_while_starting(self) -> bool:
        """Ended by the SIGINT ``stop()`` sent, before it announced that it handles one.

        A node handles Ctrl-C once its imports are done (``srl_common.node_main``) and exits 0.
        A SIGINT that lands earlier ends it some other way: killed by the signal (exit code
        -SIGINT) while Python starts or imports, or exit code 1 with "Fatal Python error:
        init_import_site" while Python imports ``site`` (measured here: a SIGINT 10-30 ms after
        the start). Nothing ran yet, so for whoever stopped it that is a clean stop too.
        """
        return (self._interrupted and not self._handled_sigint_when_interrupted and not self._killed
                and self.process.returncode != 0)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, wait, return the exit code (SIGKILL and -9 if it does not stop)."""
        if self.process.poll() is None:
            self._interrupted = True
            self._handled_sigint_when_interrupted = self.handles_sigint
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self._killed = True
                self.process.kill()
                self.process.wait()
        self._close_files()
        return self.process.returncode

    def wait(self, timeout: float = 20.0) -> int:
        """Wait for the process to exit on its own; return its exit code."""
        code = self.process.wait(timeout)
        self._close_files()
        return code

    def _close_files(self) -> None:
        self._log.close()
        if self._announcement >= 0:
            os.close(self._announcement)  # handles_sigint keeps what it read
            self._announcement = -1
