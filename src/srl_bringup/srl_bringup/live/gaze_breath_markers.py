"""Executable ``gaze_breath_markers``: the gaze/breath HMI drawn for RViz and Foxglove.

Subscribes ``gaze/ray`` (GazeRay), ``gaze/targets`` (GazeTargetArray, latched),
``gaze/selection`` (GazeSelection, latched) and ``breath/state`` (BreathingState) and
publishes ``~/markers`` (visualization_msgs/MarkerArray) every 1 / ``marker_rate`` s: the ray,
the targets coloured by the selection, the breathing-state gauge
(``srl_common.gaze_breath_markers``). A relay beside the decoder, so the decoder itself stays
as it is. Input that cannot be drawn (NaN, a zero direction) is reported once per cause on
/diagnostics and the previous drawing stays. The offline core ``gaze_breath_markers`` writes
the same markers into a bag (``srl offline BAG OUT --cores gaze_breath_markers``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from rclpy.node import Node
from rosbags.typesys.store import Typestore
from visualization_msgs.msg import MarkerArray

from srl_common import qos
from srl_common.conversions import InvalidMessage
from srl_common.diagnostics import DiagnosticsReporter
from srl_common.gaze_breath_markers import GazeBreathMarkers, MarkerSettings
from srl_common.markers import marker_array, rosbags_kit
from srl_common.node_main import ConfigurationError, main_for
from srl_common.offline import Output
from srl_common.parameters import (
    ParameterSpec,
    declare_parameters,
    read_only_except,
    resolve_parameters,
    warn_unknown_parameters,
)
from srl_interfaces.msg import BreathingState, GazeRay, GazeSelection, GazeTargetArray

NODE = 'gaze_breath_markers'
_DEFAULTS = MarkerSettings()
#: Read-only: the runner and the timer are built from them at start.
SPECS = read_only_except([
    ParameterSpec('marker_rate', 10.0, 'rate of ~/markers', 'Hz', 0.1, 100.0),
    ParameterSpec('ray_length', _DEFAULTS.ray_length, 'length of the drawn gaze ray', 'm', 0.01, 10.0),
    ParameterSpec('breath_frame', _DEFAULTS.breath_frame, 'frame of the breathing-state gauge'),
    ParameterSpec('breath_position', list(_DEFAULTS.breath_position), 'foot of the gauge in breath_frame '
                  '(x, y, z)', 'm', -10.0, 10.0),
    ParameterSpec('gauge_height', _DEFAULTS.gauge_height, 'gauge height (thresholds at 1/4 and 3/4)', 'm',
                  0.01, 2.0),
])
#: input -> (topic, message type) of the inputs.
INPUTS = {'ray': ('gaze/ray', 'srl_interfaces/msg/GazeRay'),
          'targets': ('gaze/targets', 'srl_interfaces/msg/GazeTargetArray'),
          'selection': ('gaze/selection', 'srl_interfaces/msg/GazeSelection'),
          'breath': ('breath/state', 'srl_interfaces/msg/BreathingState')}
MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'


def settings(params: Any) -> MarkerSettings:
    if len(params.breath_position) != 3:
        raise ValueError(f'breath_position needs 3 values (x, y, z), got {list(params.breath_position)}')
    return MarkerSettings(params.ray_length, params.breath_frame, tuple(params.breath_position),
                          params.gauge_height)


class GazeBreathMarkersNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE, **kwargs)
        self.params = declare_parameters(self, SPECS)
        warn_unknown_parameters(self)  # its only table (a plain node: no declare_autostart)
        try:
            self.runner = GazeBreathMarkers(settings(self.params))
        except ValueError as error:
            raise ConfigurationError(f'{NODE}: {error}') from None
        self.diagnostics = DiagnosticsReporter(self)
        self.publisher = self.create_publisher(MarkerArray, '~/markers', qos.SENSOR_PUBLICATION)
        types = {'ray': (GazeRay, qos.SENSOR_SUBSCRIPTION), 'targets': (GazeTargetArray, qos.LATCHED),
                 'selection': (GazeSelection, qos.LATCHED),
                 'breath': (BreathingState, qos.SENSOR_SUBSCRIPTION)}
        for name, (msg_type, profile) in types.items():
            self.create_subscription(msg_type, INPUTS[name][0], self._handler(name), profile)
        self.create_timer(1.0 / self.params.marker_rate, self._on_timer)

    def _handler(self, name: str) -> Callable[[Any], None]:
        take = getattr(self.runner, name)

        def handle(msg: Any) -> None:
            try:
                take(msg)
            except InvalidMessage as error:
                self.diagnostics.problem(f'{name}.{error.cause}', str(error))

        return handle

    def _on_timer(self) -> None:
        markers = self.runner.markers()
        if markers:
            self.publisher.publish(marker_array(markers, self.get_clock().now().nanoseconds))


class GazeBreathMarkersCore:
    """``gaze_breath_markers`` offline: the same runner on the bag's time base, ticking at
    ``marker_rate``; refused inputs are counted in ``rejected`` (cause -> count)."""

    name = NODE

    def __init__(self, typestore: Typestore, topic_prefix: str = '/', params_files: Sequence[str] = (),
                 **overrides: Any) -> None:
        self.params = resolve_parameters(SPECS, NODE, params_files, overrides)
        self.runner = GazeBreathMarkers(settings(self.params))
        self.kit = rosbags_kit(typestore)
        prefix = topic_prefix.rstrip('/') + '/'
        self.topics = {prefix + topic: name for name, (topic, _) in INPUTS.items()}
        self.inputs = {prefix + topic: msgtype for topic, msgtype in INPUTS.values()}
        self.marker_topic = f'/{NODE}/markers'
        self.outputs = {self.marker_topic: MARKER_ARRAY}
        self.period_ns = round(1e9 / self.params.marker_rate)
        self.rejected: dict[str, int] = {}

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        name = self.topics[topic]
        try:
            getattr(self.runner, name)(msg)
        except InvalidMessage as error:
            cause = f'{name}.{error.cause}'
            self.rejected[cause] = self.rejected.get(cause, 0) + 1
        return []

    def tick(self, time_ns: int) -> list[Output]:
        markers = self.runner.markers()
        return [(self.marker_topic, marker_array(markers, time_ns, self.kit))] if markers else []


main = main_for(GazeBreathMarkersNode)
