"""Code shared by the SRL control packages.

Modules:
    qos          QoS profiles named by purpose (sensor streams, commands, latched state).
    parameters   Declared parameters with descriptors and ranges from one spec table.
    conversions  Message <-> numpy conversion that works on rclpy and rosbags messages.
    bag_types    A rosbags typestore that knows the srl_interfaces types.
    diagnostics  Once-per-cause problem reporting and /diagnostics publishing.
    node_main    The one ``main()`` pattern every node executable uses.
    testing      Process and message helpers for tests (the launch_testing stand-in).

Only ``conversions`` and ``bag_types`` are importable without rclpy.
"""
