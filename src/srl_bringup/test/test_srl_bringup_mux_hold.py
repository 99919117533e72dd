"""The shipped mux graphs hold their robot within its watchdog plus one control period of the
HMI going silent (issue 18, item 1: the mux used to keep a stale HMI alive for 0.5 s).

Each graph's own command_mux and robot parameters (params files, then the graph's values)
build the mux core and the robot's offline core (the live nodes' runner); an HMI publishes
at 100 Hz on the mux input it joins on, then stops. One controlled clock, 1 ms resolution:
every message is handled when sent, the mux checks every ``check_period`` and the robot
ticks at its ``control_rate``, at several relative phases.
"""

from pathlib import Path

import numpy as np
import pytest

from sim_robots.core.mux import InputCommand, mux_from_parameters
from sim_robots.core.safety import SafetyState
from sim_robots.offline import ExtraFingerCore, PandaCore, PlanarXraCore
from sim_robots.parameters import command_mux_specs
from srl_bringup.graph.runner import load_graph, resolve_params_file
from srl_common.bag_types import srl_typestore
from srl_common.conversions import MODE_VELOCITY, fill_command, set_stamp
from srl_common.parameters import resolve_parameters
from srl_interfaces.msg import SrlCommand

GRAPHS = Path(__file__).resolve().parents[1] / 'graphs'
MS = 1_000_000
#: graph -> (robot core, the mux input its HMI joins on, the HMI's DoFs and velocities)
MUX_GRAPHS = {
    'extra_finger.yaml': (ExtraFingerCore, 'ikns', ['closure'], [0.5]),
    'planar_xra.yaml': (PlanarXraCore, 'gaze_breath', ['rotation', 'extension'], [0.0, 1.0]),
    'panda_vipro.yaml': (PandaCore, 'emg', ['dof1', 'dof2'], [0.5, -0.5]),
}


def _graph_parts(graph_file, core_class):
    graph = load_graph(GRAPHS / graph_file)
    nodes = {n.label: n for n in graph.nodes}
    assert 'command_mux' in nodes, f'{graph_file} has no command_mux'

    def files(node):
        return [str(resolve_params_file(f, graph.path.parent)) for f in node.params_files]

    mux_node, robot_node = nodes['command_mux'], nodes[core_class.node]
    mux = mux_from_parameters(resolve_parameters(command_mux_specs(), 'command_mux', files(mux_node),
                                                 dict(mux_node.parameters)))
    core = core_class(srl_typestore(), params_files=files(robot_node), **robot_node.parameters)
    return mux, core.runner


def _message(merged, now_ns):
    msg = SrlCommand()
    fill_command(msg, source='mux', dof_names=merged.dof_names, dof_modes=merged.modes, values=merged.values,
                 valid=merged.valid)
    set_stamp(msg.header.stamp, merged.stamp_ns if merged.valid else now_ns)
    return msg


@pytest.mark.parametrize('graph_file', sorted(MUX_GRAPHS))
@pytest.mark.parametrize(('hmi_phase', 'mux_phase', 'robot_phase'), [(0, 0, 0), (3, 7, 1), (9, 2, 5)])
def test_a_shipped_mux_graph_holds_a_stale_hmi_within_the_watchdog_plus_one_period(
        graph_file, hmi_phase, mux_phase, robot_phase):
    core_class, name, names, values = MUX_GRAPHS[graph_file]
    mux, runner = _graph_parts(graph_file, core_class)
    check_ms, robot_ms = round(mux.check_period * 1e3), round(1e3 / runner.params.control_rate)
    last_ms = 1000 + hmi_phase
    states = []

    def deliver(merged, t):
        if merged is not None:
            runner.command(_message(merged, t * MS), t * MS)

    for t in range(0, 2000):
        if t <= last_ms and (t - hmi_phase) % 10 == 0:
            sent = InputCommand(t * 1e-3, t * MS, tuple(names), np.full(len(names), MODE_VELOCITY),
                                np.array(values, dtype=float), 1.0)
            deliver(mux.on_input(name, t * 1e-3, sent), t)
        if (t - mux_phase) % check_ms == 0:
            deliver(mux.on_tick(t * 1e-3), t)
        if (t - robot_phase) % robot_ms == 0:
            states.append((t, runner.step(t * 1e-3)))
    ticks = [(t, state) for t, state in states if t > 100]
    assert all(state is SafetyState.ACTIVE for t, state in ticks if t <= last_ms + 180)
    held = next(t for t, state in ticks if state is not SafetyState.ACTIVE)
    assert held - last_ms <= runner.params.input_timeout * 1e3 + robot_ms
    assert runner.params.input_timeout <= 0.2
    assert all(state is not SafetyState.ACTIVE for t, state in ticks if t >= held)
