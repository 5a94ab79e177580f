"""`dualpam calibrate --bags`: runs recorded on a twin with known, perturbed parameters are
replayed into the default twin, and the fit recovers the parameters.

The bags are written here by an independent writer (rosbags' CDR serializer into
`BagWriter`): the topics and types the recorder records on the graph (`/joint_states`,
`/pam_{a,b}/valve_command`, `/pam_{a,b}/pressure`). The "recorded" runs are closed-loop runs
(PID+FF and PID, short sinusoids) of the perturbed twin, sensor noise included.
Tolerances: plate stiffness within 3 %, exhaust conductance ratio within 5 %, threshold pressure
within 5 %.
"""
import csv
from dataclasses import replace

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from dualpam_bringup import cli
from dualpam_control.core.references import Sinusoid
from dualpam_drivers import units
from dualpam_drivers.bags.writer import BagWriter
from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.bag_runs import read_recorded_run
from dualpam_sim.calibration.gain_limit import GainLimitTerm
from dualpam_sim.calibration.residuals import BagProblem
from dualpam_sim.calibration.trends_term import TrendsTerm
from dualpam_sim.experiments.closed_loop import Job, simulate_jobs
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import load_plant_params

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
BASE_NS = 1_700_000_000_000_000_000
NAMES = ['plate_stiffness_nm_per_rad', 'exhaust_conductance_ratio', 'threshold_pressure_pa']
DEFAULT = PlantParams()
TRUTH = replace(DEFAULT, plate_stiffness_nm_per_rad=1.1 * DEFAULT.plate_stiffness_nm_per_rad,
                exhaust_conductance_ratio=0.8 * DEFAULT.exhaust_conductance_ratio,
                threshold_pressure_pa=0.85 * DEFAULT.threshold_pressure_pa,
                stiffness_variation=0.0, friction_variation=0.0)
TOLERANCE = (0.03, 0.05, 0.05)


def _header(ns):
    Header, Time = (TYPESTORE.types['std_msgs/msg/Header'],
                    TYPESTORE.types['builtin_interfaces/msg/Time'])
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id='')


def _joint_state(ns, name, value):
    msg = TYPESTORE.types['sensor_msgs/msg/JointState'](
        header=_header(ns), name=[name], position=np.array([value], dtype=float),
        velocity=np.array([], float), effort=np.array([], float))
    return TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def _pressure(ns, pa):
    msg = TYPESTORE.types['sensor_msgs/msg/FluidPressure'](
        header=_header(ns), fluid_pressure=float(pa), variance=0.0)
    return TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/FluidPressure')


def write_bag(path, record):
    """A bag of one run as the graph's recorder would hold it (SI on the wire)."""
    with BagWriter(path) as writer:
        angle = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        valves = [writer.add_topic(f'/pam_{s}/valve_command', 'sensor_msgs/msg/JointState')
                  for s in 'ab']
        pressures = [writer.add_topic(f'/pam_{s}/pressure', 'sensor_msgs/msg/FluidPressure')
                     for s in 'ab']
        for k, t in enumerate(record.t_s):
            ns = BASE_NS + int(round(t * 1e9))
            writer.write(angle, _joint_state(ns, 'bend', units.deg_to_rad(record.theta_deg[k])), ns)
            for i, side in enumerate('ab'):
                writer.write(valves[i], _joint_state(ns, f'valve_{side}', record.valve_v[k, i]), ns)
                writer.write(pressures[i], _pressure(
                    ns, units.kpa_gauge_to_pa_abs(record.p_kpa[k, i], DEFAULT.p_atm_pa)), ns)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    jobs = [Job(Sinusoid(30.0, 20.0, 2.0, 1), 'pid_ff', 0),
            Job(Sinusoid(30.0, 15.0, 2.0, 1), 'pid', 1)]
    records = simulate_jobs(jobs, seed=3, plant_params=TRUTH)
    paths = []
    for i, record in enumerate(records):
        path = tmp_path_factory.mktemp('bags') / f'run{i}'
        write_bag(path, record)
        paths.append(path)
    return paths, records


def test_a_bag_reads_back_as_the_run_on_its_sample_grid(bags):
    paths, records = bags
    run = read_recorded_run(paths[0])
    record = records[0]
    assert run.n_samples == record.t_s.size
    np.testing.assert_allclose(run.valve_v, record.valve_v, atol=1e-12)
    np.testing.assert_allclose(run.angle_deg, record.theta_deg, atol=1e-9)
    np.testing.assert_allclose(run.p_kpa, record.p_kpa, atol=1e-9)


def test_the_replay_at_the_true_parameters_follows_the_recording(bags):
    runs = tuple(read_recorded_run(p) for p in bags[0])
    rows = parameters.parse_names(NAMES)
    truth = BagProblem(runs, rows, TRUTH)
    default = BagProblem(runs, rows, DEFAULT)
    at_truth = truth.rms(parameters.values_of(TRUTH, rows))
    at_default = default.rms(parameters.values_of(DEFAULT, rows))
    for (angle, p), (angle_d, p_d) in zip(at_truth, at_default):
        assert angle < 0.5 and p < 2.0                           # noise, sensor phase only
        assert angle_d > 2 * angle or p_d > 2 * p


def test_calibrate_from_bags_recovers_the_parameters(bags, tmp_path, capsys):
    out = tmp_path / 'fit'
    argv = ['calibrate', '--bags', *map(str, bags[0]), '--params', *NAMES, '--lsq-steps', '6',
            '--workers', '1', '--stride', '10', '--out', str(out)]
    assert cli.main(argv) == 0
    fitted = load_plant_params(out / 'plant.yaml')
    for name, tol in zip(NAMES, TOLERANCE):
        assert getattr(fitted, name) == pytest.approx(getattr(TRUTH, name), rel=tol), name
    text = (out / 'before_after.md').read_text()
    assert str(bags[0][0]) in text and 'angle RMS' in text
    assert 'least squares' in capsys.readouterr().out


def test_a_bag_fit_appends_the_gain_limit_and_the_trends(bags, tmp_path, fixed_gain_limit,
                                                        fixed_trends):
    """``--gain-limit --trends`` on bags: the start alone is evaluated (no fit steps); the
    residuals are the replay's, then the gain limit's four and the trends' eight, labelled, and
    the replay's are those of a plain BagProblem. (The terms are the fixtures' fixed ones.)"""
    out = tmp_path / 'fit'
    argv = ['calibrate', '--bags', str(bags[0][0]), '--params', NAMES[0], '--cma-evals', '0',
            '--lsq-steps', '0', '--workers', '1', '--stride', '10', '--gain-limit', '--trends',
            '--out', str(out)]
    assert cli.main(argv) == 0
    with open(out / 'residuals.csv', newline='') as f:
        res = list(csv.DictReader(f))
    run = read_recorded_run(bags[0][0], DEFAULT.sample_period_s, DEFAULT.p_atm_pa)
    rows = parameters.parse_names(NAMES[:1])
    replay = BagProblem((run,), rows, DEFAULT, stride=10).residuals(
        parameters.values_of(DEFAULT, rows))
    extra = len(GainLimitTerm.labels()) + len(fixed_trends.RESIDUALS)
    assert [r['residual'] for r in res[-extra:]] == GainLimitTerm.labels() + TrendsTerm.labels()
    assert [float(r['before']) for r in res[-extra:]] == list(fixed_gain_limit.RESIDUALS
                                                              + fixed_trends.RESIDUALS)
    assert [float(r['before']) for r in res[:-extra]] == pytest.approx(replay, rel=1e-5,
                                                                       abs=1e-6)
    assert '| gain limit 20deg/8s ringing |' in (out / 'before_after.md').read_text()
