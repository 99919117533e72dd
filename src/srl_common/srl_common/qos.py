"""QoS profiles named by purpose, so every node in the graph agrees on them.

Publishers of sensor streams are RELIABLE and subscribers BEST_EFFORT: a best-effort
subscriber matches any publisher (a live driver, a bag player, a test), and a reliable
publisher loses nothing when the subscriber is reliable too (e.g. a recorder).
"""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

#: Subscribing to sensor streams (belt, EMG blocks, joint states, gaze rays).
SENSOR_SUBSCRIPTION = qos_profile_sensor_data

#: Publishing sensor streams: reliable, so reliable subscribers (recorders) lose nothing.
SENSOR_PUBLICATION = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=20,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: The shared command and robot commands: reliable, shallow (a stale command is worthless).
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: State whose last value a late joiner needs (targets, selection, calibration status).
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: /srl/estop: latched, so a robot started after the e-stop was pressed still stops.
ESTOP = LATCHED

#: Calibration phase markers: none may be lost, or a calibration segment is misread.
CALIBRATION_PHASE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: /diagnostics, as diagnostic_updater publishes it.
DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
