"""launch/sim.launch.py, run against stand-ins of the launch and launch_ros modules.

ROS launch is not installable here, so each class the launch file uses is replaced by a
recorder of its arguments; the test then checks what `ros2 launch` would be asked to start.
"""

import pytest

from dualpam_bringup.node_table import GRAPH
from dualpam_drivers.sampling.graph_membership import check_graph_id

from helpers import ROOT
from helpers.launch_stand_ins import entities, launch_description

LAUNCH_FILE = ROOT / 'launch' / 'sim.launch.py'


_MODULES = {
    'launch': ['LaunchDescription'],
    'launch.actions': ['DeclareLaunchArgument', 'EmitEvent', 'RegisterEventHandler'],
    'launch.conditions': ['UnlessCondition'],
    'launch.event_handlers': ['OnProcessExit'],
    'launch.events': ['Shutdown'],
    'launch.substitutions': ['LaunchConfiguration', 'PathJoinSubstitution', 'PythonExpression'],
    'launch_ros.actions': ['Node'],
    'launch_ros.parameter_descriptions': ['ParameterValue'],
    'launch_ros.substitutions': ['FindPackageShare'],
}


@pytest.fixture
def description(monkeypatch):
    return launch_description(monkeypatch, LAUNCH_FILE, _MODULES)


def _config_name(value):
    """The launch argument a ParameterValue or LaunchConfiguration stands for."""
    while type(value).__name__ == 'ParameterValue':
        value = value.args[0]
    return value.args[0]


def _text(value, namespace):
    """A namespace or remapping substitution as launch would render it, with the launch
    argument ``namespace`` set to `namespace` (a PythonExpression is evaluated, as launch does)."""
    if isinstance(value, str):
        return value
    if isinstance(value, list):
        return ''.join(_text(v, namespace) for v in value)
    kind = type(value).__name__
    if kind == 'LaunchConfiguration':
        assert value.args[0] == 'namespace'
        return namespace
    assert kind == 'PythonExpression', kind
    return str(eval(_text(value.args[0], namespace)))


def _ros_namespace(text):
    """A node's namespace argument as ROS resolves it (a relative one under the root)."""
    return '/' + text.strip('/') if text.strip('/') else '/'


def test_launch_starts_the_node_table_graph(description):
    nodes = entities(description, 'Node')
    assert [(n.kwargs['executable'], _ros_namespace(_text(n.kwargs['namespace'], '')))
            for n in nodes] == list(GRAPH)
    assert all(n.kwargs['package'] == 'dualpam' for n in nodes)


@pytest.mark.parametrize('namespace, prefix',
                         [('', ''), ('arm1', '/arm1'), ('/lab/arm2', '/lab/arm2')])
def test_the_namespace_argument_pushes_every_node_and_the_lockstep_clock(description, namespace,
                                                                         prefix):
    nodes = entities(description, 'Node')
    assert [_ros_namespace(_text(n.kwargs['namespace'], namespace)) for n in nodes] == [
        _ros_namespace(prefix + (ns if ns != '/' else '')) for _, ns in GRAPH]
    for node in nodes:
        ((source, target),) = node.kwargs['remappings']
        assert (source, _text(target, namespace)) == ('/clock', prefix + '/clock')


def test_every_node_reads_the_params_file_then_its_overrides(description):
    declared = {a.args[0] for a in entities(description, 'DeclareLaunchArgument')}
    assert declared == {'params_file', 'lockstep', 'duration_s', 'seed', 'method', 'respawn',
                        'namespace'}
    graph_ids = set()
    for node in entities(description, 'Node'):
        params_file, overrides = node.kwargs['parameters']
        assert _config_name(params_file) == 'params_file'
        exe = node.kwargs['executable']
        expected = {'lockstep'} | ({'seed', 'duration_s'} if exe == 'plant' else {'use_sim_time'})
        if exe == 'position_loop':
            expected.add('method')
        graph_ids.add(check_graph_id(overrides.pop('graph_id')))
        assert set(overrides) == expected, exe
        assert {k: _config_name(v) for k, v in overrides.items()
                if k != 'use_sim_time'} == {k: k for k in expected if k != 'use_sim_time'}
    assert len(graph_ids) == 1                       # one identity for the whole graph


def test_each_launch_draws_a_graph_identity_of_its_own(monkeypatch):
    def graph_id():
        node = entities(launch_description(monkeypatch, LAUNCH_FILE, _MODULES), 'Node')[0]
        return node.kwargs['parameters'][1]['graph_id']
    assert graph_id() != graph_id()


def _on_exit(description):
    """``{node: the one action run when it exits}`` of the OnProcessExit handlers."""
    out = {}
    for handler in entities(description, 'RegisterEventHandler'):
        on_exit = handler.args[0]
        assert type(on_exit).__name__ == 'OnProcessExit'
        (action,) = on_exit.kwargs['on_exit']
        out[on_exit.kwargs['target_action']] = action
    return out


def test_the_respawn_argument_reaches_every_node_but_the_plant(description):
    for node in entities(description, 'Node'):
        respawn = node.kwargs['respawn']
        if node.kwargs['executable'] == 'plant':
            assert respawn is False                  # the simulated rig, the clock in lockstep
        else:
            assert _config_name(respawn) == 'respawn'


def test_the_launch_ends_when_the_plant_exits(description):
    plant = next(n for n in entities(description, 'Node') if n.kwargs['executable'] == 'plant')
    emit = _on_exit(description)[plant]
    assert type(emit.kwargs['event']).__name__ == 'Shutdown'
    assert 'condition' not in emit.kwargs            # whatever respawn says


def test_any_other_node_that_exits_ends_the_launch_unless_it_is_respawned(description):
    endings = _on_exit(description)
    nodes = entities(description, 'Node')
    assert set(endings) == set(nodes)                # one handler per node
    for node in nodes:
        if node.kwargs['executable'] == 'plant':
            continue
        emit = endings[node]
        assert type(emit.kwargs['event']).__name__ == 'Shutdown'
        condition = emit.kwargs['condition']
        assert type(condition).__name__ == 'UnlessCondition'
        assert _config_name(condition.args[0]) == 'respawn'
