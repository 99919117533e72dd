"""The chest haptic display against the robot it shows (seed 002, "Haptic feedback display").

From an output bag holding the display's commands and the robot's joint states and contact
events (the planar XRA: ``/planar_xra/joint_states``, ``/planar_xra/contacts``,
``/chest_display/haptic_display``): how far each commanded tactor angle is from the seed's
mapping of the extension the display had then (10 deg at rest to 80 deg at the end of the
range of motion, linear in the normalised distance: the latest joint state stamped at or
before the command), and whether every contact change gave its 250 ms pulse (make: left,
break: right, starting at the event's stamp). No rclpy.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from srl_common.bags import BagError, SessionBag
from srl_common.conversions import JointNameMap, stamp_to_nanoseconds
from vibrotactile_node.core.haptic_display import TACTOR_ANGLE_MAX_RAD, TACTOR_ANGLE_MIN_RAD

DISPLAY_TOPIC = '/chest_display/haptic_display'
JOINT_TOPIC, CONTACT_TOPIC = '/planar_xra/joint_states', '/planar_xra/contacts'
JOINT, RANGE_OF_MOTION_M = 'xra_extension', 0.4  # seed 002: the extensible band's 40 cm


def expected_tactor_angle(extension_m: np.ndarray,
                          range_of_motion_m: float = RANGE_OF_MOTION_M) -> np.ndarray:
    """Seed 002's tactor angle (rad) of a distance from rest: 10 + 70 d / range deg, d clipped."""
    fraction = np.clip(np.abs(np.asarray(extension_m, dtype=float)) / range_of_motion_m, 0.0, 1.0)
    return TACTOR_ANGLE_MIN_RAD + (TACTOR_ANGLE_MAX_RAD - TACTOR_ANGLE_MIN_RAD) * fraction


def evaluate_display(bag_path: Path | str, display_topic: str = DISPLAY_TOPIC) -> dict:
    """Tactor agreement and pulses per contact of a chest display's output bag."""
    with SessionBag(bag_path) as bag:
        present = {t.name for t in bag.topics}
    missing = [t for t in (display_topic, JOINT_TOPIC) if t not in present]
    if missing:
        raise BagError(f'{bag_path}: the chest display needs {", ".join(missing)}')
    topics = [display_topic, JOINT_TOPIC, *([CONTACT_TOPIC] if CONTACT_TOPIC in present else [])]
    rows: dict[str, list] = {t: [] for t in topics}
    with SessionBag(bag_path, topics=topics) as bag:
        for topic, _, msg in bag.messages():
            rows[topic].append(msg)
    names = JointNameMap([JOINT])
    joint_t = np.array([stamp_to_nanoseconds(m.header.stamp) for m in rows[JOINT_TOPIC]], dtype=np.int64)
    extension = np.array([names.read(m, 'position')[0] for m in rows[JOINT_TOPIC]])
    display = rows[display_topic]
    display_t = np.array([stamp_to_nanoseconds(m.header.stamp) for m in display], dtype=np.int64)
    angle = np.array([m.tactor_angle for m in display])
    latest = np.searchsorted(joint_t, display_t, side='right') - 1
    known = latest >= 0
    deviation = np.abs(angle[known] - expected_tactor_angle(extension[latest[known]]))
    pulses = [(e.motor, stamp_to_nanoseconds(e.start), e.intensity, e.duration)
              for m in display for e in m.events]
    contacts = [(int(m.kind), stamp_to_nanoseconds(m.header.stamp)) for m in rows.get(CONTACT_TOPIC, [])]
    matched = sum(1 for kind, stamp in contacts if any(p[0] == kind and p[1] == stamp for p in pulses))
    return {'messages': len(display),
            'tactor_range_deg': ([math.degrees(angle.min()), math.degrees(angle.max())]
                                 if angle.size else None),
            'tactor_max_deviation_deg': float(np.degrees(deviation.max())) if deviation.size else None,
            'contacts': {'make': sum(k == 0 for k, _ in contacts), 'break': sum(k == 1 for k, _ in contacts)},
            'pulses': {'left': sum(p[0] == 0 for p in pulses), 'right': sum(p[0] == 1 for p in pulses)},
            'pulses_at_their_contact': matched}
