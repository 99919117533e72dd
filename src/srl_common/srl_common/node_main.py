"""The one entry-point pattern every node executable uses.

``main()`` of each node package is ``run_node(SomeNode)``: it initialises rclpy, spins the
node on the EventsExecutor (the MultiThreadedExecutor loses messages in this Jazzy rclpy,
ros2/rclpy#1452), exits 0 on Ctrl-C (also when rclpy's signal handler shuts the context down
first and the executor raises ``ExternalShutdownException``), and turns a refused parameter
or calibration file into one clear log line and exit code 2 instead of a traceback.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from srl_common.parameters import ParameterError
from srl_common.processes import announce_sigint_handled

#: Exit code of a node that refused its configuration at start.
EXIT_BAD_CONFIGURATION = 2


class ConfigurationError(ValueError):
    """A configuration (parameter file, calibration file) the node refuses at start."""


def run_node(node_factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node with ``node_factory`` and spin it until shutdown; return the exit code."""
    node = None
    code = 0
    try:
        announce_sigint_handled()  # inside the try that makes a Ctrl-C a clean stop
        rclpy.init(args=args)  # inside: a Ctrl-C here is a clean stop too
        node = node_factory()
        freeze_startup_objects()
        executor = EventsExecutor()
        executor.add_node(node)
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        # A stop from outside (Ctrl-C, SIGTERM via rclpy's handler, rclpy.shutdown()) is a
        # clean stop whichever of the two the race between the signal handler and the
        # executor delivers.
        pass
    except (ParameterError, ConfigurationError) as error:
        rclpy.logging.get_logger('srl').fatal(str(error))
        code = EXIT_BAD_CONFIGURATION
    except RuntimeError:
        if rclpy.ok():
            raise
        # Ctrl-C while the node was being built: the context vanished under it; a clean stop.
    finally:
        if node is not None:
            node.destroy_node()
        try:
            rclpy.try_shutdown()
        except RuntimeError:
            # rclpy's SIGINT handler shuts the context down from its own thread, without the
            # lock try_shutdown takes: losing that race raises 'rcl_shutdown already called'.
            if rclpy.ok():
                raise
    return code


def freeze_startup_objects() -> None:
    """Move every object alive now (modules, the node) out of the garbage collector's reach.

    A full collection walks every tracked object: ~90 000 in a decoder process with scipy
    loaded, 33 ms measured here, on the callback thread: a latency spike and, at 100 Hz, input
    lost from a depth-5 sensor queue. What the node allocates later is collected as before;
    the objects frozen here live as long as the process anyway (``run_node`` owns its process).
    """
    gc.collect()
    gc.freeze()


def spin(executor: EventsExecutor, period: float = 0.1) -> None:
    """Spin until the context shuts down, in slices so that Ctrl-C is seen.

    ``EventsExecutor.spin()`` blocks in C++ and never lets Python raise KeyboardInterrupt
    (measured here with rclpy 7.1.6): a node spun that way ignores SIGINT and hangs.
    """
    context = executor.context
    while context.ok():
        try:
            executor.spin_once(timeout_sec=period)
        except RuntimeError:
            if context.ok():
                raise
            return  # the context was shut down (Ctrl-C) while this slice was waiting


def main_for(node_factory: Callable[[], Node]) -> Callable[[], None]:
    """A console-script ``main`` for ``node_factory`` (``entry_points`` need a callable).

    The ``main`` carries the factory as ``main.node_factory``: a composed graph
    (``srl_bringup.graph.composed``) builds the node from the entry point, in its own process.
    """

    def main() -> None:
        sys.exit(run_node(node_factory, sys.argv))

    main.node_factory = node_factory
    return main
