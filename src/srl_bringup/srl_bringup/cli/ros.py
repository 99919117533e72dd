"""The ROS side of the command line: a tool's own arguments vs ``--ros-args``, and a tool's rclpy
context (``run_ros_tool``, for play and record)."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence

#: rcl's markers: ``--ros-args`` opens a section of ROS arguments, a lone ``--`` closes it.
ROS_ARGS, ROS_ARGS_END = '--ros-args', '--'


def split_arguments(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(own, ros)`` of a command line ``argv`` (program name first), split as rcl reads it.

    Every ``--ros-args`` opens a section that runs to a lone ``--`` or to the end; ``ros`` is
    the program name and those sections (markers kept), ``own`` everything else. This is
    ``rclpy.utilities.remove_ros_args`` except for one thing the tools need: rcl still takes a
    bare ``a:=b`` outside the sections for a (deprecated) remap rule and removes it, while
    ``play --remap /a:=/b`` and ``record --types /t:=pkg/msg/T`` are the tool's own arguments
    (``remove_ros_args`` leaves ``['play', 'bag', '--remap']`` of ``play bag --remap /a:=/b``;
    test_srl_bringup_ros_args checks the split equals it everywhere else). So it is not used.
    """
    own: list[str] = []
    ros: list[str] = [argv[0]] if argv else []
    in_section = False
    for arg in argv[1:]:
        if arg == ROS_ARGS:
            in_section = True
        elif in_section and arg == ROS_ARGS_END:
            in_section = False
            ros.append(arg)
            continue
        (ros if in_section else own).append(arg)
    return own, ros


def ros_arguments() -> list[str]:
    """Only the ``--ros-args`` sections of the command line, for ``rclpy.init``: a tool's own
    ``a:=b`` arguments (remaps, types) must not be read by rcl as deprecated global remap rules."""
    return split_arguments(sys.argv)[1]


def own_arguments() -> list[str]:
    """The tool's own arguments: the command line without its ``--ros-args`` sections."""
    return split_arguments(sys.argv)[0]


def run_ros_tool(name: str, body: Callable[[object, list], int],
                 ros_args: Sequence[str] | None = None) -> int:
    """Run ``body(context, stop_requests)`` in its own rclpy context, initialised with ``ros_args``
    (the command line's ``--ros-args`` sections, program name first; default: ``sys.argv``'s).

    SIGINT appends to ``stop_requests`` (the tool finishes its work and closes its files)
    instead of raising; a ``BagError`` ends in one ``<name>: <message>`` line and exit code 1.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from srl_common.bags import BagError

    context = rclpy.Context()
    rclpy.init(args=list(ros_args) if ros_args is not None else ros_arguments(), context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    stop_requests: list = []
    previous = signal.signal(signal.SIGINT, lambda *_: stop_requests.append(True))
    try:
        return body(context, stop_requests)
    except BagError as error:
        print(f'{name}: {error}', file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGINT, previous)
        rclpy.try_shutdown(context=context)
