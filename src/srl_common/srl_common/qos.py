"""QoS profiles named by purpose, so every node in the graph agrees on them.

Publishers of sensor streams are RELIABLE and subscribers BEST_EFFORT: a best-effort
subscriber matches any publisher (a live driver, a bag player, a test), and a reliable
publisher loses nothing when the subscriber is reliable too (e.g. a recorder).

``LIVE_TOPIC_QOS`` names the profile each topic of the graph is published with, so a bag
written without live publishers records the offered QoS a recording would (``live_offered_qos``),
and ``player_qos`` turns a bag's recorded profiles back into a publisher's QoS.
"""

from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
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


# ------------------------------------------------------------------ the graph's topics, in bags

#: The QoS each topic of the graph is published with live, by its default (absolute) name: what
#: a bag written without live publishers (the generators, the offline engine) records as the
#: offered QoS, and what ``play`` offers for a topic whose bag recorded none.
LIVE_TOPIC_QOS: dict[str, QoSProfile] = {
    '/srl/command': COMMAND,
    '/srl/estop': ESTOP,
    '/srl/mux/lock': LATCHED,
    '/command_mux/status': LATCHED,
    '/srl/calibration/phase': CALIBRATION_PHASE,
    '/diagnostics': DIAGNOSTICS,
    '/gaze/targets': LATCHED,
    '/gaze/selection': LATCHED,
    '/gaze/ray': SENSOR_PUBLICATION,
    '/breath/belt': SENSOR_PUBLICATION,
    '/breath/state': COMMAND,
    '/emg/raw': SENSOR_PUBLICATION,
    '/emg/envelope': SENSOR_PUBLICATION,
    '/feedback/vibrotactile': COMMAND,
    '/feedback/haptic_display': COMMAND,
    '/human/foot_joint_states': SENSOR_PUBLICATION,
    '/ikns/true_swivel': SENSOR_PUBLICATION,
    '/vipro/hand': SENSOR_PUBLICATION,
    # Task events (a trial starts, a target is shown): none may be lost.
    '/ur/target': COMMAND,
    '/vipro/target': COMMAND,
    '/vipro/trial': COMMAND,
    '/feedback/catch_trial': COMMAND,
    '/emg/reach/target': COMMAND,
    # A generated session's ground truth (BEGIN / END of each manoeuvre), as calibration phases.
    '/subject/manoeuvre': CALIBRATION_PHASE,
}
#: Topics named by their ending (``~/`` names of every robot and bridge) or beginning.
LIVE_TOPIC_SUFFIX_QOS: tuple[tuple[str, QoSProfile], ...] = (
    ('/joint_states', SENSOR_PUBLICATION),
    ('/end_effector', SENSOR_PUBLICATION),
    ('/contacts', COMMAND),
    ('/applied', COMMAND),
    ('/robot_description', LATCHED),  # as robot_state_publisher offers it
    ('/markers', SENSOR_PUBLICATION),
)
LIVE_TOPIC_PREFIX_QOS: tuple[tuple[str, QoSProfile], ...] = (
    ('/srl/command/', COMMAND),  # one HMI's command, remapped for a mux
    ('/ikns/task/', COMMAND),
)


def live_qos(topic: str) -> QoSProfile | None:
    """The QoS ``topic`` is published with live in this graph; None for a topic it does not know."""
    if topic in LIVE_TOPIC_QOS:
        return LIVE_TOPIC_QOS[topic]
    for suffix, profile in LIVE_TOPIC_SUFFIX_QOS:
        if topic.endswith(suffix):
            return profile
    for prefix, profile in LIVE_TOPIC_PREFIX_QOS:
        if topic.startswith(prefix):
            return profile
    return None


#: rmw's infinite duration (RMW_DURATION_INFINITE), as discovery reports an unset deadline.
INFINITE_NS = 2**63 - 1


def bag_qos(profile: QoSProfile):
    """``profile`` as a rosbag2 offered profile (``rosbags.interfaces.Qos``; the policy enums
    have rmw's numbering in both)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def time(duration) -> QosTime:
        return QosTime(*divmod(int(duration.nanoseconds), 1_000_000_000))

    return Qos(QosHistory(int(profile.history)), int(profile.depth), QosReliability(int(profile.reliability)),
               QosDurability(int(profile.durability)), time(profile.deadline), time(profile.lifespan),
               QosLiveliness(int(profile.liveliness)), time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def discovered_qos(profile: QoSProfile) -> QoSProfile:
    """What a subscriber discovers of a publisher created with ``profile``
    (``get_publishers_info_by_topic``), hence what ``ros2 bag record`` stores: DDS does not
    announce history and depth (UNKNOWN, 0), unset durations are infinite, the system default
    liveliness is automatic and the default reliability and durability are rmw's."""
    def duration(value: Duration) -> Duration:
        return Duration(nanoseconds=INFINITE_NS) if value.nanoseconds == 0 else value

    def policy(value, default):
        return default if int(value) == 0 else value  # 0: SYSTEM_DEFAULT in every policy

    return QoSProfile(
        history=HistoryPolicy.UNKNOWN, depth=0,
        reliability=policy(profile.reliability, ReliabilityPolicy.RELIABLE),
        durability=policy(profile.durability, DurabilityPolicy.VOLATILE),
        deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
        liveliness=policy(profile.liveliness, LivelinessPolicy.AUTOMATIC),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def live_offered_qos(topic: str) -> list:
    """The offered profiles a recording of the live ``topic`` would hold (``[]``: unknown topic)."""
    profile = live_qos(topic)
    return [] if profile is None else [bag_qos(discovered_qos(profile))]


#: The player's history depth for a volatile topic: bursts of a fast stream are not dropped.
PLAYER_DEPTH = 100


def player_qos(offered: Sequence, topic: str = '') -> QoSProfile:
    """The QoS ``play`` publishes a topic with, from the profiles its recorded publishers offered.

    One profile, or several that agree: that profile (reliability, durability, deadline,
    lifespan, liveliness), so a latched topic stays latched under any name. Several that
    differ: reliable if any was, transient local if any was (every subscriber that matched one
    of the recorded publishers matches the player; ``ros2 bag play`` falls back to its default
    here). None recorded: the topic's live QoS (``live_qos``), else reliable and volatile. A
    transient local topic keeps the recorded depth where it is known, else 1 (a late joiner gets
    the last value, as from ``LATCHED``); a volatile one at least ``PLAYER_DEPTH`` (history
    does not affect matching; a deep queue keeps bursts).
    """
    if not offered:
        live = live_qos(topic)
        offered = [bag_qos(live)] if live is not None else []
    reliable = not offered or any(q.reliability.name != 'BEST_EFFORT' for q in offered)
    latched = any(q.durability.name == 'TRANSIENT_LOCAL' for q in offered)
    depths = [q.depth for q in offered if q.history.name == 'KEEP_LAST' and q.depth > 0]
    depth = max(depths, default=1) if latched else max([PLAYER_DEPTH, *depths])
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
    if len({(q.deadline, q.lifespan, q.liveliness, q.liveliness_lease_duration) for q in offered}) == 1:
        first = offered[0]

        def duration(value) -> Duration:
            nanoseconds = value.sec * 1_000_000_000 + value.nsec
            return Duration() if nanoseconds >= INFINITE_NS else Duration(nanoseconds=nanoseconds)

        profile.deadline, profile.lifespan = duration(first.deadline), duration(first.lifespan)
        profile.liveliness_lease_duration = duration(first.liveliness_lease_duration)
        if first.liveliness.name in ('AUTOMATIC', 'MANUAL_BY_TOPIC'):
            profile.liveliness = LivelinessPolicy[first.liveliness.name]
    return profile
