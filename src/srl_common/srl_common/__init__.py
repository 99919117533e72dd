"""Code shared by the SRL control packages.

Modules:
    qos          QoS profiles named by purpose (sensor streams, commands, latched state).
    parameters   Declared parameters with descriptors and ranges from one spec table.
    conversions  Message <-> numpy conversion that works on rclpy and rosbags messages.
    bag_types    A rosbags typestore that knows the srl_interfaces types.
    bags         The one bag reader/writer (clear errors) and rosbags message building.
    offline      The offline engine: cores over a bag in time order, the static core table.
    commands     What a decoder publishes on srl/command, as plain data (CommandOutput).
    input_monitor        Stale-input and rate tracking of one stream (every runner's).
    calibration_service  The four calibration services, written once.
    message_compare      Messages compared as a contract: floats within 1e-9, the rest exactly.
    node_graph   Several nodes under test in one process on one EventsExecutor (tests).
    diagnostics  Once-per-cause problem reporting and /diagnostics publishing.
    node_main    The one ``main()`` pattern every node executable uses.
    entry        Console-script targets that exit 0 on a Ctrl-C during the node's imports.
    atomic_files Files written through a temporary file and a rename.
    lifecycle    Managed nodes that configure and activate themselves (``autostart``).
    processes    Node executables as separate processes (``--ros-args``, SIGINT).
    robot_models The Panda arm (7 joints) as a Pinocchio model, from the URDF shipped here.
    signal_filters       Streaming Butterworth (SOS) filters with carried state.
    calibration_files    Versioned calibration files (.npz), atomic writes, clear refusals.
    calibration_phases   Calibration segments from CalibrationPhase markers, live or offline.
    testing      Process and message helpers for tests (the launch_testing stand-in).

``conversions``, ``bag_types``, ``bags``, ``commands``, ``input_monitor``, ``message_compare``,
``processes``, ``robot_models``, ``signal_filters``, ``entry``, ``atomic_files`` and the
``calibration_files``/``calibration_phases`` modules do not import rclpy: cores may use them.
"""
