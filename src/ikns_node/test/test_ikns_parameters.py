"""Honest parameters on running IKNS and EKNS nodes (issue 16 item 3): every writable row takes
effect when set (what the runner uses reads the new value), every other one is refused with a
reason; the other mode's rows are read-only."""

from __future__ import annotations

import pytest

from ikns_node.ikns_node import EknsNode, IknsNode
from srl_common.node_graph import NodeGraph
from srl_common.testing import check_parameters_honest


@pytest.fixture
def graph(ros_context):
    g = NodeGraph(ros_context)
    yield g
    g.close()


def shared_effects(runner) -> dict:
    r = runner
    return {
        'calibration_file': ('/tmp/elsewhere.npz', lambda: r.params.calibration_file),  # read at save
        'output_mapping': ('velocity', lambda: r.mapping.name),
        'orientation_range_fraction': (0.5, lambda: r.mapping.range_fraction),
        'time_jump_tolerance': (7.0, lambda: r.params.time_jump_tolerance),  # read per message
        'auto_compute': (False, lambda: r.params.auto_compute),  # read when a phase closes
    }


def test_every_ikns_parameter_takes_effect_or_is_refused(graph):
    node = graph.add(IknsNode)
    assert graph.spin_until(lambda: node._active)
    r = node.runner
    settings = r.settings  # the k-means/PCA settings are built from the parameters at compute
    effects = {
        **shared_effects(r),
        'hand_pose_timeout': (0.3, lambda: r.params.hand_pose_timeout),  # read per joint state
        'n_clusters': (8, lambda: settings().n_clusters),
        'rho': (0.07, lambda: settings().rho),
        'pca_threshold': (0.9, lambda: settings().pca_threshold),
        'two_pc_rule': ('combined', lambda: settings().two_pc_rule),
        'max_iterations': (50, lambda: settings().max_iterations),
        'kmeans_restarts': (3, lambda: settings().restarts),
        'kmeans_seed': (5, lambda: settings().seed),
        'min_cluster_samples': (40, lambda: settings().min_cluster_samples),
        'min_velocity_rms': (0.05, lambda: settings().min_velocity_rms),
        'range_percentile': (5.0, lambda: settings().range_percentile),
        'velocity_source': ('kalman', lambda: r.params.velocity_source),  # read per joint state
        'kalman_position_noise': (0.01, lambda: r.estimator.position_noise),
        'kalman_acceleration_noise': (3.0, lambda: r.estimator.acceleration_noise),
    }
    reasons = check_parameters_honest(node, effects)
    assert {'ekns_repetitions', 'input_timeout', 'joint_names', 'mode'} <= set(reasons)
    # And the command it publishes follows the mapping (a velocity DoF now).
    assert r.mapping.dof_name == 'velocity'


def test_every_ekns_parameter_takes_effect_or_is_refused(graph):
    node = graph.add(EknsNode)
    assert graph.spin_until(lambda: node._active)
    r = node.runner
    effects = {**shared_effects(r), 'ekns_repetitions': (4, lambda: r.expected()['repetitions'])}
    reasons = check_parameters_honest(node, effects)
    assert {'n_clusters', 'kalman_position_noise', 'foot_joint'} <= set(reasons)


def test_misspelt_names_on_the_command_line_and_in_a_file_are_warned_about(ros_context, tmp_path,
                                                                          monkeypatch):
    """Issue 16: `-p n_cluster:=3` and `output_maping` in a params file were ignored silently."""
    params_file = tmp_path / 'ikns.yaml'
    params_file.write_text('/**:\n  ros__parameters:\n    output_maping: velocity\n    rho: 0.07\n')
    warnings = []
    logger = type('L', (), {'name': 'ikns_node', 'warning': staticmethod(warnings.append)})
    monkeypatch.setattr(IknsNode, 'get_logger', lambda self: logger())
    node = IknsNode(context=ros_context, cli_args=[
        '--ros-args', '-p', 'n_cluster:=3', '-p', 'autostart:=false', '--params-file', str(params_file)])
    try:
        assert node.srl_unknown_parameters == ['n_cluster', 'output_maping']
        assert node.params.rho == 0.07  # the file's known names still apply
        (text,) = warnings
        assert 'n_cluster, output_maping' in text and 'n_clusters' in text and 'output_mapping' in text
    finally:
        node.destroy_node()
