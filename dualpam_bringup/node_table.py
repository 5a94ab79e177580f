"""The package's executables and the simulated node graph: the one table that setup.py, the
bring-up (`dualpam_bringup.sim_bringup`) and ``launch/sim.launch.py`` all read.

This module imports only the standard library, so that setup.py can load it by path at build
time (before the package is installed) and a launch file can import it without loading any
node.  It also holds the console-script targets of the node executables (`executables`): each
catches SIGINT and SIGTERM before it imports its node module
(`dualpam_drivers.ros.executable`), so a node ends cleanly on a signal at any moment.
"""
import types

__all__ = ['NODES', 'TOOLS', 'GRAPH', 'CRITICAL', 'console_scripts', 'executables',
           'graph_name']

#: ROS node executables: name -> (module, node class).  ``ros2 run dualpam <name>`` runs the
#: module's ``main()`` (through `executables`); the bring-up composes the class in one process.
NODES = {
    'plant': ('dualpam_sim.nodes.plant', 'PlantNode'),
    'daq_driver': ('dualpam_drivers.nodes.daq_driver', 'DaqDriverNode'),
    'reference': ('dualpam_control.nodes.reference', 'ReferenceNode'),
    'position_loop': ('dualpam_control.nodes.position_loop', 'PositionLoopNode'),
    'pressure_loop': ('dualpam_control.nodes.pressure_loop', 'PressureLoopNode'),
    'recorder': ('dualpam_drivers.nodes.recorder', 'RecorderNode'),
    'player': ('dualpam_drivers.nodes.player', 'PlayerNode'),
    'foxglove_bridge': ('dualpam_drivers.nodes.foxglove_bridge', 'FoxgloveBridgeNode'),
}

#: Commands for people: name -> entry point.
TOOLS = {'dualpam': 'dualpam_bringup.cli:main'}

#: The graph on the simulated plant, in start order: (executable, namespace).  The
#: namespaced nodes take their ``side`` from the parameters file.
GRAPH = (
    ('plant', '/'),
    ('daq_driver', '/'),
    ('reference', '/'),
    ('position_loop', '/pam_a'),
    ('position_loop', '/pam_b'),
    ('pressure_loop', '/pam_a'),
    ('pressure_loop', '/pam_b'),
)

#: The nodes on the critical path sample -> pressure loop -> valve command, and the plant that
#: stands in for the hardware: the ones a real-time priority is given to.
CRITICAL = ('plant', 'daq_driver', 'pressure_loop')


#: This module's name (setup.py loads it by path, where ``__name__`` is not that).
_MODULE = 'dualpam_bringup.node_table'


def _executable(module):
    def main():
        from dualpam_drivers.ros.executable import run_module  # loads no rclpy
        return run_module(module)
    main.__doc__ = f'Run ``{module}.main()`` with SIGINT/SIGTERM caught from the start.'
    return main


#: Console-script targets: ``executables.<name>()`` runs node executable `name`.
executables = types.SimpleNamespace(**{name: _executable(module)
                                       for name, (module, _) in NODES.items()})


def console_scripts() -> list:
    """setuptools ``console_scripts`` lines for every node and tool."""
    lines = [f'{name} = {_MODULE}:executables.{name}' for name in NODES]
    return lines + [f'{name} = {target}' for name, target in TOOLS.items()]


def graph_name(exe: str, namespace: str) -> str:
    """Short name of one graph node: ``plant``, ``pam_a/position_loop``, ..."""
    return exe if namespace == '/' else f'{namespace.strip("/")}/{exe}'
