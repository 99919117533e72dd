"""Node executables as separate processes: locate them, pass ``--ros-args``, stop with SIGINT.

Used by the test harness, the demo and graph runners (launch is not installable here).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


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


class NodeProcess:
    """A node executable running as a separate process, stopped with SIGINT."""

    def __init__(self, command: Sequence[str], log_dir: Path, env: Mapping[str, str] | None = None
                 ) -> None:
        self.command = list(command)
        log_dir.mkdir(parents=True, exist_ok=True)
        stem = Path(self.command[0]).name
        self.stdout_path = log_dir / f'{stem}.{os.getpid()}.{time.monotonic_ns()}.out'
        self._log = open(self.stdout_path, 'wb')
        self._interrupted = False
        self.process = subprocess.Popen(
            self.command, stdout=self._log, stderr=subprocess.STDOUT,
            env={**os.environ, 'PYTHONUNBUFFERED': '1', **(env or {})})

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.stdout_path.read_text(errors='replace')

    def running(self) -> bool:
        return self.process.poll() is None

    @property
    def interrupted_while_starting(self) -> bool:
        """Ended by the SIGINT ``stop()`` sent, before it could handle one.

        A node handles Ctrl-C once its imports are done (``srl_common.node_main``) and exits 0;
        a SIGINT that lands while Python is still starting or importing kills the process with
        the signal (exit code -SIGINT). Nothing ran yet, so for whoever stopped it that is a
        clean stop too.
        """
        return self._interrupted and self.process.returncode == -signal.SIGINT

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, wait, return the exit code (SIGKILL and -9 if it does not stop)."""
        if self.process.poll() is None:
            self._interrupted = True
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._log.close()
        return self.process.returncode

    def wait(self, timeout: float = 20.0) -> int:
        """Wait for the process to exit on its own; return its exit code."""
        code = self.process.wait(timeout)
        self._log.close()
        return code
