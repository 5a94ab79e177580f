"""launch/rig.launch.py, run against stand-ins of the launch and launch_ros modules (as
test/bringup/test_sim_launch_file.py does for sim.launch.py): what `ros2 launch` would be asked
to start.

Also the parent-death prefix it puts before every process, run for real: a process started
under it gets SIGTERM when its parent is killed (as ``ros2 launch`` on SIGTERM or SIGKILL).
"""
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time

import pytest

from dualpam_bringup.node_table import GRAPH
from dualpam_drivers.sampling.graph_membership import check_graph_id

from helpers import ROOT
from helpers.launch_stand_ins import entities, launch_description

LAUNCH_FILE = ROOT / 'launch' / 'rig.launch.py'


_MODULES = {
    'launch': ['LaunchDescription'],
    'launch.actions': ['DeclareLaunchArgument', 'EmitEvent', 'ExecuteProcess', 'LogInfo',
                       'RegisterEventHandler', 'SetEnvironmentVariable'],
    'launch.conditions': ['IfCondition'],
    'launch.event_handlers': ['OnProcessExit'],
    'launch.events': ['Shutdown'],
    'launch.substitutions': ['EnvironmentVariable', 'LaunchConfiguration',
                             'PathJoinSubstitution'],
    'launch_ros.actions': ['Node'],
    'launch_ros.substitutions': ['FindPackageShare'],
}


@pytest.fixture
def description(monkeypatch):
    return launch_description(monkeypatch, LAUNCH_FILE, _MODULES)


def _config(value):
    """The launch argument name of a LaunchConfiguration, else the value itself."""
    if type(value).__name__ == 'LaunchConfiguration':
        return '$' + value.args[0]
    return value


def test_driver_and_pressure_loops_share_one_process_the_rest_have_their_own(description):
    (critical,) = entities(description, 'ExecuteProcess')
    cmd = [[_config(p) for p in c] if isinstance(c, list) else _config(c)
           for c in critical.kwargs['cmd']]
    assert cmd[1:4] == ['-m', 'dualpam_drivers.ros.executable', 'dualpam_bringup.rig_critical']
    graph_id = cmd[-1].removeprefix('graph_id:=')
    assert cmd[4:] == ['--rt-priority', '$rt_priority', '--namespace', ['/', '$namespace'],
                       '--ros-args', '--params-file', '$params_file', '--params-file',
                       '$rig_file', '-p', f'graph_id:={check_graph_id(graph_id)}']
    nodes = entities(description, 'Node')
    expected = [(exe, ns) for exe, ns in GRAPH
                if exe not in ('plant', 'daq_driver', 'pressure_loop')] + [('recorder', '/')]

    def namespace(value):                   # with the namespace argument at its default ''
        parts = value if isinstance(value, list) else [value]
        return '/' + ''.join('' if _config(p) == '$namespace' else p for p in parts).strip('/')
    assert [(n.kwargs['executable'], namespace(n.kwargs['namespace'])) for n in nodes] == expected
    for node in nodes[:-1]:                 # the rig file after the params file, one identity
        assert [_config(p) for p in node.kwargs['parameters']] == [
            '$params_file', '$rig_file', {'graph_id': graph_id}]


def test_discovery_stays_on_this_machine_unless_the_environment_says_otherwise(description):
    (env,) = entities(description, 'SetEnvironmentVariable')
    name, value = env.args
    assert name == 'ROS_AUTOMATIC_DISCOVERY_RANGE'
    assert type(value).__name__ == 'EnvironmentVariable'
    assert value.args == (name,) and value.kwargs == {'default_value': 'LOCALHOST'}
    entries = description.args[0]
    (log,) = entities(description, 'LogInfo')
    assert entries.index(env) < entries.index(log) < entries.index(
        entities(description, 'ExecuteProcess')[0])           # said before anything starts


def test_recording_is_on_by_default_and_every_exit_ends_the_launch(description):
    declared = {a.args[0]: a.kwargs.get('default_value')
                for a in entities(description, 'DeclareLaunchArgument')}
    assert set(declared) == {'params_file', 'rig_file', 'rt_priority', 'record', 'bag',
                             'namespace'}
    assert declared['record'] == 'true'
    recorder = entities(description, 'Node')[-1]
    assert _config(recorder.kwargs['condition'].args[0]) == '$record'
    assert _config(recorder.kwargs['parameters'][0]['output']) == '$bag'
    assert recorder.kwargs['parameters'][0]['graph_only'] is True
    assert _config(recorder.kwargs['namespace']) == '$namespace'
    targets = []
    for handler in entities(description, 'RegisterEventHandler'):
        on_exit = handler.args[0]
        (emit,) = on_exit.kwargs['on_exit']
        assert type(emit.kwargs['event']).__name__ == 'Shutdown'
        targets.append(on_exit.kwargs['target_action'])
    assert targets == entities(description, 'ExecuteProcess') + entities(description, 'Node')


def _processes(description):
    return entities(description, 'ExecuteProcess') + entities(description, 'Node')


def test_every_process_is_started_under_the_parent_death_prefix(description):
    for proc in _processes(description):
        head, user = proc.kwargs['prefix']
        assert shlex.split(head) == ['setpriv', '--pdeathsig', 'TERM']
        assert head.endswith(' ')          # launch joins the parts before splitting
        assert _config(user) == '$launch-prefix' and user.kwargs == {'default': ''}
    # the launch log names the processes by executable, not by the prefix's 'setpriv'
    assert [n.kwargs['exec_name'] for n in entities(description, 'Node')] == \
        [n.kwargs['executable'] for n in entities(description, 'Node')]


# A parent that starts its argv as a child, prints the child's pid and waits; the child
# writes 'ready' and then, on SIGTERM, the signal's number to its file.
_PARENT = ('import subprocess, sys, time; p = subprocess.Popen(sys.argv[1:]); '
           'print(p.pid, flush=True); time.sleep(120)')
_CHILD = ('import signal, sys, time; f = sys.argv[1]; '
          'signal.signal(signal.SIGTERM, lambda n, _: (open(f, "w").write(str(n)), sys.exit(0))); '
          'open(f, "w").write("ready"); time.sleep(120)')


def _kill_parent(prefix, out, wait_s):
    """Start the child (writing to the file `out`) under `prefix` from a parent, SIGKILL the
    parent; what the child wrote within `wait_s` (s), and its pid."""
    parent = subprocess.Popen([sys.executable, '-c', _PARENT, *prefix, sys.executable, '-c',
                               _CHILD, str(out)], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    end = time.monotonic() + 30
    while not (out.is_file() and out.read_text()):
        assert time.monotonic() < end, 'the child did not start'
        time.sleep(0.01)
    parent.kill()
    parent.wait()
    end = time.monotonic() + wait_s
    while out.read_text() in ('ready', '') and time.monotonic() < end:   # '': being rewritten
        time.sleep(0.01)
    return out.read_text(), child


@pytest.mark.slow
@pytest.mark.skipif(shutil.which('setpriv') is None, reason='util-linux setpriv not installed')
def test_the_prefix_makes_a_process_get_sigterm_when_its_parent_dies(description, tmp_path):
    head, _ = entities(description, 'ExecuteProcess')[0].kwargs['prefix']
    prefixed = _kill_parent(shlex.split(head), tmp_path / 'prefixed', 10.0)
    # without it, the child outlives its parent (what ros2 launch's children did)
    bare = _kill_parent([], tmp_path / 'bare', 2.0)
    for _, pid in (prefixed, bare):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert prefixed[0] == str(int(signal.SIGTERM))
    assert bare[0] == 'ready'
