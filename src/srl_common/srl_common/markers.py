"""RViz / Foxglove markers described without ROS, filled into either message backend.

A ``Marker`` is plain data (namespace, id, type, frame, pose, scale, colour, points, text) with
the meaning of ``visualization_msgs/msg/Marker``: SPHERE and CUBE scale is the full size (m),
ARROW with two points has scale (shaft diameter, head diameter, head length), LINE_STRIP
scale.x is the line width, TEXT_VIEW_FACING scale.z the text height. A marker replaces the
one with the same (namespace, id) on the same topic; ``delete`` removes it.

``marker_array(markers, stamp_ns, kit)`` builds a ``MarkerArray`` message: ``RCLPY`` for a
live node (visualization_msgs imported on first use), ``rosbags_kit(typestore)`` for an
offline core writing a bag. Both go through ``fill_marker``, so a node and its offline core
publish the same fields.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# visualization_msgs/msg/Marker type and action constants.
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, TEXT_VIEW_FACING = 0, 1, 2, 3, 4, 9
ADD, DELETE = 0, 2

Vector = tuple[float, float, float]
Colour = tuple[float, float, float, float]  # r g b a in [0, 1]


@dataclass(frozen=True)
class Marker:
    namespace: str
    marker_id: int
    kind: int
    frame_id: str
    position: Vector = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # x y z w
    scale: Vector = (1.0, 1.0, 1.0)
    colour: Colour = (1.0, 1.0, 1.0, 1.0)
    points: tuple[Vector, ...] = ()
    text: str = ''
    action: int = ADD


def _vector(values: Any) -> Vector:
    x, y, z = (float(v) for v in values)
    return x, y, z


def sphere(namespace: str, marker_id: int, frame_id: str, centre: Any, radius: float,
           colour: Colour) -> Marker:
    """A sphere of ``radius`` (m) at ``centre`` (m)."""
    d = 2.0 * float(radius)
    return Marker(namespace, marker_id, SPHERE, frame_id, _vector(centre), scale=(d, d, d), colour=colour)


def arrow(namespace: str, marker_id: int, frame_id: str, start: Any, end: Any, shaft: float,
          colour: Colour) -> Marker:
    """An arrow from ``start`` to ``end`` (m); shaft diameter ``shaft``, head twice as wide."""
    return Marker(namespace, marker_id, ARROW, frame_id, scale=(shaft, 2.0 * shaft, 3.0 * shaft),
                  colour=colour, points=(_vector(start), _vector(end)))


def line_strip(namespace: str, marker_id: int, frame_id: str, points: Any, width: float,
               colour: Colour) -> Marker:
    """A polyline through ``points`` (m), ``width`` (m) wide."""
    return Marker(namespace, marker_id, LINE_STRIP, frame_id, scale=(width, 0.0, 0.0), colour=colour,
                  points=tuple(_vector(p) for p in points))


def cube(namespace: str, marker_id: int, frame_id: str, centre: Any, size: Any, colour: Colour) -> Marker:
    """A box of ``size`` (m, x y z) centred at ``centre`` (m)."""
    return Marker(namespace, marker_id, CUBE, frame_id, _vector(centre), scale=_vector(size), colour=colour)


def text(namespace: str, marker_id: int, frame_id: str, position: Any, words: str, height: float,
         colour: Colour) -> Marker:
    """Text facing the viewer at ``position`` (m), ``height`` (m) tall."""
    return Marker(namespace, marker_id, TEXT_VIEW_FACING, frame_id, _vector(position),
                  scale=(0.0, 0.0, float(height)), colour=colour, text=words)


def delete(namespace: str, marker_id: int, frame_id: str = '') -> Marker:
    """Removes the marker (namespace, id) a viewer shows."""
    return Marker(namespace, marker_id, ARROW, frame_id, action=DELETE)


def fill_marker(msg: Any, marker: Marker, stamp_ns: int, point: Any) -> Any:
    """Set ``msg`` (an rclpy or rosbags Marker) from ``marker``; ``point(x, y, z)`` makes a
    geometry_msgs/Point of the same backend. Lifetime 0 (until replaced), not frame-locked."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = marker.frame_id
    msg.ns, msg.id, msg.type, msg.action = marker.namespace, int(marker.marker_id), marker.kind, marker.action
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in marker.position)
    o.x, o.y, o.z, o.w = (float(v) for v in marker.orientation)
    msg.scale.x, msg.scale.y, msg.scale.z = (float(v) for v in marker.scale)
    c = msg.color
    c.r, c.g, c.b, c.a = (float(v) for v in marker.colour)
    msg.points = [point(*v) for v in marker.points]
    msg.text = marker.text
    msg.frame_locked = False
    msg.lifetime.sec, msg.lifetime.nanosec = 0, 0
    return msg


class _RclpyKit:
    """rclpy messages (visualization_msgs from the ROS wheels)."""

    def __init__(self) -> None:
        self._types: tuple[Any, ...] | None = None

    def _load(self) -> tuple[Any, ...]:
        if self._types is None:
            from geometry_msgs.msg import Point
            from visualization_msgs.msg import Marker as MarkerMsg
            from visualization_msgs.msg import MarkerArray

            self._types = (MarkerMsg, MarkerArray, Point)
        return self._types

    def marker(self) -> Any:
        return self._load()[0]()

    def point(self, x: float, y: float, z: float) -> Any:
        return self._load()[2](x=x, y=y, z=z)

    def array(self, markers: list[Any]) -> Any:
        return self._load()[1](markers=markers)


class RosbagsKit:
    """rosbags dataclasses of ``typestore`` (every field must be given to build one)."""

    def __init__(self, typestore: Any) -> None:
        self.t = typestore.types

    def point(self, x: float, y: float, z: float) -> Any:
        return self.t['geometry_msgs/msg/Point'](x=x, y=y, z=z)

    def marker(self) -> Any:
        t = self.t
        empty = np.empty(0, np.uint8)

        def header() -> Any:
            zero = t['builtin_interfaces/msg/Time'](sec=0, nanosec=0)
            return t['std_msgs/msg/Header'](stamp=zero, frame_id='')

        return t['visualization_msgs/msg/Marker'](
            header=header(), ns='', id=0, type=0, action=0,
            pose=t['geometry_msgs/msg/Pose'](
                position=self.point(0.0, 0.0, 0.0),
                orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            scale=t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
            color=t['std_msgs/msg/ColorRGBA'](r=0.0, g=0.0, b=0.0, a=0.0),
            lifetime=t['builtin_interfaces/msg/Duration'](sec=0, nanosec=0), frame_locked=False, points=[],
            colors=[], texture_resource='',
            texture=t['sensor_msgs/msg/CompressedImage'](header=header(), format='', data=empty),
            uv_coordinates=[], text='', mesh_resource='',
            mesh_file=t['visualization_msgs/msg/MeshFile'](filename='', data=empty),
            mesh_use_embedded_materials=False)

    def array(self, markers: list[Any]) -> Any:
        return self.t['visualization_msgs/msg/MarkerArray'](markers=markers)


#: The live nodes' backend.
RCLPY = _RclpyKit()


def rosbags_kit(typestore: Any) -> RosbagsKit:
    return RosbagsKit(typestore)


def marker_array(markers: Sequence[Marker], stamp_ns: int, kit: Any = RCLPY) -> Any:
    """A ``visualization_msgs/MarkerArray`` of ``markers``, every header stamped ``stamp_ns``."""
    return kit.array([fill_marker(kit.marker(), m, stamp_ns, kit.point) for m in markers])


class MarkerClock:
    """When markers are due: at most every 1 / ``rate_hz`` s of the caller's clock (0: never).

    Fed with the times of the caller's ticks, so a node (node clock) and its offline core (bag
    time) publish markers at the same ticks.
    """

    def __init__(self, rate_hz: float) -> None:
        self.period = 1.0 / rate_hz if rate_hz > 0 else None
        self._last: float | None = None

    def due(self, now_s: float) -> bool:
        if self.period is None:
            return False
        # A tick within 1 us of the period counts: the control ticks are quantised to ns.
        if self._last is None or now_s - self._last >= self.period - 1e-6 or now_s < self._last:
            self._last = now_s
            return True
        return False
