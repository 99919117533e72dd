"""srl_common.parameters: descriptors, ranges and refusals on a real in-process node."""

import pytest
import rclpy
from rclpy.parameter import Parameter

from srl_common.parameters import (
    ParameterError,
    ParameterSpec,
    check_value,
    declare_parameters,
    read_only_except,
    unknown_parameters,
    warn_unknown_parameters,
)

SPECS = [
    ParameterSpec('rate', 100.0, 'output rate', unit='Hz', minimum=1.0, maximum=1000.0),
    ParameterSpec('clusters', 10, 'number of calibration points', minimum=4, maximum=64),
    ParameterSpec('mapping', 'closure', 'output mapping', choices=('closure', 'velocity')),
    ParameterSpec('joint_names', ['a', 'b'], 'joints, by name'),
    ParameterSpec('limits', [0.1, 0.9], 'limits', minimum=0.0, maximum=1.0),
    ParameterSpec('excluded', [], 'excluded channels', type=Parameter.Type.INTEGER_ARRAY),
]


@pytest.fixture
def context(ros_context):
    return ros_context


def make_node(context, **overrides):
    return rclpy.create_node('p', context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in overrides.items()])


def test_defaults_and_descriptors(context):
    node = make_node(context)
    params = declare_parameters(node, SPECS)
    assert (params.rate, params.clusters, params.mapping) == (100.0, 10, 'closure')
    assert params.joint_names == ['a', 'b'] and list(params.excluded) == []
    rate = node.describe_parameter('rate')
    assert rate.description == 'output rate [Hz]'
    assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (1.0, 1000.0)
    assert node.describe_parameter('clusters').integer_range[0].to_value == 64
    assert 'one of: closure, velocity' in node.describe_parameter('mapping').additional_constraints
    node.destroy_node()


@pytest.mark.parametrize(('overrides', 'words'), [
    ({'rate': 0.5}, "parameter 'rate' = 0.5 is outside range [1.0, 1000.0]"),
    ({'clusters': 2}, "parameter 'clusters' = 2 is outside"),
    ({'mapping': 'radius'}, "must be one of ['closure', 'velocity']"),
    ({'limits': [0.1, 2.0]}, 'must be <= 1.0'),
    ({'rate': 'fast'}, 'has the wrong type, expected double'),
])
def test_start_up_refusals_say_what_and_how(context, overrides, words):
    node = make_node(context, **overrides)
    with pytest.raises(ParameterError) as error:
        declare_parameters(node, SPECS)
    assert words in str(error.value)
    assert '--ros-args -p' in str(error.value)
    node.destroy_node()


def test_run_time_set_is_checked_too(context):
    node = make_node(context)
    declare_parameters(node, SPECS)
    assert not node.set_parameters([Parameter('mapping', value='radius')])[0].successful
    assert not node.set_parameters([Parameter('limits', value=[-1.0, 0.5])])[0].successful
    assert node.set_parameters([Parameter('mapping', value='velocity')])[0].successful
    node.destroy_node()


def test_empty_list_default_takes_a_typed_override(context):
    node = make_node(context, excluded=[3, 17])
    assert list(declare_parameters(node, SPECS).excluded) == [3, 17]
    node.destroy_node()
    other = rclpy.create_node('q', context=context, parameter_overrides=[])
    spec = ParameterSpec('weights', [], 'weights', type=Parameter.Type.DOUBLE_ARRAY)
    assert declare_parameters(other, [spec]).weights == []
    assert other.set_parameters([Parameter('weights', value=[0.5, 1.5])])[0].successful
    other.destroy_node()


def test_check_value_rejects_non_finite():
    assert check_value(SPECS[0], float('nan')) == 'must be finite'
    assert check_value(SPECS[0], 10.0) is None


def test_resolve_parameters_reads_node_and_wildcard_keys_and_refuses_unknown_names(tmp_path):
    from srl_common.parameters import resolve_parameters

    path = tmp_path / 'p.yaml'
    path.write_text("/**:\n  ros__parameters:\n    rate: 50.0\n    clusters: 12\n"
                    "decoder:\n  ros__parameters:\n    clusters: 20\n    use_sim_time: true\n"
                    "other:\n  ros__parameters:\n    mapping: velocity\n")
    params = resolve_parameters(SPECS, 'decoder', [str(path)], {'limits': [0, 1]})
    # The node's own key overrides the wildcard; another node's key does not apply.
    assert (params.rate, params.clusters, params.mapping) == (50.0, 20, 'closure')
    assert params.limits == [0.0, 1.0] and isinstance(params.limits[0], float)
    assert resolve_parameters(SPECS, 'unnamed', [str(path)]).clusters == 12
    with pytest.raises(ParameterError, match=r"unknown parameter 'n_cluster'.*known parameters: clusters"):
        resolve_parameters(SPECS, 'decoder', overrides={'n_cluster': 3})
    with pytest.raises(ParameterError, match=r"'rate' = 5000.0 \(from the command line\) must be <= 1000"):
        resolve_parameters(SPECS, 'decoder', overrides={'rate': 5000.0})
    with pytest.raises(ParameterError, match=r"'mapping' = 3 .* wrong type, expected string"):
        resolve_parameters(SPECS, 'decoder', overrides={'mapping': 3})


def test_resolve_parameters_merges_a_group_under_both_keys_name_by_name(tmp_path):
    from srl_common.parameters import resolve_parameters

    specs = [ParameterSpec('gaze.dwell_time', 0.5, 'dwell', 's', 0.0, 5.0),
             ParameterSpec('gaze.tolerance', 0.05, 'tolerance', 'm', 0.0, 1.0)]
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    gaze:\n      dwell_time: 0.3\n'
                    'decoder:\n  ros__parameters:\n    gaze:\n      tolerance: 0.02\n')
    params = resolve_parameters(specs, 'decoder', [str(path)])
    assert (params.gaze_dwell_time, params.gaze_tolerance) == (0.3, 0.02)


def test_run_time_changes_reach_the_namespace_and_the_hook_and_whole_checks_refuse(context):
    node = make_node(context)
    changed = []

    def validate(candidate):
        if len(candidate.limits) != len(candidate.joint_names):
            raise ValueError('limits need one entry per joint')

    params = declare_parameters(node, SPECS, on_change=changed.append, validate=validate)
    assert node.set_parameters([Parameter('rate', value=50.0)])[0].successful
    assert params.rate == 50.0 and changed == [{'rate'}]
    result = node.set_parameters([Parameter('limits', value=[0.2, 0.3, 0.4])])[0]
    assert not result.successful and 'limits need one entry per joint' in result.reason
    assert params.limits == [0.1, 0.9] and changed == [{'rate'}]  # nothing changed
    both = node.set_parameters_atomically([Parameter('limits', value=[0.2, 0.3, 0.4]),
                                           Parameter('joint_names', value=['a', 'b', 'c'])])
    assert both.successful and params.limits == [0.2, 0.3, 0.4] and changed[-1] == {'limits', 'joint_names'}
    node.destroy_node()


def test_read_only_rows_are_refused_with_a_reason_and_say_so(context):
    node = make_node(context)
    params = declare_parameters(node, read_only_except(SPECS, live=('rate',)))
    assert node.set_parameters([Parameter('rate', value=20.0)])[0].successful
    result = node.set_parameters([Parameter('clusters', value=12)])[0]
    assert not result.successful and 'clusters' in result.reason and 'read-only' in result.reason
    assert params.clusters == 10
    assert 'read-only at run time' in node.describe_parameter('clusters').description
    node.destroy_node()


class Logger:
    def __init__(self):
        self.warnings = []

    def warning(self, text):
        self.warnings.append(text)


def test_unknown_names_from_the_command_line_and_a_params_file_are_warned_about(context, tmp_path):
    params_file = tmp_path / 'p.yaml'
    params_file.write_text('/**:\n  ros__parameters:\n    output_maping: closure\n    rate: 20.0\n')
    node = rclpy.create_node('p', context=context, cli_args=[
        '--ros-args', '-p', 'n_cluster:=3', '-p', 'clusters:=12', '--params-file', str(params_file)])
    logger = Logger()
    node.get_logger = lambda: logger
    params = declare_parameters(node, SPECS[:3])
    declare_parameters(node, SPECS[3:])  # a second table on the same node: still one check
    assert (params.clusters, params.rate) == (12, 20.0)
    assert unknown_parameters(node) == ['n_cluster', 'output_maping']
    assert warn_unknown_parameters(node) == ['n_cluster', 'output_maping']
    assert node.srl_unknown_parameters == ['n_cluster', 'output_maping']
    assert len(logger.warnings) == 1
    assert 'n_cluster, output_maping' in logger.warnings[0]
    assert 'knows: clusters, excluded, joint_names, limits, mapping, rate' in logger.warnings[0]
    node.destroy_node()


def test_no_warning_when_every_name_is_known(context):
    node = make_node(context, rate=20.0)
    logger = Logger()
    node.get_logger = lambda: logger
    declare_parameters(node, SPECS)
    assert warn_unknown_parameters(node) == [] and logger.warnings == []
    node.destroy_node()
