"""The graph's parameters checked before any node starts (`dualpam_bringup.params_check`).

The values each node is given are compared with what the real node declares from the same
files (rcl resolves wildcards and namespaces); the checks with hand-made values and the
nodes' own ranges; the commands (``dualpam sim`` in one process and in many, ``dualpam
main``, ``dualpam rig``) refuse a bad file or value with one line and exit code 2 before
anything starts, and write nothing.  Also the ``--rt-priority`` options' range and the probe
of the right to SCHED_FIFO.
"""
import argparse
import os
import shutil
import subprocess
import sys

import pytest
import yaml
from rclpy.parameter import Parameter

from dualpam_bringup import cli
from dualpam_bringup.graph.fifo_priority import check_fifo_permitted, rt_priority
from dualpam_bringup.main_job import reference_duration_s
from dualpam_bringup.params_check import (
    RCLPY_PARAMETERS,
    check_graph_parameters,
    check_node_values,
    check_params_file,
    given_values,
    unknown_names,
)
from dualpam_bringup.sim_bringup import GraphOptions, default_params_file, driver_vent_v
from dualpam_control.nodes.position_loop import PositionLoopNode
from dualpam_drivers.errors import CommandError
from dualpam_drivers.nodes.daq_driver import DaqDriverNode
from dualpam_drivers.ros.teardown import destroy_nodes

LOOPS = (('position_loop', '/pam_a'), ('position_loop', '/pam_b'))


def write(path, doc):
    path.write_text(yaml.safe_dump(doc) if not isinstance(doc, str) else doc)
    return str(path)


def block(**values):
    return {'ros__parameters': values}


def test_values_are_resolved_as_the_node_resolves_them(context, tmp_path):
    """Wildcards, a later file over an earlier one, a namespace written as nesting: each
    side's loop is given what the real node then declares."""
    first = write(tmp_path / 'first.yaml', {
        '/**': block(sample_rate_hz=250.0),
        '/**/position_loop': block(kp0_kpa_per_deg=0.2, mu=0.5),
        '/pam_b/position_loop': block(side='b')})
    second = write(tmp_path / 'second.yaml', {
        '/**/position_loop': block(kp0_kpa_per_deg=0.3),
        'pam_b': {'position_loop': block(mu=0.7)}})
    given = given_values([first, second], LOOPS)
    expected = {'pam_a/position_loop': (250.0, 0.3, 0.5, 'a'),
                'pam_b/position_loop': (250.0, 0.3, 0.7, 'b')}
    for ns in ('/pam_a', '/pam_b'):
        node = PositionLoopNode(context=context, namespace=ns,
                                cli_args=['--ros-args', '--params-file', first,
                                          '--params-file', second])
        try:
            name = f'{ns[1:]}/position_loop'
            real = [node.get_parameter(p).value
                    for p in ('sample_rate_hz', 'kp0_kpa_per_deg', 'mu', 'side')]
            assert real == list(expected[name])
            checked = check_node_values('position_loop', given[name])
            assert [checked[p] for p in ('sample_rate_hz', 'kp0_kpa_per_deg', 'mu', 'side')] \
                == real
        finally:
            destroy_nodes([node])


def test_node_values_fill_defaults_and_take_an_integer_for_a_float():
    values = check_node_values('position_loop', {'kp0_kpa_per_deg': 1})
    assert values['kp0_kpa_per_deg'] == 1.0 and type(values['kp0_kpa_per_deg']) is float
    assert values['mu'] == 0.6 and values['side'] == 'a'        # the paper's defaults


@pytest.mark.parametrize('exe, given, reason', [
    ('position_loop', {'kp0_kpa_per_deg': -1.0}, 'kp0_kpa_per_deg must be >= 1e-06'),
    ('position_loop', {'kp0_kpa_per_deg': 'fast'}, 'kp0_kpa_per_deg must be a number'),
    ('position_loop', {'side': 'c'}, "side must be one of"),
    ('plant', {'seed': -1}, 'seed must be >= 0'),
    ('daq_driver', {'valve_min_v': 5.0, 'valve_max_v': 5.0}, 'valve_min_v must be < valve_max_v'),
    ('daq_driver', {'backend': 'contec', 'rig.clock_timeout_samples': 1},
     'rig.clock_timeout_samples must be >= 2'),
])
def test_a_value_the_node_refuses_is_refused_with_its_reason(exe, given, reason):
    with pytest.raises(ValueError, match=reason):
        check_node_values(exe, given)


def test_the_rig_parameters_count_only_with_the_contec_backend():
    """The simulated driver declares no rig.* parameter, so it ignores them, as here."""
    values = check_node_values('daq_driver', {'rig.clock_timeout_samples': 1})
    assert 'rig.clock_timeout_samples' not in values


@pytest.mark.parametrize('backend', ['sim', 'contec'])
def test_the_check_knows_what_the_real_driver_declares_with_each_backend(backend, board,
                                                                         context):
    """The driver node (on the fake libcaio for ``contec``), given the same values: it
    declares exactly the names the check fills in, with the values the check resolves."""
    given = {'backend': backend, 'watchdog_samples': 20, 'rig.library': str(board.library),
             'rig.guardian': False, 'rig.angle_source': 'ai', 'rig.angle_cal_raw_2': 4.5,
             'rig.clock_timeout_samples': 700}
    checked = check_node_values('daq_driver', given)
    assert ('rig.clock_timeout_samples' in checked) == (backend == 'contec')
    node = DaqDriverNode(context=context, namespace='/params_check',
                         parameter_overrides=[Parameter(k, value=v) for k, v in given.items()])
    try:
        declared = {name: p.value for name, p in node.get_parameters_by_prefix('').items()
                    if name not in RCLPY_PARAMETERS}
    finally:
        destroy_nodes([node])
    assert declared == checked


def test_unknown_names_are_the_ones_no_node_of_the_graph_declares():
    graph = (('reference', '/'),) + LOOPS
    given = {'reference': {'kp0_kpa_per_deg': 0.1, 'use_sim_time': True, 'lockstep': True},
             'pam_a/position_loop': {'kp0_kpa_per_degg': 0.1, 'qos_overrides./x.depth': 3},
             'pam_b/position_loop': {'kp0_kpa_per_degg': 0.1, 'gain': 2.0}}
    # kp0 is a position loop's (not the reference's) and lockstep the command's own: neither
    # is reported; rclpy's use_sim_time and QoS overrides are not either
    assert unknown_names(given, graph, overrides=('lockstep',)) == {
        'kp0_kpa_per_degg': ['pam_a/position_loop', 'pam_b/position_loop'],
        'gain': ['pam_b/position_loop']}


@pytest.mark.parametrize('text, reason', [
    ('a: [1,\n', r'is not YAML: .* \(line 2\)'),
    ('just text\n', 'is not a ROS 2 params file: it holds a str'),
    ('- 1\n- 2\n', 'is not a ROS 2 params file: it holds a list'),
])
def test_a_file_that_is_no_params_file_is_named(tmp_path, text, reason):
    path = write(tmp_path / 'p.yaml', text)
    with pytest.raises(CommandError, match=f'params file {path} {reason}'):
        check_params_file(path)


def test_a_missing_file_and_one_rcl_refuses_are_named(tmp_path):
    with pytest.raises(CommandError, match='cannot read the params file .*nope.yaml: No such'):
        given_values([str(tmp_path / 'nope.yaml')])
    path = write(tmp_path / 'flat.yaml', '/plant:\n  seed: 3\n')     # no ros__parameters
    with pytest.raises(CommandError, match=f'{path} is not a ROS 2 params file: Cannot have a '
                                           'value before ros__parameters at line 2$'):
        given_values([path])


def test_an_empty_file_is_taken_as_rcl_takes_it(tmp_path):
    path = write(tmp_path / 'empty.yaml', '')
    assert given_values([path], LOOPS)['pam_a/position_loop'] == {
        'use_sim_time': False, 'start_type_description_service': False}


def test_the_graph_check_applies_the_command_overrides_and_warns_of_typos(tmp_path, capsys):
    typo = write(tmp_path / 'typo.yaml', {'/**/position_loop': block(kp0_kpa_per_degg=0.1)})
    options = GraphOptions(params_files=(default_params_file(), typo), seed=7, lockstep=True,
                           method='pid')
    values = check_graph_parameters(options, prog='dualpam main')
    assert values['plant']['seed'] == 7 and values['plant']['lockstep'] is True
    assert values['pam_b/position_loop']['method'] == 'pid'
    assert values['pam_b/position_loop']['kp0_kpa_per_deg'] == 0.08     # unchanged: ignored
    assert capsys.readouterr().err.splitlines() == [
        'dualpam main: warning: kp0_kpa_per_degg (given to pam_a/position_loop, '
        'pam_b/position_loop) is not a parameter of any node of the graph: ignored']


def test_the_graph_check_names_the_node_that_refuses(tmp_path):
    bad = write(tmp_path / 'bad.yaml', {'/pam_b/pressure_loop': block(p_v_per_kpa=-1.0)})
    options = GraphOptions(params_files=(default_params_file(), bad))
    with pytest.raises(CommandError, match=r'^pam_b/pressure_loop: p_v_per_kpa must be >= 0\.0, '
                                           r'got -1\.0$'):
        check_graph_parameters(options)


def test_the_supervisor_vents_a_dead_driver_with_the_driver_s_own_vent_v(tmp_path):
    """Read as the driver reads it: from a wildcard block, and the command's override on top."""
    path = write(tmp_path / 'vent.yaml', {'/**': block(vent_v=1.5)})
    assert driver_vent_v(GraphOptions(params_files=(path,))) == 1.5
    assert driver_vent_v(GraphOptions(params_files=(path,),
                                      overrides=(('vent_v', 2.5),))) == 2.5
    assert driver_vent_v(GraphOptions(params_files=(default_params_file(),))) == 0.0


BAD_FILE = {'/**/position_loop': block(kp0_kpa_per_deg=-1.0)}
REASON = 'pam_a/position_loop: kp0_kpa_per_deg must be >= 1e-06, got -1.0'


REFUSED = [
    (['sim', '--processes', 'one', '--lockstep', '--duration', '1', '--params-file', 'bad.yaml'],
     REASON),
    (['sim', '--lockstep', '--duration', '1', '--params-file', 'bad.yaml'], REASON),
    (['main', '--out', 'run', '--params-file', 'bad.yaml'], REASON),
    (['main', '--out', 'run', '--processes', 'separate', '--params-file', 'bad.yaml'], REASON),
    (['main', '--out', 'run', '--params-file', 'plant.yaml'],
     'plant: lockstep_timeout_s must be >= 0.01, got 0.0'),
    (['main', '--out', 'run', '--params-file', 'text.yaml'],
     'the params file text.yaml is not a ROS 2 params file'),
    (['sim', '--duration', '1', '--params-file', 'missing.yaml'],
     'cannot read the params file missing.yaml'),
    (['main', '--out', 'run', '--params-file', 'compound.yaml'],
     "the main job plays a sinusoid reference; use 'dualpam sim'"),
]


@pytest.mark.parametrize('command, reason', REFUSED,
                         ids=[' '.join(c) for c, _ in REFUSED])
def test_commands_refuse_bad_parameters_before_anything_starts(command, reason, tmp_path,
                                                               monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / 'bad.yaml', BAD_FILE)
    write(tmp_path / 'text.yaml', 'just text\n')
    write(tmp_path / 'compound.yaml', {'/reference': block(kind='compound')})
    write(tmp_path / 'plant.yaml', {'/plant': block(lockstep_timeout_s=0.0)})
    assert cli.main(command) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f'dualpam {command[0]}: error: {reason}'), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bad.yaml', 'compound.yaml',
                                                          'plant.yaml', 'text.yaml']


def test_the_main_job_runs_for_the_whole_reference_it_is_given():
    values = check_node_values('reference', {'period_s': 2.0, 'cycles': 3, 'repeats': 2})
    assert reference_duration_s(values) == 12.0          # 2 s x 3 periods, played twice


def test_the_rig_refuses_a_bad_controller_file_before_it_starts(board, tmp_path, monkeypatch,
                                                                capsys):
    run = tmp_path / 'run'                   # tmp_path also holds the fake board's files
    run.mkdir()
    monkeypatch.chdir(run)
    doc = yaml.safe_load(open(os.path.join(os.path.dirname(default_params_file()),
                                           'rig.yaml')))
    doc['/**/daq_driver']['ros__parameters']['rig']['library'] = str(board.library)
    rig = write(run / 'rig.yaml', doc)
    write(run / 'bad.yaml', BAD_FILE)
    assert cli.main(['rig', '--config', rig, '--params-file', 'bad.yaml', '--bag', 'b']) == 2
    assert capsys.readouterr().err.splitlines() == [f'dualpam rig: error: {REASON}']
    assert sorted(p.name for p in run.iterdir()) == ['bad.yaml', 'rig.yaml']


@pytest.mark.parametrize('text, value', [('0', 0), ('1', 1), ('99', 99)])
def test_rt_priority_takes_0_and_the_fifo_range(text, value):
    assert rt_priority(text) == value


@pytest.mark.parametrize('text', ['-1', '100', '200', 'high', '1.5'])
def test_rt_priority_refuses_the_rest(text):
    with pytest.raises(argparse.ArgumentTypeError):
        rt_priority(text)


@pytest.mark.parametrize('command', [['sim', '--processes', 'one'], ['sim'], ['rig'],
                                     ['bench', 'graph'], ['bench', 'rig']],
                         ids=' '.join)
def test_every_rt_priority_option_refuses_a_priority_out_of_range(command, tmp_path,
                                                                  monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*command, '--rt-priority', '100']) == 2
    prog = ' '.join(command[:2] if command[0] == 'bench' else command[:1])
    assert capsys.readouterr().err.splitlines() == [
        f'dualpam {prog}: error: argument --rt-priority: 100 is neither 0 (normal '
        'scheduling) nor a SCHED_FIFO priority (1-99)']
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_fifo_without_the_right_to_it_is_refused_with_chrt_s_reason():
    """Run without CAP_SYS_NICE (setpriv drops it) and, as root in CI, no rtprio limit either."""
    setpriv = shutil.which('setpriv')
    drop = [setpriv, '--inh-caps=-sys_nice', '--bounding-set=-sys_nice']
    if setpriv is None or subprocess.run(drop + ['true']).returncode != 0:
        pytest.skip('setpriv cannot drop CAP_SYS_NICE here')
    probe = ('from dualpam_bringup.graph.fifo_priority import check_fifo_permitted as c\n'
             'try:\n    c(5)\nexcept Exception as e:\n    print(e)\n')
    done = subprocess.run(drop + [sys.executable, '-c', probe], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert done.stdout.startswith('--rt-priority 5: not permitted here (chrt: '), done
    assert 'Operation not permitted' in done.stdout


@pytest.mark.slow
def test_fifo_with_the_right_to_it_passes():
    """Where the kernel grants a process SCHED_FIFO 1 (asked directly, not through chrt)."""
    ask = 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))'
    if subprocess.run([sys.executable, '-c', ask], capture_output=True).returncode != 0:
        pytest.skip('this user may not use SCHED_FIFO')
    check_fifo_permitted(1)
