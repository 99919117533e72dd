"""Every shipped config file (src/*/config/*.yaml) against its node's ParameterSpec table
(issue 16 item 3): keyed ``/**`` (a renamed node keeps it), no ``use_sim_time`` (left to the
user), every key known to the table, every value of the right type and inside its range (read
by ``srl_common.parameters.resolve_parameters`` as offline cores read it, and by rclpy's own
parameter-file reader), and every value that differs from the table's default documented by a
comment on its line or in the comment block just above it."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python
from srl_devices.bridge_node import link_specs
from srl_devices.feedback_bridges import HapticDisplayBridge, ViproBridge
from srl_devices.lsl_inlet_node import SPECS as LSL_INLET
from srl_devices.robot_bridges import ExtraFingerBridge, PlanarXraBridge

from emg_node.parameters import PARAMETERS as EMG
from gaze_breath_node.parameters import SPECS as GAZE_BREATH
from ikns_node.parameters import parameter_specs as ikns_specs
from sim_robots.parameters import (
    MODES,
    PANDA_MODE,
    command_mux_specs,
    extra_finger_specs,
    panda_specs,
    planar_xra_specs,
)
from srl_common.lifecycle import AUTOSTART
from srl_common.parameters import NODE_PARAMETERS, resolve_parameters
from vibrotactile_node.parameters import SPECS as VIBROTACTILE

SRC = Path(__file__).resolve().parents[2]


def bridge(cls):
    instance = cls.__new__(cls)  # the spec methods read no node state
    return link_specs(cls.DEFAULT_PORT) + instance.bridge_specs()


#: config file -> the tables it must satisfy (one per mode the file serves).
TABLES = {
    'emg_node/config/emg.yaml': [EMG],
    'gaze_breath_node/config/gaze_breath.yaml': [GAZE_BREATH],
    'ikns_node/config/ikns.yaml': [ikns_specs('ikns'), ikns_specs('ekns')],
    'vibrotactile_node/config/vibrotactile.yaml': [VIBROTACTILE],
    'sim_robots/config/extra_finger.yaml': [extra_finger_specs()],
    'sim_robots/config/planar_xra.yaml': [planar_xra_specs()],
    'sim_robots/config/panda.yaml': [[PANDA_MODE, *panda_specs(mode)] for mode in MODES],
    'sim_robots/config/command_mux.yaml': [command_mux_specs()],
    'srl_devices/config/extra_finger_bridge.yaml': [bridge(ExtraFingerBridge)],
    'srl_devices/config/planar_xra_bridge.yaml': [bridge(PlanarXraBridge)],
    'srl_devices/config/vipro_bridge.yaml': [bridge(ViproBridge)],
    'srl_devices/config/haptic_display_bridge.yaml': [bridge(HapticDisplayBridge)],
    'srl_devices/config/lsl_inlet.yaml': [LSL_INLET],
}
#: Not node parameter files.
OTHER_FILES = {'emg_node/config/electrode_grids.yaml'}


def test_every_config_file_has_a_table():
    shipped = {str(p.relative_to(SRC)) for p in SRC.glob('*/config/*.yaml')}
    assert shipped - OTHER_FILES == set(TABLES)


def documented(lines: list[str], index: int) -> bool:
    """A comment on the line, or a comment line directly above it (or above its block of
    uncommented neighbours that the same comment introduces)."""
    if '#' in lines[index].split(':', 1)[-1]:
        return True
    above = index - 1
    while above >= 0 and lines[above].strip() and not lines[above].lstrip().startswith('#') and (
            not lines[above].rstrip().endswith(':')):
        above -= 1
    return above >= 0 and lines[above].lstrip().startswith('#')


def line_of(lines: list[str], name: str) -> int:
    """The line that sets ``name``: ``a.b:`` written flat, or ``b:`` under a group ``a:``."""
    flat = [i for i, line in enumerate(lines) if re.match(rf'\s+{re.escape(name)}:', line)]
    if flat:
        return flat[0]
    index = 0
    for part in name.split('.'):
        index = next(i for i in range(index, len(lines)) if re.match(rf'\s+{re.escape(part)}:', lines[i]))
    return index


def same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    return a == b


@pytest.mark.parametrize('relative', sorted(TABLES))
def test_a_config_file_is_keyed_wildcard_known_in_range_and_documented(relative):
    path = SRC / relative
    text = path.read_text()
    assert list(yaml.safe_load(text)) == ['/**'], f'{relative}: key it /** (a renamed node drops a named key)'
    # rclpy's reader takes the file as a node would (types, /** matching, nested groups as a.b).
    values = {name: parameter_value_to_python(msg.value)
              for name, msg in parameter_dict_from_yaml_file(str(path), use_wildcard=True).items()}
    assert values and 'use_sim_time' not in values, f'{relative}: leave use_sim_time to the user'
    lines = text.splitlines()
    for specs in TABLES[relative]:
        node = 'any_name'  # the /** key serves every node name
        resolved = resolve_parameters(specs, node, [str(path)])  # unknown names, types, ranges
        defaults = {spec.name: spec.default for spec in [*specs, AUTOSTART]}
        for name, value in values.items():
            assert name in defaults or name in NODE_PARAMETERS, name
            assert same(getattr(resolved, name.replace('.', '_'), value), value)
            if not same(value, list(defaults[name]) if isinstance(defaults[name], tuple) else defaults[name]):
                index = line_of(lines, name)
                assert documented(lines, index), (
                    f'{relative}: {name} = {value!r} differs from the table default {defaults[name]!r} '
                    'without a comment saying why')


def test_a_renamed_node_keeps_its_config_file(ros_context):
    """-r __node:=ikns_left: the /** file still applies (a named key would be dropped)."""
    from ikns_node.ikns_node import IknsNode

    path = SRC / 'ikns_node/config/ikns.yaml'
    node = IknsNode(context=ros_context, cli_args=[
        '--ros-args', '-r', '__node:=ikns_left', '--params-file', str(path), '-p', 'rho:=0.07'])
    try:
        assert node.get_name() == 'ikns_left'
        file_value = yaml.safe_load(path.read_text())['/**']['ros__parameters']['n_clusters']
        assert node.params.n_clusters == file_value and node.params.rho == 0.07
    finally:
        node.destroy_node()


def test_the_marker_relay_refuses_run_time_sets_with_a_reason(ros_context):
    """gaze_breath_markers builds its runner and timer from its parameters once: read-only."""
    from srl_bringup.live.gaze_breath_markers import GazeBreathMarkersNode
    from srl_common.testing import check_parameters_honest

    node = GazeBreathMarkersNode(context=ros_context)
    try:
        assert set(check_parameters_honest(node, {})) == {
            'marker_rate', 'ray_length', 'breath_frame', 'breath_position', 'gauge_height'}
    finally:
        node.destroy_node()
