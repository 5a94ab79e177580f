"""`dualpam score`: a recorded run scores as the same data scored in memory.

Bags are written here (`BagWriter`, messages serialized by rosbags: an independent writer);
the scorer reads them back as `RunRecord`s through its Python API (`score_bags`,
`score_to_files`) and its command line (through the `dualpam` dispatcher).
"""
import argparse
import csv
import math
import os
import threading
import time

import numpy as np
import pytest
import rclpy
from numpy.testing import assert_allclose
from rosbags.typesys import Stores, get_typestore

from dualpam_bringup import cli
from dualpam_control.evaluation.metrics import METRIC_FIELDS, central_periods_mask, score
from dualpam_control.tools import score as score_cli
from dualpam_control.tools.score import ScoreOptions
from dualpam_drivers.bags.record_options import RecordOptions
from dualpam_drivers.bags.writer import BagWriter
from dualpam_drivers.nodes.recorder import record
from dualpam_drivers.ros.teardown import destroy_nodes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = 0.002          # sample period, s
PERIOD = 0.4       # reference period, s: 200 samples
BASE_NS = 1_700_000_000_000_000_000


def synthetic_run(offset_deg=0.5, period=PERIOD, cycles=7):
    """Sinusoid reference and an angle whose error is offset + a +-1 deg square wave.

    In the central periods the error is offset+1 for half of each period and offset-1 for the
    other half, so MAE = mean(|offset+1|, |offset-1|), RMSE = sqrt(offset^2 + 1),
    e_max = offset+1, e_min = offset-1, Var = 1.  Outside them it is 50 deg, which a wrong
    window would show.
    """
    n_per = round(period / T)
    k = np.arange(cycles * n_per)
    t = k * T
    theta_d = 30.0 + 20.0 * np.sin(2 * np.pi * t / period)
    e = offset_deg + np.where(k % n_per < n_per // 2, 1.0, -1.0)
    outside = (k < n_per) | (k >= (cycles - 1) * n_per)
    e = np.where(outside, 50.0, e)
    kp_amp = 1.0 + 0.5 * (1 + np.sin(2 * np.pi * t / period))
    return t, theta_d, theta_d - e, kp_amp


def _types(name):
    return TYPESTORE.types[name]


def _joint_state(ns, names, values):
    Header, Time = _types('std_msgs/msg/Header'), _types('builtin_interfaces/msg/Time')
    sec, nsec = divmod(int(ns), 1_000_000_000)
    msg = _types('sensor_msgs/msg/JointState')(
        header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=''), name=list(names),
        position=np.array(values, dtype=float), velocity=np.array([], float),
        effort=np.array([], float))
    return TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def _parameter_event(params):
    P, PV = _types('rcl_interfaces/msg/Parameter'), _types('rcl_interfaces/msg/ParameterValue')
    Time = _types('builtin_interfaces/msg/Time')

    def value(v):
        kw = dict(type=0, bool_value=False, integer_value=0, double_value=0.0, string_value='',
                  byte_array_value=np.array([], np.uint8), bool_array_value=np.array([], bool),
                  integer_array_value=np.array([], np.int64),
                  double_array_value=np.array([], float), string_array_value=[])
        if isinstance(v, str):
            kw.update(type=4, string_value=v)
        elif isinstance(v, int):
            kw.update(type=2, integer_value=v)
        else:
            kw.update(type=3, double_value=float(v))
        return PV(**kw)

    event = _types('rcl_interfaces/msg/ParameterEvent')(
        stamp=Time(sec=0, nanosec=0), node='/reference',
        new_parameters=[P(name=k, value=value(v)) for k, v in params.items()],
        changed_parameters=[], deleted_parameters=[])
    return TYPESTORE.serialize_cdr(event, 'rcl_interfaces/msg/ParameterEvent')


def write_run_bag(path, run, params=None, drop_reference=False, skip=0, hold=0, gain_stride=1):
    """A bag of `run`; `skip` drops the first samples (a late recording), `hold` prepends
    samples holding the start value (a reference waiting for ~/start); the gain is written
    for every `gain_stride`-th sample only."""
    t, theta_d, theta, kp_amp = (np.asarray(a)[skip:] for a in run)
    if hold:
        t = np.concatenate([t[0] + (np.arange(hold) - hold) * T, t])
        theta_d, theta, kp_amp = (np.concatenate([np.full(hold, a[0]), a])
                                  for a in (theta_d, theta, kp_amp))
    with BagWriter(path) as writer:
        if params is not None:
            pe = writer.add_topic('/parameter_events', 'rcl_interfaces/msg/ParameterEvent')
            writer.write(pe, _parameter_event(params), BASE_NS - 10_000_000)
        ref = writer.add_topic('/reference', 'sensor_msgs/msg/JointState')
        ang = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        kp = writer.add_topic('/pam_a/kp', 'sensor_msgs/msg/JointState')
        for k in range(len(t)):
            stamp = BASE_NS + round(t[k] * 1e9)
            writer.write(ang, _joint_state(stamp, ['bend'], [math.radians(theta[k])]), stamp)
            if not drop_reference:
                writer.write(ref, _joint_state(stamp, ['bend'], [math.radians(theta_d[k])]),
                             stamp + 100_000)
            if k % gain_stride == 0:
                writer.write(kp, _joint_state(stamp, ['kp_pa_per_rad', 'kp_amplification'],
                                              [4583.66 * kp_amp[k], kp_amp[k]]), stamp + 200_000)
    return path


def in_memory(run, period=PERIOD):
    t, theta_d, theta, _ = run
    return score(theta_d, theta, central_periods_mask(t, period))


def assert_same_metrics(a, b):
    """Equal up to the rad <-> deg round trip of the wire (a few ulp)."""
    assert_allclose([a.as_dict()[f] for f in METRIC_FIELDS],
                    [b.as_dict()[f] for f in METRIC_FIELDS], rtol=1e-12, atol=1e-12)


def test_bag_score_equals_in_memory_score_and_hand_values(tmp_path):
    run = synthetic_run(offset_deg=0.5)
    bag = write_run_bag(str(tmp_path / 'run'), run)
    scores = score_cli.score_bags([bag], ScoreOptions(period_s=PERIOD))
    runs = scores.runs
    got = runs[0].metrics.as_dict()
    assert_same_metrics(runs[0].metrics, in_memory(run))
    # Hand-computed: error 1.5 or -0.5 deg, half of the samples each.
    assert_allclose([got[f] for f in METRIC_FIELDS],
                    [1.0, math.sqrt(1.25), 1.5, -0.5, 1.0], rtol=1e-9)
    assert runs[0].mask.sum() == 5 * 200
    assert runs[0].kp_amplification_max == pytest.approx(2.0, abs=1e-3)
    assert scores.description == 'periods 2-6 of 7 x 0.4 s'
    assert scores.mean == pytest.approx({**got, 'kp_amplification_max': 2.0}, abs=1e-3)
    # the record: the bag's samples, rad -> deg, stamps from the bag, time from the first sample
    rec = runs[0].record
    assert rec.source == bag and rec.time_origin == 'the first reference sample'
    assert_allclose(rec.theta_d_deg, run[1], rtol=1e-12)
    assert_allclose(rec.t_s, run[0], atol=1e-12)
    np.testing.assert_array_equal(rec.stamp_ns, BASE_NS + np.round(run[0] * 1e9).astype(np.int64))


def test_period_from_recorded_parameter_events(tmp_path):
    run = synthetic_run()
    bag = write_run_bag(str(tmp_path / 'run'), run,
                        params={'kind': 'sinusoid', 'period_s': PERIOD, 'cycles': 7})
    scores = score_cli.score_bags([bag])
    assert scores.description == 'periods 2-6 of 7 x 0.4 s'
    assert_same_metrics(scores.runs[0].metrics, in_memory(run))
    reference = scores.runs[0].record.reference
    assert (reference.period_s, reference.periods) == (PERIOD, 7)
    assert reference.description == 'sinusoid 20 deg, 0.4 s about 30 deg, 7 cycles'


def test_gain_is_paired_by_stamp_and_missing_samples_are_nan(tmp_path):
    run = synthetic_run()
    bag = write_run_bag(str(tmp_path / 'run'), run, gain_stride=2)
    (scored,) = score_cli.score_bags([bag], ScoreOptions(period_s=PERIOD)).runs
    kp = scored.record.kp_amplification
    assert np.all(np.isnan(kp[1::2]))
    assert_allclose(kp[::2], run[3][::2], rtol=1e-12)
    assert scored.kp_amplification_max == pytest.approx(2.0, abs=1e-3)   # k = 50: even
    no_gain = score_cli.score_bags([bag], ScoreOptions(period_s=PERIOD, gain_topic='')).runs[0]
    assert no_gain.record.kp_amplification is None and math.isnan(no_gain.kp_amplification_max)


SINUSOID = {'kind': 'sinusoid', 'period_s': PERIOD, 'cycles': 7}


@pytest.mark.parametrize('skip, hold', [(23, 0), (0, 40)])
def test_late_recording_or_held_start_is_aligned(tmp_path, skip, hold):
    """The recorded parameters rebuild the reference; its start is found from the samples."""
    run = synthetic_run()
    bag = write_run_bag(str(tmp_path / 'run'), run, params=SINUSOID, skip=skip, hold=hold)
    runs = score_cli.score_bags([bag]).runs
    series = runs[0].record
    assert series.t_s[hold] == pytest.approx(run[0][skip], abs=1e-9)
    assert_same_metrics(runs[0].metrics, in_memory(run))
    if skip:
        assert series.time_origin == f'the reference start ({skip * T:.4f} s before the bag)'
    else:
        assert series.time_origin == 'the reference start'


def test_reference_not_matching_its_parameters_is_refused(tmp_path, capsys):
    bag = write_run_bag(str(tmp_path / 'run'), synthetic_run(period=0.5),
                        params=SINUSOID | {'amplitude_deg': 10.0})
    assert 'does not follow its recorded parameters' in _one_error_line(
        capsys, ['score', bag, '--out', str(tmp_path / 'out')])


@pytest.mark.slow
def test_repeats_give_mean_table_and_plots(tmp_path, capsys):
    offsets = (0.0, 0.5, 2.0)
    bags = [write_run_bag(str(tmp_path / f'run{i}'), synthetic_run(offset_deg=o))
            for i, o in enumerate(offsets)]
    out = tmp_path / 'out'
    args = _parse(['score', *bags, '--out', str(out), '--period-s', str(PERIOD)])
    assert score_cli.run(args) == 0
    with open(out / 'score.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert [r['bag'] for r in rows] == [*bags, 'mean']
    per_run_rmse = [math.sqrt(o ** 2 + 1) for o in offsets]
    assert [float(r['rmse_deg']) for r in rows[:3]] == pytest.approx(per_run_rmse, rel=1e-5)
    assert float(rows[3]['rmse_deg']) == pytest.approx(np.mean(per_run_rmse), rel=1e-5)
    assert float(rows[3]['e_max_deg']) == pytest.approx(np.mean([o + 1 for o in offsets]))
    table = (out / 'score.md').read_text()
    assert '| mean |' in table and 'MAE (deg)' in table
    for png in ('score_tracking.png', 'score_error.png', 'score_gain.png'):
        assert (out / png).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'scored 3 run(s)' in capsys.readouterr().out


def test_python_api_writes_tables_without_plots(tmp_path):
    bag = write_run_bag(str(tmp_path / 'run'), synthetic_run(offset_deg=0.5))
    out = tmp_path / 'api'
    scores = score_cli.score_to_files([bag], str(out), name='x', plots=False,
                                      options=ScoreOptions(period_s=PERIOD))
    assert scores.outputs == (str(out / 'x.csv'), str(out / 'x.md'))
    assert sorted(p.name for p in out.iterdir()) == ['x.csv', 'x.md']
    assert scores.summary().splitlines() == [
        'scored 1 run(s), periods 2-6 of 7 x 0.4 s: MAE 1 deg, RMSE 1.12 deg, e_max 1.5 deg, '
        'e_min -0.5 deg, Var 1 deg^2', f'  {out / "x.csv"}', f'  {out / "x.md"}']


def _parse(argv):
    parser = argparse.ArgumentParser()
    score_cli.add_arguments(parser)
    return parser.parse_args(argv[1:])


def _one_error_line(capsys, argv):
    """`dualpam score ...` through the dispatcher: exit code 2 and one line on stderr."""
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('dualpam score: error: '), captured.err
    assert 'Traceback' not in captured.err
    return lines[0]


def test_bad_bags_give_one_error_line(tmp_path, capsys):
    out = str(tmp_path / 'out')
    good = write_run_bag(str(tmp_path / 'good'), synthetic_run())
    # truncated
    truncated = str(tmp_path / 'cut')
    write_run_bag(truncated, synthetic_run())
    mcap_path = os.path.join(truncated, 'cut_0.mcap')
    os.truncate(mcap_path, os.path.getsize(mcap_path) - 100)
    assert 'truncated' in _one_error_line(capsys, ['score', truncated, '--out', out,
                                                   '--period-s', '0.4'])
    # garbage in place of the MCAP file
    garbage = tmp_path / 'garbage'
    garbage.mkdir()
    (garbage / 'garbage_0.mcap').write_bytes(b'\x89MCAP0\r\n' + os.urandom(500) + b'\x89MCAP0\r\n')
    assert 'not a readable MCAP' in _one_error_line(capsys, ['score', str(garbage), '--out', out])
    # a foreign (sqlite3) bag
    foreign = tmp_path / 'foreign'
    foreign.mkdir()
    (foreign / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n'
        '  relative_file_paths: [foreign_0.db3]\n')
    assert "storage 'sqlite3'" in _one_error_line(capsys, ['score', str(foreign), '--out', out])
    # an MCAP that is not a bag of this graph
    other = write_run_bag(str(tmp_path / 'noref'), synthetic_run(), drop_reference=True)
    assert "no message on '/reference'" in _one_error_line(
        capsys, ['score', other, '--out', out, '--period-s', '0.4'])
    # no period known
    assert 'no reference period' in _one_error_line(capsys, ['score', good, '--out', out])
    # a run shorter than the periods asked for
    assert 'shorter than' in _one_error_line(
        capsys, ['score', good, '--out', out, '--period-s', '0.5'])
    assert not os.path.exists(os.path.join(out, 'score.csv'))


def test_live_recorded_run_scores_as_in_memory(tmp_path):
    """Publish a run through DDS, record it with the recorder, score the bag.

    A stand-in '/reference' node declares the reference parameters; the recorder copies them
    into the bag, and the scorer finds the period there (no --period-s).
    """
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    period = 0.2
    run = synthetic_run(offset_deg=-0.3, period=period)
    t, theta_d, theta, kp_amp = run
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('score_pub', context=ctx)
    reference = rclpy.create_node('reference', context=ctx)
    reference.declare_parameter('kind', 'sinusoid')
    reference.declare_parameter('period_s', period)
    reference.declare_parameter('cycles', 7)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(reference)
    spinner = threading.Thread(target=executor.spin)
    spinner.start()
    topics = ('/reference', '/joint_states', '/pam_a/kp')
    pubs = {name: node.create_publisher(JointState, f'/score_live{name}', 10) for name in topics}
    done = threading.Event()

    def msg(stamp, names, values):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        m.name, m.position = list(names), [float(v) for v in values]
        return m

    def publish():
        deadline = time.monotonic() + 10
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            assert time.monotonic() < deadline
            time.sleep(0.02)
        for k in range(len(t)):
            stamp = BASE_NS + round(t[k] * 1e9)
            pubs['/joint_states'].publish(msg(stamp, ['bend'], [math.radians(theta[k])]))
            pubs['/reference'].publish(msg(stamp, ['bend'], [math.radians(theta_d[k])]))
            pubs['/pam_a/kp'].publish(msg(stamp, ['kp_pa_per_rad', 'kp_amplification'],
                                          [1.0, kp_amp[k]]))
            time.sleep(0.0005)
        time.sleep(0.3)
        done.set()

    thread = threading.Thread(target=publish)
    thread.start()
    try:
        bag = record(RecordOptions(output=str(tmp_path / 'live'), regex='^/score_live/',
                                   discovery_period_s=0.05, duration_s=30.0),
                     context=ctx, should_stop=done.is_set)
    finally:
        thread.join()
        executor.shutdown()
        spinner.join()
        destroy_nodes([reference, node])
        rclpy.try_shutdown(context=ctx)
    scores = score_cli.score_bags([bag], ScoreOptions(reference_topic='/score_live/reference',
                                                      angle_topic='/score_live/joint_states',
                                                      gain_topic='/score_live/pam_a/kp'))
    runs = scores.runs
    assert scores.description == 'periods 2-6 of 7 x 0.2 s'
    params = runs[0].record.reference.params
    assert {k: params[k] for k in ('kind', 'period_s', 'cycles', 'use_sim_time')} == {
        'kind': 'sinusoid', 'period_s': period, 'cycles': 7, 'use_sim_time': False}
    assert len(runs[0].record.t_s) == len(t)
    assert_same_metrics(runs[0].metrics, in_memory(run, period))
    assert_allclose(runs[0].record.kp_amplification, kp_amp)
