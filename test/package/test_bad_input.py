"""Bad input to every command: one line naming the input, exit code 2, nothing half-written.

First the cases found by hand (a reference table too short, too long, too large in angle,
binary or missing; a bag whose topics have the wrong types; bad options; SIGINT and SIGTERM
while scoring), then property tests (hypothesis) that feed random and hostile files to every
command that reads a file: ``dualpam experiment demo --reference-csv``, ``dualpam score``,
``recorder --reindex``, ``player`` with a bag, and the reference node's ``table_csv``.  The
commands are called in-process through their entry points.  Every refusal must be exactly one
line ``<prog>: error: <reason>`` on stderr that names the input, exit code 2, no traceback, and
no output left behind; an input that turns out to be acceptable must give complete outputs.
"""
import argparse
import contextlib
import csv
import hashlib
import importlib
import io
import math
import os
import signal
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore

from dualpam_bringup import cli
from dualpam_control.core import reference_config
from dualpam_control.tools import score as score_cli
from dualpam_drivers.bags.reader import MAGIC, open_bag
from dualpam_drivers.bags.writer import BagWriter
from dualpam_drivers.parameters import checked_build, defaults
from dualpam_drivers.ros import bag_messages
from dualpam_sim.experiments import demo
from dualpam_sim.tools import arguments

from helpers import DATA

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T_NS = 2_000_000                     # sample period, ns
BASE_NS = 1_700_000_000_000_000_000
PROPERTY = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


# ------------------------------------------------------------------------------- helpers

def run_cli(argv):
    """``dualpam ARGV`` in-process: (exit code, stdout, stderr).  A warning that the command
    line would print on stderr beside the error line (any but a DeprecationWarning, which
    Python shows only for ``__main__``) fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        rc = cli.main(argv)
    assert not [str(w.message) for w in caught
                if not issubclass(w.category, DeprecationWarning)]
    return rc, out.getvalue(), err.getvalue()


def assert_one_error_line(rc, err, prog, names):
    """Exit code 2 and exactly one line ``<prog>: error: ...`` naming `names` (its input)."""
    assert 'Traceback' not in err, err
    lines = err.splitlines()
    assert rc == 2 and len(lines) == 1, (rc, err)
    assert lines[0].startswith(f'{prog}: error: '), err
    assert any(str(name) in lines[0] for name in names), (names, err)
    return lines[0]


def snapshot(path):
    """Every file under `path` with its bytes (a directory tree's state)."""
    path = Path(path)
    if not path.exists():
        return None
    return {str(p.relative_to(path)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(path.rglob('*'))}


def _types(name):
    return TYPESTORE.types[name]


def joint_state_cdr(stamp_ns, names, positions):
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    msg = _types('sensor_msgs/msg/JointState')(
        header=_types('std_msgs/msg/Header')(
            stamp=_types('builtin_interfaces/msg/Time')(sec=sec, nanosec=nsec), frame_id=''),
        name=list(names), position=np.array(positions, dtype=float),
        velocity=np.array([], float), effort=np.array([], float))
    return TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def fluid_pressure_cdr(stamp_ns, value):
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    msg = _types('sensor_msgs/msg/FluidPressure')(
        header=_types('std_msgs/msg/Header')(
            stamp=_types('builtin_interfaces/msg/Time')(sec=sec, nanosec=nsec), frame_id=''),
        fluid_pressure=float(value), variance=0.0)
    return TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/FluidPressure')


def float64_cdr(value):
    return TYPESTORE.serialize_cdr(_types('std_msgs/msg/Float64')(data=float(value)),
                                   'std_msgs/msg/Float64')


#: The reference of `write_good_bag`: sinusoid 20 deg about 30 deg, 0.1 s period, 3 cycles.
GOOD_PARAMS = {'/reference.kind': 'sinusoid', '/reference.period_s': '0.1',
               '/reference.cycles': '3'}


def write_good_bag(path, reference_type='sensor_msgs/msg/JointState'):
    """A bag that scores: 3 periods of the reference, an angle 1 deg behind, the gain, and
    the reference parameters in custom_data."""
    n = 150
    t = np.arange(n) * T_NS / 1e9
    theta_d = 30.0 + 20.0 * np.sin(2 * np.pi * t / 0.1)
    with BagWriter(path, custom_data=GOOD_PARAMS) as writer:
        ref = writer.add_topic('/reference', reference_type)
        ang = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        kp = writer.add_topic('/pam_a/kp', 'sensor_msgs/msg/JointState')
        for k in range(n):
            stamp = BASE_NS + k * T_NS
            if reference_type.endswith('JointState'):
                writer.write(ref, joint_state_cdr(stamp, ['bend'], [math.radians(theta_d[k])]),
                             stamp)
            else:
                writer.write(ref, fluid_pressure_cdr(stamp, 101325.0), stamp)
            writer.write(ang, joint_state_cdr(stamp, ['bend'], [math.radians(theta_d[k] - 1)]),
                         stamp)
            writer.write(kp, joint_state_cdr(stamp, ['kp_amplification'], [1.0]), stamp)
    return str(path)


@pytest.fixture(scope='module')
def good_bag_files(tmp_path_factory):
    """{file name: bytes} of a good bag (copied and damaged by the tests)."""
    path = write_good_bag(tmp_path_factory.mktemp('good') / 'bag')
    return {name: Path(path, name).read_bytes() for name in os.listdir(path)}


class BagFiles(dict):
    """{file name: bytes} of a bag directory, shown by size and digest (not 40 kB of bytes)."""

    def __repr__(self):
        return 'BagFiles(' + ', '.join(
            f'{k}: {len(v)} bytes, sha1 {hashlib.sha1(v).hexdigest()[:10]}'
            for k, v in sorted(self.items())) + ')'


def put_bag(root, files, name='bag'):
    path = Path(root, name)
    path.mkdir()
    for file_name, data in files.items():
        Path(path, file_name).write_bytes(data)
    return str(path)


# ------------------------------------------------------- experiment demo --reference-csv

DEMO = 'dualpam experiment demo'
DEMO_CSV_CASES = {
    'three rows over 0.2 ms': ('time_s,angle_deg\n0,10\n0.0001,20\n0.0002,30\n', 'shorter than'),
    'time column to 1e9 s': ('time_s,angle_deg\n0,10\n1e9,20\n', 'longer than'),
    'angles of 1e6 deg': ('time_s,angle_deg\n0,10\n10,1e6\n', "outside the rig's angle range"),
    'binary': (bytes(range(256)) * 4, 'not a UTF-8 text file'),
    'NUL in a field': ('time_s,angle_deg\n0,1\x00\n2,3\n', 'line 2'),
    'no data rows': ('time_s,angle_deg\n', 'at least 2'),
}


@pytest.fixture
def no_simulation(monkeypatch):
    """The demo's simulation replaced by a guard: bad input must be refused before it."""
    def refuse(*_args, **_kwargs):
        raise AssertionError('the demo simulated a reference it should have refused')
    monkeypatch.setattr(demo, 'simulate_jobs', refuse)


@pytest.mark.parametrize('case', sorted(DEMO_CSV_CASES))
def test_demo_refuses_a_bad_reference_csv(tmp_path, no_simulation, case):
    content, why = DEMO_CSV_CASES[case]
    csv_path = tmp_path / 'ref.csv'
    if isinstance(content, bytes):
        csv_path.write_bytes(content)
    else:
        csv_path.write_text(content)
    out = tmp_path / 'out'
    rc, stdout, err = run_cli(['experiment', 'demo', '--out', str(out), '--reference-csv',
                               str(csv_path)])
    assert why in assert_one_error_line(rc, err, DEMO, [csv_path])
    assert not out.exists() and stdout == ''


@pytest.mark.parametrize('make, why', [
    (lambda p: p, 'cannot read (No such file or directory)'),       # does not exist
    (lambda p: (p.mkdir(), p)[1], 'not a regular file'),            # a directory
    (lambda p: Path('/dev/zero'), 'not a regular file'),            # endless, no newline
])
def test_demo_refuses_a_missing_or_special_file(tmp_path, no_simulation, make, why):
    csv_path = make(tmp_path / 'ref.csv')
    rc, _, err = run_cli(['experiment', 'demo', '--out', str(tmp_path / 'out'),
                          '--reference-csv', str(csv_path)])
    assert why in assert_one_error_line(rc, err, DEMO, [csv_path])
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('options, why', [
    (['--repeats', '0'], '--repeats must be within 1 .. 100'),
    (['--repeats', '101'], '--repeats must be within 1 .. 100'),
    (['--seed', '-1'], 'argument --seed: -1 is not within 0 .. 2147483647'),
    (['--seed', 'x'], "argument --seed: not an integer: 'x'"),
    (['--seed', '2147483648'], 'argument --seed: 2147483648 is not within'),
    (['--colour'], 'unrecognized arguments: --colour'),
    (['--repeats', '100'], 'samples, more than 2e+07'),    # 3 x 100 runs of 3 x 60 s
])
def test_demo_refuses_bad_options(tmp_path, no_simulation, options, why):
    rc, _, err = run_cli(['experiment', 'demo', '--out', str(tmp_path / 'out'), *options])
    assert why in assert_one_error_line(rc, err, DEMO, [options[0]])
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('argv, why', [
    (['bench'], "'dualpam bench' needs a subcommand: bench protocol, bench graph"),
    (['experiment', '--out', 'o'], "'dualpam experiment' needs a subcommand: experiment paper"),
    (['experiment', 'papper'], "unknown subcommand 'experiment papper' (choose from "
                               'experiment paper, experiment demo'),
    (['simulate'], "unknown subcommand 'simulate' (choose from bench calibrate"),
    (['--version'], "unknown option '--version'"),
])
def test_a_command_line_that_names_no_subcommand_is_one_line(argv, why, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, stdout, err = run_cli(argv)
    assert why in assert_one_error_line(rc, err, 'dualpam', [argv[0]])
    assert stdout == '' and list(tmp_path.iterdir()) == []


def _parser_of(name):
    module = importlib.import_module(cli.SUBCOMMANDS[name][0])
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser


SEEDED = sorted(name for name in cli.SUBCOMMANDS
                if '--seed' in _parser_of(name)._option_string_actions)


def test_every_seed_option_takes_the_plant_node_s_range():
    """A seed one command takes, every other takes (the graph's plant: 0 .. 2**31 - 1)."""
    assert len(SEEDED) == 10, SEEDED
    for name in SEEDED:
        action = _parser_of(name)._option_string_actions['--seed']
        assert action.type is arguments.seed and action.default == 0, name


@pytest.mark.parametrize('name', SEEDED)
def test_every_command_refuses_a_negative_seed_before_it_starts(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'table.csv').write_text('unread')
    needed = {'calibrate': ['--targets', 'table.csv'], 'tune': ['--method', 'pid_af']}
    rc, _, err = run_cli([*name.split(), '--out', 'o', *needed.get(name, []), '--seed', '-1']
                         if '--out' in _parser_of(name)._option_string_actions
                         else [*name.split(), '--seed', '-1'])
    assert 'is not within 0 .. 2147483647' in assert_one_error_line(
        rc, err, f'dualpam {name}', ['--seed'])
    assert sorted(p.name for p in tmp_path.iterdir()) == ['table.csv']


WORKERS = sorted(name for name in cli.SUBCOMMANDS
                 if '--workers' in _parser_of(name)._option_string_actions)


@pytest.mark.parametrize('name', WORKERS)
@pytest.mark.parametrize('workers, why', [('0', '0 is not a positive integer'),
                                          ('-1', '-1 is not a positive integer'),
                                          ('two', "not an integer: 'two'")])
def test_every_command_refuses_a_bad_worker_count_before_it_starts(name, workers, why,
                                                                   tmp_path, monkeypatch):
    """Refused by the parser: nothing printed on stdout (no heading), nothing written."""
    assert WORKERS == ['bench calibrate', 'calibrate', 'tune']
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'table.csv').write_text('unread')
    needed = {'calibrate': ['--targets', 'table.csv', '--out', 'o'],
              'tune': ['--method', 'pid_af', '--out', 'o']}
    rc, stdout, err = run_cli([*name.split(), *needed.get(name, []), '--workers', workers])
    assert why in assert_one_error_line(rc, err, f'dualpam {name}', ['--workers'])
    assert stdout == ''
    assert sorted(p.name for p in tmp_path.iterdir()) == ['table.csv']


@pytest.mark.parametrize('depth', ['0', '-1'])
def test_bench_record_refuses_a_publisher_depth_below_one(depth, tmp_path, monkeypatch):
    """A keep-last depth DDS cannot take was a traceback in the publishers' process."""
    monkeypatch.chdir(tmp_path)
    rc, stdout, err = run_cli(['bench', 'record', '--publisher-depth', depth, '--out', 'o'])
    assert 'is not a positive integer' in assert_one_error_line(
        rc, err, 'dualpam bench record', ['--publisher-depth'])
    assert stdout == '' and list(tmp_path.iterdir()) == []


def test_demo_out_at_an_existing_file_is_refused_untouched(tmp_path, no_simulation):
    target = tmp_path / 'taken'
    target.write_text('keep me')
    rc, _, err = run_cli(['experiment', 'demo', '--out', str(target)])
    assert 'exists and is not a directory' in assert_one_error_line(rc, err, DEMO, [target])
    assert target.read_text() == 'keep me'


def test_demo_interrupted_leaves_no_output(tmp_path, monkeypatch):
    def simulate(*_args, **_kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError('SIGTERM did not interrupt the demo')
    monkeypatch.setattr(demo, 'simulate_jobs', simulate)
    out = tmp_path / 'out'
    rc, stdout, err = run_cli(['experiment', 'demo', '--out', str(out)])
    assert (rc, err) == (143, f'{DEMO}: interrupted by SIGTERM; no output written\n')
    assert stdout == '' and not out.exists()


WITH_OUT = sorted(name for name in cli.SUBCOMMANDS
                  if '--out' in _parser_of(name)._option_string_actions)
#: Options each command needs besides --out (files it would read come later than --out's check).
NEEDED = {'calibrate': ['--targets', str(DATA /
                                        'paper_pid_baseline.csv'), '--method', 'pid'],
          'tune': ['--method', 'pid_af'], 'score': ['bag']}


@pytest.mark.parametrize('name', WITH_OUT)
def test_every_command_refuses_an_out_that_is_a_file_untouched(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'taken').write_text('keep me')
    rc, _, err = run_cli([*name.split(), *NEEDED.get(name, []), '--out', 'taken'])
    assert 'exists and is not a directory' in assert_one_error_line(
        rc, err, f'dualpam {name}', ['--out taken'])
    assert (tmp_path / 'taken').read_text() == 'keep me'
    assert [p.name for p in tmp_path.iterdir()] == ['taken']


@pytest.mark.slow
@pytest.mark.parametrize('name, module, work', [
    ('experiment paper', 'dualpam_sim.experiments.paper', 'run_protocol'),
    ('experiment gain-sweep', 'dualpam_sim.experiments.gain_sweep', 'run_sweep'),
    ('experiment law-bounds', 'dualpam_sim.experiments.law_bounds', 'run_modes'),
    ('characterize', 'dualpam_sim.experiments.characterize', 'run_protocols'),
    ('tune', 'dualpam_sim.tuning.command', 'search'),
], ids=lambda v: v if ' ' in v or v in ('characterize', 'tune') else None)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_command_interrupted_at_its_work_writes_nothing(name, module, work, sig, tmp_path,
                                                           monkeypatch):
    """Ctrl-C or SIGTERM while the command simulates: one line, 130 or 143, and its outputs
    are written only once it is done."""
    def interrupted(*_args, **_kwargs):
        os.kill(os.getpid(), sig)
        raise AssertionError(f'{sig.name} did not interrupt the command')
    def unhandled(signum, _frame):          # a command without its own handling fails here
        raise AssertionError(f'{signal.Signals(signum).name} reached the default handler')

    monkeypatch.setattr(importlib.import_module(module), work, interrupted)
    previous = signal.signal(signal.SIGTERM, unhandled)
    try:
        rc, _, err = run_cli([*name.split(), *NEEDED.get(name, []), '--out',
                              str(tmp_path / 'out')])
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert (rc, err) == (128 + sig, f'dualpam {name}: interrupted by {sig.name}; no output '
                                    'written\n')
    assert not (tmp_path / 'out').exists()


# ------------------------------------------------------------------------------ score

SCORE = 'dualpam score'


def test_score_refuses_a_reference_of_the_wrong_type(tmp_path):
    bag = write_good_bag(tmp_path / 'fp', reference_type='sensor_msgs/msg/FluidPressure')
    out = tmp_path / 'out'
    rc, _, err = run_cli(['score', bag, '--out', str(out)])
    line = assert_one_error_line(rc, err, SCORE, [bag])
    assert line.endswith("topic '/reference' is sensor_msgs/msg/FluidPressure; scoring needs "
                         'sensor_msgs/msg/JointState')
    assert not out.exists()


def test_score_refuses_parameter_events_of_the_wrong_type(tmp_path, good_bag_files):
    bag = str(tmp_path / 'pe')
    with BagWriter(bag) as writer:
        ref = writer.add_topic('/reference', 'sensor_msgs/msg/JointState')
        ang = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        pe = writer.add_topic('/parameter_events', 'std_msgs/msg/Float64')
        writer.write(pe, float64_cdr(1.0), BASE_NS)
        for k in range(10):
            writer.write(ref, joint_state_cdr(BASE_NS + k * T_NS, ['bend'], [0.1]), BASE_NS)
            writer.write(ang, joint_state_cdr(BASE_NS + k * T_NS, ['bend'], [0.1]), BASE_NS)
    rc, _, err = run_cli(['score', bag, '--out', str(tmp_path / 'out')])
    assert "'/parameter_events' is std_msgs/msg/Float64" in assert_one_error_line(
        rc, err, SCORE, [bag])


@pytest.mark.parametrize('value', [1e308, math.inf, math.nan])
def test_score_refuses_non_finite_angles_without_warnings(tmp_path, value):
    """1e308 rad overflows in deg: refused as non-finite, with no numpy warning on stderr."""
    bag = str(tmp_path / 'huge')
    with BagWriter(bag) as writer:
        ref = writer.add_topic('/reference', 'sensor_msgs/msg/JointState')
        ang = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(100):
            stamp = BASE_NS + k * T_NS
            writer.write(ref, joint_state_cdr(stamp, ['bend'], [0.5]), stamp)
            writer.write(ang, joint_state_cdr(stamp, ['bend'], [value]), stamp)
    rc, _, err = run_cli(['score', bag, '--out', str(tmp_path / 'out'), '--window', '0', '1'])
    assert 'non-finite samples inside the scored window' in assert_one_error_line(
        rc, err, SCORE, [bag])


def test_score_out_at_an_existing_file_is_refused_untouched(tmp_path, good_bag_files):
    bag = put_bag(tmp_path, good_bag_files)
    target = tmp_path / 'taken'
    target.write_text('keep me')
    for out in (target, target / 'below'):
        rc, _, err = run_cli(['score', bag, '--out', str(out)])
        assert 'not a directory' in assert_one_error_line(rc, err, SCORE, [out])
    assert target.read_text() == 'keep me'


@pytest.mark.parametrize('options, why', [
    (['--total-periods', '0'], '--total-periods must be an integer >= 1, got 0'),
    (['--skip-periods', '-1'], '--skip-periods must be an integer >= 0, got -1'),
    (['--total-periods', '2'], '--total-periods 2 with --skip-periods 1 leaves no period'),
    (['--period-s', '0'], '--period-s must be > 0 and <= 36000 s, got 0.0'),
    (['--period-s', 'nan'], '--period-s must be > 0 and <= 36000 s, got nan'),
    (['--period-s', '1e9'], '--period-s must be > 0 and <= 36000 s'),
    (['--window', '2', '1'], 'with START_S < END_S (s), got 2.0 1.0'),
    (['--window', '0', 'inf'], 'must be finite'),
    (['--name', '../x'], '--name must be a plain file name stem'),
    (['--reference-topic', ''], '--reference-topic must name a topic'),
])
def test_score_refuses_bad_options(tmp_path, good_bag_files, options, why):
    bag = put_bag(tmp_path, good_bag_files)
    out = tmp_path / 'out'
    rc, _, err = run_cli(['score', bag, '--out', str(out), *options])
    assert why in assert_one_error_line(rc, err, SCORE, [options[0]])
    assert not out.exists() and not (tmp_path / 'x.csv').exists()


def test_score_total_periods_is_used_not_ignored(tmp_path, good_bag_files):
    """3 periods of 0.1 s recorded: --total-periods 3 --skip-periods 0 scores all 150
    samples; the default (the recorded 3 cycles, skip 1) scores the middle 50."""
    bag = put_bag(tmp_path, good_bag_files)
    every = score_cli.score_bags([bag], score_cli.ScoreOptions(total_periods=3, skip_periods=0))
    middle = score_cli.score_bags([bag])
    assert every.runs[0].mask.sum() == 150 and middle.runs[0].mask.sum() == 50
    assert every.description == 'periods 1-3 of 3 x 0.1 s'


def _interrupt_at(monkeypatch, call, signum, how):
    """Send `signum` to this process at the `call`-th message deserialized while scoring.

    `how` is where the signal's exception goes: 'plain' lets it propagate; 'converted' turns it
    into the RuntimeError rclpy's deserialisation raises when interrupted inside (which the
    bag reader reports as an undecodable message); 'swallowed' drops it, as a careless
    library would.
    """
    real = bag_messages.deserialize_message
    calls = []

    def deserialize(data, cls):
        calls.append(1)
        if len(calls) != call:
            return real(data, cls)
        try:
            os.kill(os.getpid(), signum)
            return real(data, cls)
        except KeyboardInterrupt:
            if how == 'plain':
                raise
            if how == 'converted':
                raise RuntimeError('Unable to convert function return value to a Python '
                                   'type!') from None
            return real(data, cls)

    monkeypatch.setattr(bag_messages, 'deserialize_message', deserialize)
    return calls


@pytest.mark.parametrize('signum, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize('how', ['plain', 'converted', 'swallowed'])
@pytest.mark.parametrize('call', [1, 200])
def test_signal_while_scoring_is_reported_as_an_interruption(
        tmp_path, good_bag_files, monkeypatch, signum, code, how, call):
    bag = put_bag(tmp_path, good_bag_files)
    out = tmp_path / 'out'
    calls = _interrupt_at(monkeypatch, call, signum, how)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    rc, stdout, err = run_cli(['score', bag, '--out', str(out), '--no-plots'])
    assert len(calls) >= call
    assert (rc, err) == (code, f'{SCORE}: interrupted by {signum.name}; no output written\n')
    assert stdout == '' and not out.exists()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_signal_while_writing_keeps_an_earlier_run_whole(tmp_path, good_bag_files, monkeypatch):
    """Outputs are all or nothing: a run interrupted after its tables were written leaves the
    earlier run's files as they were, and no staging directory."""
    bag = put_bag(tmp_path, good_bag_files)
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'score.csv').write_text('earlier run')
    (out / 'notes.txt').write_text('not ours')
    before = snapshot(out)
    real = score_cli.write_plots

    def write_plots(scores, out_dir, name='score'):
        assert Path(out_dir, f'{name}.csv').exists()       # the tables are written by now
        os.kill(os.getpid(), signal.SIGINT)
        return real(scores, out_dir, name)

    monkeypatch.setattr(score_cli, 'write_plots', write_plots)
    rc, _, err = run_cli(['score', bag, '--out', str(out)])
    assert rc == 130 and err.endswith('interrupted by SIGINT; no output written\n')
    assert snapshot(out) == before
    monkeypatch.setattr(score_cli, 'write_plots', real)
    rc, _, _ = run_cli(['score', bag, '--out', str(out), '--no-plots'])
    assert rc == 0 and (out / 'notes.txt').read_text() == 'not ours'
    with open(out / 'score.csv', encoding='utf-8') as f:
        assert [row['bag'] for row in csv.DictReader(f)] == [bag, 'mean']
    assert sorted(p.name for p in out.iterdir()) == ['notes.txt', 'score.csv', 'score.md']


# ----------------------------------------------------------------- parameters (pure)

@pytest.mark.parametrize('change, why', [
    ({'center_deg': 90.0, 'amplitude_deg': 90.0}, 'spans 0 .. 180 deg'),
    ({'center_deg': -110.0, 'amplitude_deg': 20.0}, 'spans -130 .. -90 deg'),
    ({'cycles': 100000}, 'lasts 800000 s, longer than 36000 s'),
    ({'kind': 'compound', 'compound_duration_s': 36000.0, 'repeats': 2}, 'lasts 72000 s'),
])
def test_reference_parameters_are_checked_against_the_rig(change, why):
    values = {**defaults(reference_config.SPECS), **change}
    for spec in reference_config.SPECS:
        spec.check(values[spec.name])          # each value is within its own range ...
    with pytest.raises(ValueError, match=why):  # ... the reference they make is not
        reference_config.ReferenceConfig.from_values(values)


def test_reference_at_the_rig_limits_is_accepted():
    values = {**defaults(reference_config.SPECS), 'center_deg': 0.0, 'amplitude_deg': 120.0}
    assert reference_config.ReferenceConfig.from_values(values).generator.bounds == (-120, 120)
    assert (reference_config.ANGLE_MIN_DEG, reference_config.ANGLE_MAX_DEG) == (-120.0, 120.0)


def test_table_csv_of_1e6_deg_is_refused_once_kind_table_is_set(tmp_path):
    table = tmp_path / 'far.csv'
    table.write_text('time_s,angle_deg\n0,10\n10,1e6\n')
    values = {**defaults(reference_config.SPECS), 'table_csv': str(table)}
    reference_config.ReferenceConfig.from_values(values)       # a sinusoid: table unused
    with pytest.raises(ValueError) as info:
        reference_config.ReferenceConfig.from_values({**values, 'kind': 'table'})
    assert str(info.value) == (
        f"table_csv {table}: the reference spans 10 .. 1e+06 deg, outside the rig's angle "
        "range -120 .. 120 deg (the DAQ driver's angle_min_deg, angle_max_deg)")


# --------------------------------------------------------------------- recorder --reindex

def reindex(path):
    """``recorder --reindex PATH`` in-process: (exit code, stdout, stderr)."""
    from dualpam_drivers.nodes.recorder import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        with pytest.raises(SystemExit) as exit_:
            main(['recorder', '--reindex', str(path)])
    return exit_.value.code, out.getvalue(), err.getvalue()


def test_reindex_refuses_what_it_cannot_recover_untouched(tmp_path):
    for name, data, why in (('nomagic', b'not an mcap file', 'bad magic'),
                            ('noheader', MAGIC + b'\x00' * 64, 'no readable MCAP header')):
        path = tmp_path / name
        path.mkdir()
        (path / f'{name}_0.mcap').write_bytes(data)
        before = snapshot(path)
        rc, _, err = reindex(path)
        assert why in assert_one_error_line(rc, err, 'recorder', [path])
        assert snapshot(path) == before


# ------------------------------------------------------------------ player, reference node

def play(capfd, path):
    """``player --ros-args -p bag:=PATH -p delay_s:=0.0`` in-process: (code, stderr); the
    test takes the `node_process_signals` fixture."""
    from dualpam_drivers.nodes.player import main
    capfd.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main(['player', '--ros-args', '-p', f'bag:={path}', '-p', 'delay_s:=0.0'])
    return exit_.value.code, capfd.readouterr().err


def test_player_refuses_a_foreign_type_and_a_garbage_file(tmp_path, capfd,
                                                          node_process_signals):
    foreign = str(tmp_path / 'foreign')
    with BagWriter(foreign) as writer:
        ch = writer.add_topic('/x', 'nopkg/msg/Nothing', definition='float64 data\n',
                              type_description_hash='')
        writer.write(ch, float64_cdr(1.0), BASE_NS)
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(MAGIC + os.urandom(200) + MAGIC)
    for path, why in ((foreign, "message type 'nopkg/msg/Nothing' is not installed"),
                      (garbage, 'not a readable MCAP file'),
                      (tmp_path / 'missing', 'no such bag')):
        rc, err = play(capfd, path)
        assert why in assert_one_error_line(rc, err, 'player', [path])


def test_reference_node_refuses_a_table_of_1e6_deg_at_start(tmp_path, capfd,
                                                            node_process_signals):
    from dualpam_control.nodes.reference import main
    table = tmp_path / 'far.csv'
    table.write_text('time_s,angle_deg\n0,10\n10,1e6\n')
    capfd.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main(['reference', '--ros-args', '-p', 'kind:=table', '-p', f'table_csv:={table}'])
    err = capfd.readouterr().err
    assert "outside the rig's angle range" in assert_one_error_line(
        exit_.value.code, err, 'reference', [table])


# ======================================================================== property tests

NUMBER_TOKENS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10 ** 12, 10 ** 12).map(str),
    st.sampled_from(['', ' ', 'nan', '-inf', '1e400', '1_0', 'abc', '"1"', '0x10', '\x00',
                     '1,5', '1e-400', '-0']),
    st.text(max_size=8))
HEADERS = st.one_of(st.just('time_s,angle_deg'), st.just('\ufefftime_s,angle_deg'),
                    st.just('angle_deg,time_s,extra'), st.just('time,angle'), st.text(max_size=20))


@st.composite
def csv_texts(draw):
    """CSV-like text: a header (often the right one) and rows of hostile number tokens."""
    rows = draw(st.lists(st.lists(NUMBER_TOKENS, min_size=0, max_size=4), max_size=12))
    sep = draw(st.sampled_from([',', ';', '\t', ', ']))
    lines = [draw(HEADERS)] + [sep.join(r) for r in rows]
    return draw(st.sampled_from(['\n', '\r\n', '\r'])).join(lines)


@st.composite
def plausible_tables(draw):
    """Tables with the right header and numeric rows: times possibly unsorted or huge,
    angles possibly far outside the rig's range."""
    n = draw(st.integers(0, 8))
    times = draw(st.lists(st.floats(-1.0, 2e3, allow_nan=False), min_size=n, max_size=n))
    if draw(st.booleans()):
        times = sorted(set(times))
    angles = draw(st.lists(st.floats(-1e7, 1e7, allow_nan=False), min_size=len(times),
                           max_size=len(times)))
    return 'time_s,angle_deg\n' + ''.join(f'{t!r},{a!r}\n' for t, a in zip(times, angles))


CSV_FILES = st.one_of(st.binary(max_size=600), csv_texts().map(lambda s: s.encode('utf-8')),
                      plausible_tables().map(str.encode))


class _Reached(Exception):
    """The demo got past its input checks to the simulation."""


@PROPERTY
@given(content=CSV_FILES)
@example(content=b'time_s,angle_deg\n0,0\n1,0')      # accepted: the shortest play allowed
def test_property_demo_reference_csv(content, monkeypatch):
    with tempfile.TemporaryDirectory() as tmp:
        csv_path, out = Path(tmp, 'ref.csv'), Path(tmp, 'out')
        csv_path.write_bytes(content)

        def simulate(jobs, *_args):                      # as closed_loop.simulate_jobs
            assert not out.exists()                      # nothing made before the work
            raise _Reached(jobs[0].reference.reference)

        monkeypatch.setattr(demo, 'simulate_jobs', simulate)
        try:
            rc, _, err = run_cli(['experiment', 'demo', '--out', str(out), '--repeats', '1',
                                  '--method', 'pid', '--reference-csv', str(csv_path)])
        except _Reached as reached:                      # accepted: it must be a sane table
            table = reached.args[0]
            low, high = table.bounds
            assert -120.0 <= low <= high <= 120.0
            assert demo.MIN_PLAY_S <= table.duration_s <= demo.MAX_PLAY_S
        else:
            assert_one_error_line(rc, err, DEMO, [csv_path])
        assert not out.exists()


@PROPERTY
@given(content=CSV_FILES)
def test_property_reference_node_table_csv(content):
    """The reference node's whole validation of ``kind table`` with a hostile ``table_csv``:
    a generator within the rig's range, or one ValueError line that names the file."""
    with tempfile.TemporaryDirectory() as tmp:
        csv_path = Path(tmp, 'ref.csv')
        csv_path.write_bytes(content)
        values = {**defaults(reference_config.SPECS), 'kind': 'table',
                  'table_csv': str(csv_path)}
        try:
            config = checked_build(reference_config.SPECS,
                                   reference_config.ReferenceConfig.from_values, values)
        except ValueError as exc:
            message = str(exc)
            assert message.startswith(f'table_csv {csv_path}') and '\n' not in message
        else:
            low, high = config.generator.bounds
            assert -120.0 <= low <= high <= 120.0
            assert config.generator.duration_s <= reference_config.MAX_DURATION_S


@st.composite
def damaged(draw, files):
    """A good bag's files with a few bytes replaced, a cut, or bytes spliced in."""
    files = BagFiles(files)
    name = draw(st.sampled_from(sorted(files)))
    data = bytearray(files[name])
    kind = draw(st.sampled_from(['replace', 'cut', 'splice']))
    if kind == 'replace':
        for _ in range(draw(st.integers(1, 4))):
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    elif kind == 'cut':
        del data[draw(st.integers(0, len(data))):]
    else:
        at = draw(st.integers(0, len(data)))
        data[at:at] = draw(st.binary(min_size=1, max_size=40))
    files[name] = bytes(data)
    return files


def random_bag_files():
    """A directory's worth of random files: an .mcap of random bytes (maybe with MCAP magic
    at either end) and maybe a random metadata.yaml."""
    body = st.binary(max_size=400)
    mcap = st.tuples(st.booleans(), body, st.booleans()).map(
        lambda t: (MAGIC if t[0] else b'') + t[1] + (MAGIC if t[2] else b''))
    meta = st.one_of(st.none(), st.text(max_size=200).map(str.encode), st.just(
        b'rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: '
        b'[bag_0.mcap]\n  message_count: 7\n'))
    return st.tuples(mcap, meta).map(lambda t: BagFiles(
        {'bag_0.mcap': t[0], **({'metadata.yaml': t[1]} if t[1] is not None else {})}))


TYPES = ['sensor_msgs/msg/JointState', 'sensor_msgs/msg/FluidPressure', 'std_msgs/msg/Float64']


@st.composite
def hostile_bag_files(draw):
    """Well-formed bags with hostile content: topics missing or of other types, payloads of
    random bytes, empty or odd JointStates (NaN, inf, huge, names without positions), stamps
    repeated or out of order, and reference parameters of any kind in custom_data."""
    values = st.floats(allow_nan=True, allow_infinity=True)
    custom = draw(st.dictionaries(
        st.sampled_from(['/reference.kind', '/reference.period_s', '/reference.cycles',
                         '/reference.center_deg', '/reference.table_csv', 'other']),
        st.one_of(st.sampled_from(['sinusoid', 'compound', 'table', '0.1', '3', '-1']),
                  st.text(max_size=6)), max_size=4))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'bag')
        with BagWriter(path, custom_data=custom) as writer:
            for topic in ('/reference', '/joint_states', '/pam_a/kp'):
                kind = draw(st.sampled_from(['absent', 'garbage', 'unknown'] + TYPES
                                            + TYPES[:1] * 3))
                if kind == 'absent':
                    continue
                if kind == 'unknown':             # a type not installed here
                    ch = writer.add_topic(topic, 'nopkg/msg/Nothing', type_description_hash='',
                                          definition='float64 data\n')
                else:
                    ch = writer.add_topic(topic, TYPES[0] if kind == 'garbage' else kind)
                steps = draw(st.lists(st.integers(-2, 3), max_size=40))
                stamp = BASE_NS
                for step in steps:
                    stamp += step * T_NS
                    if kind in ('garbage', 'unknown'):
                        data = draw(st.binary(max_size=30))
                    elif kind == TYPES[0]:
                        data = joint_state_cdr(stamp, draw(st.lists(st.sampled_from(
                            ['bend', 'kp_amplification']), max_size=2)), draw(
                                st.lists(values, max_size=2)))
                    elif kind == TYPES[1]:
                        data = fluid_pressure_cdr(stamp, draw(values))
                    else:
                        data = float64_cdr(draw(values))
                    writer.write(ch, data, stamp)
        return BagFiles({name: Path(path, name).read_bytes() for name in os.listdir(path)})


def bag_files(good):
    return st.one_of(damaged(good), random_bag_files(), hostile_bag_files())


SCORE_OPTIONS = st.sampled_from([[], ['--period-s', '0.1'], ['--window', '0', '0.05'],
                                 ['--period-s', '0.02', '--total-periods', '3',
                                  '--skip-periods', '0']])


def test_property_score(good_bag_files):
    @PROPERTY
    @given(files=bag_files(good_bag_files), options=SCORE_OPTIONS)
    def check(files, options):
        with tempfile.TemporaryDirectory() as tmp:
            bag, out = put_bag(tmp, files), os.path.join(tmp, 'out')
            rc, stdout, err = run_cli(['score', bag, '--out', out, '--no-plots', *options])
            if rc == 0:                                  # it was a scoreable bag after all
                assert err == '' and sorted(os.listdir(out)) == ['score.csv', 'score.md']
                with open(os.path.join(out, 'score.csv'), encoding='utf-8') as f:
                    assert [row['bag'] for row in csv.DictReader(f)] == [bag, 'mean']
            else:
                assert_one_error_line(rc, err, SCORE, [bag])
                assert not os.path.exists(out) and stdout == ''
    check()


def test_property_reindex(good_bag_files):
    @PROPERTY
    @given(files=bag_files(good_bag_files))
    def check(files):
        with tempfile.TemporaryDirectory() as tmp:
            bag = put_bag(tmp, files)
            before = snapshot(bag)
            rc, stdout, err = reindex(bag)
            if rc == 0:                                  # recovered, or intact: it opens now
                assert err == '' and stdout.startswith(f'{bag}: ')
                with open_bag(bag) as opened:
                    assert sum(1 for _ in opened.messages()) == opened.message_count
                if 'left untouched' in stdout:
                    assert snapshot(bag) == before
                assert not any(n.startswith('.recover_') for n in os.listdir(bag))
            else:
                assert_one_error_line(rc, err, 'recorder', [bag])
                assert snapshot(bag) == before
    check()


@pytest.mark.slow
def test_property_player(good_bag_files, capfd):
    @settings(PROPERTY, max_examples=15)
    @given(files=bag_files(good_bag_files))
    def check(files):
        with tempfile.TemporaryDirectory() as tmp:
            bag = put_bag(tmp, files)
            rc, err = play(capfd, bag)
            if rc != 0:
                assert_one_error_line(rc, err, 'player', [bag])
            else:
                assert 'Traceback' not in err
    check()
