"""srl_common.markers and srl_common.gaze_breath_markers: the two message backends give the same
bytes, the builders put the shapes where the inputs say, and bad input is refused."""

from types import SimpleNamespace

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import MarkerArray

from srl_common.bag_types import srl_typestore
from srl_common.conversions import InvalidMessage
from srl_common.gaze_breath_markers import (
    GazeBreathMarkers,
    MarkerSettings,
    breathing_state_markers,
    gauge_level,
    gaze_ray_markers,
    gaze_target_markers,
)
from srl_common.markers import (
    ARROW,
    DELETE,
    LINE_STRIP,
    RCLPY,
    SPHERE,
    MarkerClock,
    arrow,
    cube,
    delete,
    line_strip,
    marker_array,
    rosbags_kit,
    sphere,
    text,
)

TYPESTORE = srl_typestore()
NS = SimpleNamespace
STAMP = 12 * 10**9 + 345


def every_kind():
    return [sphere('a', 0, 'chest', (0.1, 0.2, 0.3), 0.05, (1.0, 0.0, 0.0, 0.5)),
            arrow('a', 1, 'chest', (0, 0, 0), (1, 2, 3), 0.01, (0.0, 1.0, 0.0, 1.0)),
            line_strip('b', 0, 'base', [(0, 0, 0), (1, 0, 0), (1, 1, 0)], 0.02, (0.0, 0.0, 1.0, 1.0)),
            cube('b', 1, 'base', (0, 0, 0.1), (0.02, 0.02, 0.2), (0.5, 0.5, 0.5, 0.9)),
            text('c', 0, 'base', (0, 0, 1), 'FORWARD', 0.03, (1.0, 1.0, 1.0, 1.0)),
            delete('c', 1, 'base')]


def test_the_rclpy_and_rosbags_arrays_are_the_same_message():
    live = marker_array(every_kind(), STAMP, RCLPY)
    offline = marker_array(every_kind(), STAMP, rosbags_kit(TYPESTORE))
    offline_bytes = bytes(TYPESTORE.serialize_cdr(offline, 'visualization_msgs/msg/MarkerArray'))
    # Field by field, both through CDR (the bytes differ in the padding rclpy leaves unset, and an
    # rclpy message holds a float32 field as the float it was given until it is serialised).
    back = deserialize_message(offline_bytes, MarkerArray)
    assert deserialize_message(serialize_message(live), MarkerArray) == back
    first = back.markers[0]
    assert (first.header.stamp.sec, first.header.stamp.nanosec, first.header.frame_id) == (12, 345, 'chest')
    assert (first.type, first.ns, first.id) == (SPHERE, 'a', 0)
    assert (first.scale.x, first.scale.y, first.scale.z) == (0.1, 0.1, 0.1)   # diameter of the 5 cm sphere
    assert [(p.x, p.y, p.z) for p in back.markers[1].points] == [(0, 0, 0), (1, 2, 3)]
    assert back.markers[-1].action == DELETE


def test_the_marker_clock_is_due_once_per_period_of_the_ticks():
    clock = MarkerClock(10.0)
    ticks = [k * 0.01 for k in range(100)]   # 1 s of 100 Hz ticks
    due = [t for t in ticks if clock.due(t)]
    np.testing.assert_allclose(due, np.arange(10) * 0.1, atol=1e-9)
    assert not any(MarkerClock(0.0).due(t) for t in ticks)
    assert clock.due(0.5)   # the clock went back (a bag loop): due again at once


def ray(origin=(0.0, 0.0, 0.5), direction=(0.0, 2.0, 0.0), confidence=1.0, frame='chest'):
    return NS(header=NS(frame_id=frame), origin=NS(x=origin[0], y=origin[1], z=origin[2]),
              direction=NS(x=direction[0], y=direction[1], z=direction[2]), confidence=confidence)


def targets(*items, frame='chest'):
    return NS(header=NS(frame_id=frame),
              targets=[NS(id=i, position=NS(x=c[0], y=c[1], z=c[2]), radius=r) for i, c, r in items])


def test_the_gaze_ray_is_an_arrow_of_the_set_length_along_the_direction():
    (marker,) = gaze_ray_markers(ray(confidence=0.5), length=1.5)
    assert marker.kind == ARROW and marker.frame_id == 'chest'
    # Unit direction (0, 1, 0) from the eye, 1.5 m long.
    assert marker.points == ((0.0, 0.0, 0.5), (0.0, 1.5, 0.5))
    assert marker.colour[3] == pytest.approx(0.3 + 0.7 * 0.5)
    with pytest.raises(InvalidMessage) as zero:
        gaze_ray_markers(ray(direction=(0.0, 0.0, 0.0)), 1.0)
    assert zero.value.cause == 'zero_direction'
    with pytest.raises(InvalidMessage) as nan:
        gaze_ray_markers(ray(origin=(np.nan, 0.0, 0.0)), 1.0)
    assert nan.value.cause == 'non_finite'


def test_targets_are_spheres_of_their_radius_coloured_by_the_selection():
    cup, box = ('cup', (0.3, 0.1, 0.0), 0.05), ('box', (0.3, -0.1, 0.0), 0.08)
    selection = NS(selected=True, target_id='box', candidate_id='cup')
    markers = gaze_target_markers(targets(cup, box), selection)
    spheres = [m for m in markers if m.namespace == 'gaze/targets']
    assert [m.position for m in spheres] == [(0.3, 0.1, 0.0), (0.3, -0.1, 0.0)]
    assert [m.scale for m in spheres] == [(0.1, 0.1, 0.1), (0.16, 0.16, 0.16)]
    candidate, selected = (m.colour for m in spheres)
    assert selected[1] > selected[0] and candidate[0] > 0.9   # green selected, yellow candidate
    assert [m.text for m in markers if m.namespace == 'gaze/target_labels'] == ['cup', 'box']
    # One target left of two: the second sphere and label are deleted.
    fewer = gaze_target_markers(targets(cup), None, previous_count=2)
    assert [(m.namespace, m.marker_id, m.action) for m in fewer if m.action == DELETE] == [
        ('gaze/targets', 1, DELETE), ('gaze/target_labels', 1, DELETE)]


def breath(signal, lower=-1.0, upper=1.0, state=0, calibrated=True):
    return NS(filtered_signal=signal, lower_threshold=lower, upper_threshold=upper, state=state,
              calibrated=calibrated)


def test_the_breathing_gauge_puts_the_thresholds_at_a_quarter_and_three_quarters():
    assert gauge_level(-1.0, -1.0, 1.0, 0.2) == pytest.approx(0.05)
    assert gauge_level(1.0, -1.0, 1.0, 0.2) == pytest.approx(0.15)
    assert gauge_level(0.0, -1.0, 1.0, 0.2) == pytest.approx(0.10)
    assert gauge_level(9.0, -1.0, 1.0, 0.2) == 0.2 and gauge_level(-9.0, -1.0, 1.0, 0.2) == 0.0
    assert gauge_level(0.3, 0.0, 0.0, 0.2) == pytest.approx(0.1)   # no thresholds yet: mid-scale
    bar, lower, upper, label = breathing_state_markers(breath(1.0, state=1), 'chest', (0.0, -0.3, 0.3), 0.2)
    assert bar.scale[2] == pytest.approx(0.15) and bar.position[2] == pytest.approx(0.3 + 0.075)
    assert lower.kind == upper.kind == LINE_STRIP
    assert lower.points[0][2] == pytest.approx(0.35) and upper.points[0][2] == pytest.approx(0.45)
    assert label.text == 'FORWARD'
    uncalibrated = breathing_state_markers(breath(0.0, state=1, calibrated=False), 'chest', (0, 0, 0), 0.2)
    assert uncalibrated[3].text == 'CALIBRATING'
    with pytest.raises(InvalidMessage):
        breathing_state_markers(breath(np.inf), 'chest', (0, 0, 0), 0.2)


def test_the_relay_runner_keeps_the_last_good_input():
    runner = GazeBreathMarkers(MarkerSettings())
    assert runner.markers() == []
    runner.ray(ray())
    runner.targets(targets(('cup', (0.3, 0.0, 0.0), 0.05)))
    runner.breath(breath(0.0))
    before = runner.markers()
    assert {m.namespace for m in before} == {'gaze/ray', 'gaze/targets', 'gaze/target_labels', 'breath/state'}
    with pytest.raises(InvalidMessage):
        runner.ray(ray(direction=(np.nan, 0.0, 0.0)))
    with pytest.raises(InvalidMessage):
        runner.targets(targets(('cup', (0.3, 0.0, 0.0), -0.05)))
    assert runner.markers() == before
