"""Launch a graph file on a ROS machine: ros2 launch srl_bringup graph.launch.py graph:=<file>.

Reads the same YAML as ``python -m srl_bringup graph`` (srl_bringup.graph.runner.load_graph):
``graph:=`` is a path or an installed graph's name (``full_system`` or ``full_system.yaml``).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from srl_bringup.graph.runner import description_parameters, load_graph, resolve_params_file


def nodes(context):
    graph = load_graph(LaunchConfiguration('graph').perform(context))
    return [
        Node(
            package=n.package,
            executable=n.executable,
            name=n.name or None,
            arguments=list(n.arguments),
            parameters=[str(resolve_params_file(f, graph.path.parent)) for f in n.params_files]
            + [n.parameters, description_parameters(graph, n)],
            remappings=list(n.remappings.items()),
            output='screen',
        )
        for n in graph.nodes
    ]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument('graph', description='graph YAML file, or an installed graph by name'),
         OpaqueFunction(function=nodes)]
    )
