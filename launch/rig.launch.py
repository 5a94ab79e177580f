"""The dualpam node graph on the real rig, for a ROS 2 install (`ros2 launch`).

Equivalent to ``dualpam rig`` (doc/rig.md): the simulated graph of the package's node table
(`dualpam_bringup.node_table.GRAPH`) without the plant, the DAQ driver on the Contec backend.
The driver and both pressure loops run composed in one process (`dualpam_bringup.rig_critical`:
SCHED_FIFO at ``rt_priority`` and mlockall where permitted, one warning line where not); the
reference, both position loops and the recorder in their own processes.

    ros2 launch dualpam rig.launch.py
    ros2 launch dualpam rig.launch.py rig_file:=/path/to/my_rig.yaml record:=false

Arguments: ``params_file`` (default: the package's config/dualpam.yaml), ``rig_file`` (default:
its config/rig.yaml, loaded after the params file), ``rt_priority`` (1-99; 0: normal
scheduling), ``record`` (default true), ``bag`` (the bag directory; '' = the recorder's
``rosbag2_<date>``) and ``namespace`` (push the graph into /NAME; default: the root).  The rig
starts disarmed: ``ros2 service call /daq_driver/arm std_srvs/srv/Trigger``.

Each launch draws the run's graph identity and gives it to every node (``graph_id``).
Discovery stays on this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is LOCALHOST unless the
environment sets it (SUBNET to reach the lab network); the first line logged says which.

Any process that exits ends the launch.  Unlike ``dualpam rig``, launch then stops all
processes at once, not the driver's first; the driver vents on its SIGINT all the same, and
its dead-man guardian vents should it die.

SIGTERM or SIGKILL to ``ros2 launch`` itself ends it at once without stopping its processes
(Jazzy's launch, ros2/launch#666): an armed rig would keep running with nothing to stop it.
So every process is started under `PDEATHSIG_PREFIX` (util-linux ``setpriv``, Linux
``PR_SET_PDEATHSIG``): the kernel sends each SIGTERM when ``ros2 launch`` dies, and the
driver vents.  A ``launch-prefix`` given on the command line comes after it.
"""
import sys

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    LogInfo,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from dualpam_bringup import rig_critical
from dualpam_bringup.node_table import GRAPH, graph_name
from dualpam_drivers.sampling.graph_membership import draw_graph_id

#: Run in the critical process, not on their own.
_CRITICAL = ('daq_driver', 'pressure_loop')
#: Before every process's command: SIGTERM to it when its parent, ``ros2 launch``, dies.
PDEATHSIG_PREFIX = 'setpriv --pdeathsig TERM'
#: The discovery range variable (LOCALHOST unless the environment sets it).
RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    rig_file = LaunchConfiguration('rig_file')
    config = [FindPackageShare('dualpam'), 'config']
    args = [
        DeclareLaunchArgument('params_file',
                              default_value=PathJoinSubstitution(config + ['dualpam.yaml'])),
        DeclareLaunchArgument('rig_file',
                              default_value=PathJoinSubstitution(config + ['rig.yaml'])),
        DeclareLaunchArgument('rt_priority', default_value=str(rig_critical.DEFAULT_RT_PRIORITY),
                              description='SCHED_FIFO priority of driver + pressure loops'),
        DeclareLaunchArgument('record', default_value='true'),
        DeclareLaunchArgument('bag', default_value=''),
        DeclareLaunchArgument('namespace', default_value='',
                              description='push the graph into /NAME'),
    ]
    discovery = [
        SetEnvironmentVariable(RANGE, EnvironmentVariable(RANGE, default_value='LOCALHOST')),
        LogInfo(msg=['dualpam rig: discovery range ', EnvironmentVariable(RANGE),
                     ' (LOCALHOST unless the environment sets ', RANGE, ')']),
    ]
    namespace = LaunchConfiguration('namespace')
    graph_id = draw_graph_id()
    prefix = [PDEATHSIG_PREFIX + ' ', LaunchConfiguration('launch-prefix', default='')]
    critical = ExecuteProcess(
        cmd=[sys.executable, '-m', 'dualpam_drivers.ros.executable', rig_critical.MODULE,
             '--rt-priority', LaunchConfiguration('rt_priority'), '--namespace',
             ['/', namespace], '--ros-args', '--params-file', params_file,
             '--params-file', rig_file, '-p', f'graph_id:={graph_id}'],
        name='daq_driver', output='screen', prefix=prefix)
    processes = [critical]
    names = ['daq_driver']
    for exe, ns in GRAPH:
        if exe == 'plant' or exe in _CRITICAL:
            continue
        processes.append(Node(package='dualpam', executable=exe, name=exe,
                              namespace=namespace if ns == '/' else [namespace, ns],
                              parameters=[params_file, rig_file, {'graph_id': graph_id}],
                              output='screen', prefix=prefix, exec_name=exe))
        names.append(graph_name(exe, ns))
    recorder = Node(package='dualpam', executable='recorder', name='recorder',
                    namespace=namespace,
                    parameters=[{'output': LaunchConfiguration('bag'), 'graph_only': True}],
                    output='screen', prefix=prefix, exec_name='recorder',
                    condition=IfCondition(LaunchConfiguration('record')))
    processes.append(recorder)
    names.append('recorder')
    endings = [RegisterEventHandler(OnProcessExit(
        target_action=proc, on_exit=[EmitEvent(event=Shutdown(reason=f'{name} exited'))]))
        for proc, name in zip(processes, names)]
    return LaunchDescription(args + discovery + processes + endings)
