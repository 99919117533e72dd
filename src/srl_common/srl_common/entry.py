"""Console-script entry points that survive a Ctrl-C while the node is still importing.

A node executable imports numpy, SciPy, scikit-learn, Pinocchio and rclpy before its ``main``
runs: seconds on a loaded machine. Python's default SIGINT handler ends a Ctrl-C in that time
with a KeyboardInterrupt traceback and exit code -2, which a graph runner or a test reads as
an unclean stop. ``DeferredMain('pkg.module')`` is the console script's target instead
(``<pkg>/executables.py``): it imports the module with SIGINT noted rather than raised, exits
0 without starting the node when one came, and otherwise runs ``module.main`` with the
default handler back in place, having told a ``NodeProcess`` parent that it handles SIGINT
(``announce_sigint_handled``). This module imports nothing heavy.
"""

from __future__ import annotations

import importlib
import signal
import sys
from collections.abc import Callable
from typing import Any

from srl_common.processes import announce_sigint_handled


class DeferredMain:
    """``module.attribute`` as a console-script ``main``, imported under a noting SIGINT handler."""

    def __init__(self, module: str, attribute: str = 'main') -> None:
        self.module, self.attribute = module, attribute

    def target(self) -> Callable[[], Any]:
        return getattr(importlib.import_module(self.module), self.attribute)

    @property
    def node_factory(self) -> Any:
        """The node class behind the executable (``graph --composed`` builds nodes from it)."""
        return getattr(self.target(), 'node_factory', None)

    def __call__(self) -> Any:
        stop_requested: list[bool] = []
        previous = signal.signal(signal.SIGINT, lambda *_: stop_requested.append(True))
        # From here a SIGINT is a clean stop: a NodeProcess (a graph runner, a test) may send it
        # knowing the process is past Python's own start-up, where none can be handled.
        announce_sigint_handled()
        try:
            target = self.target()
        finally:
            signal.signal(signal.SIGINT, previous)
        if stop_requested:
            sys.exit(0)  # stopped before it started: nothing to clean up
        return target()
