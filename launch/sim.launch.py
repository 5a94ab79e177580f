"""The dualpam node graph on the simulated plant, for a ROS 2 install (`ros2 launch`).

Equivalent to ``dualpam sim``: the nodes of the package's node table
(`dualpam_bringup.node_table.GRAPH`), each in its own process, all reading the same
parameters file.

    ros2 launch dualpam sim.launch.py
    ros2 launch dualpam sim.launch.py lockstep:=true duration_s:=56 method:=pid seed:=3
    ros2 launch dualpam sim.launch.py params_file:=/path/to/my.yaml

Arguments: ``params_file`` (default: the package's config/dualpam.yaml), ``lockstep``
(simulated time: the plant publishes /clock and steps only when the loops have answered),
``duration_s`` (seconds of samples, 0 = until Ctrl-C; the plant stops, then the launch ends),
``seed``, ``method`` (pid, pid_ff, pid_af), ``respawn`` (restart a dead node in place),
``namespace`` (push the whole graph into /NAME, so that several actuators share a domain;
default: the root namespace).

Each launch draws the run's graph identity and gives it to every node (``graph_id``), so that
no message of another graph reaches its loops.  Unlike ``dualpam sim``, launch does not look
for a graph already running in the namespace first.

A node that exits ends the launch (launch then sends SIGINT to every node; the driver vents
both PAMs on its own), unless ``respawn:=true``: launch then restarts it while the rest keeps
running.  The plant is never restarted: it is the simulated rig and, in lockstep, the clock,
so its exit (its duration reached, or its death) always ends the launch.  Unlike
``dualpam sim``, launch stops all nodes at once, not the driver first (doc/graph.md,
"Starting and stopping the graph").
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import UnlessCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from dualpam_bringup.node_table import GRAPH, graph_name
from dualpam_drivers.sampling.graph_membership import draw_graph_id


def graph_clock(namespace):
    """The lockstep clock of the graph in `namespace` (a substitution): /clock, /NAME/clock."""
    return PythonExpression(["('/' + '", namespace, "'.strip('/') + '/clock').replace('//', '/')"])


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    lockstep = ParameterValue(LaunchConfiguration('lockstep'), value_type=bool)
    respawn = LaunchConfiguration('respawn')
    args = [
        DeclareLaunchArgument('params_file', default_value=PathJoinSubstitution(
            [FindPackageShare('dualpam'), 'config', 'dualpam.yaml'])),
        DeclareLaunchArgument('lockstep', default_value='false'),
        DeclareLaunchArgument('duration_s', default_value='0.0'),
        DeclareLaunchArgument('seed', default_value='0'),
        DeclareLaunchArgument('method', default_value='pid_af'),
        DeclareLaunchArgument('respawn', default_value='false',
                              description='restart a dead node in place (never the plant)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='push the graph into /NAME (several actuators in '
                                          'one domain)'),
    ]
    namespace = LaunchConfiguration('namespace')
    graph_id = draw_graph_id()
    nodes = []
    for exe, ns in GRAPH:
        overrides = {'lockstep': lockstep, 'graph_id': graph_id}
        if exe == 'plant':
            overrides['seed'] = ParameterValue(LaunchConfiguration('seed'), value_type=int)
            overrides['duration_s'] = ParameterValue(LaunchConfiguration('duration_s'),
                                                     value_type=float)
        else:
            overrides['use_sim_time'] = lockstep    # the plant is the clock
        if exe == 'position_loop':
            overrides['method'] = LaunchConfiguration('method')
        nodes.append(Node(package='dualpam', executable=exe, name=exe,
                          namespace=namespace if ns == '/' else [namespace, ns],
                          parameters=[params_file, overrides], output='screen',
                          remappings=[('/clock', graph_clock(namespace))],
                          respawn=False if exe == 'plant' else respawn))
    endings = []
    for node, (exe, ns) in zip(nodes, GRAPH):
        if exe == 'plant':
            end = EmitEvent(event=Shutdown(reason='the plant exited'))
        else:
            end = EmitEvent(event=Shutdown(reason=f'{graph_name(exe, ns)} exited'),
                            condition=UnlessCondition(respawn))
        endings.append(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=[end])))
    return LaunchDescription(args + nodes + endings)
