"""`dualpam calibrate` on metric tables: bad input, the residuals, and a fit end to end."""
import csv
from dataclasses import replace

import numpy as np
import pytest
import yaml

from dualpam_bringup import cli
from dualpam_control.core.compensator import Method
from dualpam_drivers.bags.writer import BagWriter
from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.residuals import TableProblem
from dualpam_sim.calibration.targets import TargetRow, ratio_pairs, read_target_files
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import load_plant_params

COLUMNS = ('amplitude_deg', 'period_s', 'mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg')


def write_table(path, rows, columns=COLUMNS):
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows(rows)
    return path


def fails(argv, capsys):
    """Run dualpam with argv; return its one stderr line (asserting exit 2 and no output)."""
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('dualpam calibrate: error: '), err
    return err[0]


def test_bad_input_fails_with_one_line_and_exit_2(tmp_path, capsys):
    good = write_table(tmp_path / 'good.csv', [(20, 2, 9.1, 12, 24, -22)])
    out = ['--out', str(tmp_path / 'out')]
    short = write_table(tmp_path / 'short.csv', [(20, 2, 9.1, 12)], COLUMNS[:4])
    assert 'missing column(s) e_max_deg, e_min_deg' in fails(
        ['calibrate', '--targets', str(short), '--method', 'pid', *out], capsys)
    assert 'no method column' in fails(['calibrate', '--targets', str(good), *out], capsys)
    assert "no fit parameter 'stiffness'" in fails(
        ['calibrate', '--targets', str(good), '--method', 'pid', '--params', 'stiffness', *out],
        capsys)
    assert 'outside its bounds' in fails(
        ['calibrate', '--targets', str(good), '--method', 'pid', '--params',
         'plate_stiffness_nm_per_rad', '--bounds', 'plate_stiffness_nm_per_rad=3:4', *out],
        capsys)
    assert 'NAME=LOWER:UPPER' in fails(
        ['calibrate', '--targets', str(good), '--method', 'pid', '--bounds', 'x=1', *out], capsys)
    assert '--ratio-weight must be >= 0, got -1' in fails(
        ['calibrate', '--targets', str(good), '--method', 'pid', '--ratio-weight', '-1', *out],
        capsys)
    bad_number = tmp_path / 'nan.csv'
    bad_number.write_text(','.join(COLUMNS) + '\n20,2,abc,12,24,-22\n')
    assert 'nan.csv:2: malformed number' in fails(
        ['calibrate', '--targets', str(bad_number), '--method', 'pid', *out], capsys)
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    assert 'no /pam_a/valve_command, /pam_b/valve_command' in fails(
        ['calibrate', '--bags', str(bag), *out], capsys)
    assert not (tmp_path / 'out').exists()                     # nothing written


def test_method_comes_from_a_column_or_the_option(tmp_path):
    with_column = tmp_path / 'a.csv'
    with_column.write_text(','.join(('method',) + COLUMNS) + '\npid_ff,20,8,1,1.5,4.1,-5\n')
    plain = write_table(tmp_path / 'b.csv', [(20, 8, 1.9, 2.3, 5.6, -6.6)])
    rows = read_target_files([plain], ['pid']) + read_target_files([with_column])
    assert [r.method for r in rows] == [Method.PID, Method.PID_FF]
    assert rows[0].metrics == {'mae_deg': 1.9, 'rmse_deg': 2.3, 'e_max_deg': 5.6,
                               'e_min_deg': -6.6}


def test_residuals_are_relative_errors_over_the_bands():
    """At the targets the twin itself produced, the residuals vanish; a 10 % higher target of
    MAE reads (1/1.1 - 1)/0.25 on that metric."""
    rows = parameters.parse_names(['plate_stiffness_nm_per_rad'])
    probe = TableProblem((TargetRow('t', 20.0, 2.0, Method.PID, dict.fromkeys(
        ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg'), 1.0)),), rows, PlantParams(), 1)
    start = parameters.values_of(PlantParams(), rows)
    means = probe.means(start)[0]
    target = TargetRow('t', 20.0, 2.0, Method.PID, {**{m: means[m] for m in (
        'rmse_deg', 'e_max_deg', 'e_min_deg')}, 'mae_deg': 1.1 * means['mae_deg']})
    problem = replace(probe, targets=(target,))
    r = problem.residuals_of([means])
    assert r == pytest.approx([(1 / 1.1 - 1) / 0.25, 0.0, 0.0, 0.0])
    assert problem.labels() == [f'pid 20deg/2s {m}' for m in
                                ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg')]


def test_the_af_ff_ratio_is_compared_for_every_reference_both_methods_name():
    """Targets 20 deg / 8 s under PID+FF (RMSE 1.5) and PID+AF (0.97), and PID+AF alone at
    10 deg / 8 s: one ratio residual, (0.6 / 1.2 - 0.97 / 1.5) / 0.1 = -1.4667 for a twin
    with RMSE 1.2 and 0.6 deg; labelled after the row metrics."""
    metrics = dict.fromkeys(('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg'), 1.0)
    targets = (TargetRow('ff', 20.0, 8.0, Method.PID_FF, {**metrics, 'rmse_deg': 1.5}),
               TargetRow('af', 10.0, 8.0, Method.PID_AF, metrics),
               TargetRow('af', 20.0, 8.0, Method.PID_AF, {**metrics, 'rmse_deg': 0.97}))
    assert ratio_pairs(targets) == [(0, 2)]
    problem = TableProblem(targets, parameters.parse_names(['plate_stiffness_nm_per_rad']),
                           PlantParams(), 1)
    means = [{**metrics, 'rmse_deg': 1.2}, metrics, {**metrics, 'rmse_deg': 0.6}]
    r = problem.residuals_of(means)
    assert len(r) == 3 * 4 + 1
    assert r[-1] == pytest.approx((0.6 / 1.2 - 0.97 / 1.5) / 0.1)
    assert r[1] == pytest.approx((1.2 / 1.5 - 1) / 0.25)
    assert problem.labels()[-1] == 'pid_af/pid_ff 20deg/8s rmse'
    # --ratio-weight scales it, and 0 leaves it out (residuals and labels)
    doubled = replace(problem, ratio_weight=2.0).residuals_of(means)
    assert doubled[-1] == pytest.approx(2 * r[-1]) and list(doubled[:-1]) == list(r[:-1])
    off = replace(problem, ratio_weight=0.0)
    assert len(off.residuals_of(means)) == 12 and len(off.labels()) == 12


def test_a_table_fit_recovers_the_stiffness_that_made_the_table(tmp_path, capsys):
    """Targets made by a twin with a 12 % stiffer plate: the fit of that one parameter finds it
    within 3 %, and the outputs are written and load back."""
    stiffness = 1.12 * PlantParams().plate_stiffness_nm_per_rad
    truth = replace(PlantParams(), plate_stiffness_nm_per_rad=stiffness)
    rows = parameters.parse_names(['plate_stiffness_nm_per_rad'])
    probe = TableProblem((TargetRow('t', 20.0, 2.0, Method.PID, {}),), rows, truth, 1)
    m = probe.means(parameters.values_of(truth, rows))[0]
    table = write_table(tmp_path / 'truth.csv', [(20, 2, m['mae_deg'], m['rmse_deg'],
                                                  m['e_max_deg'], m['e_min_deg'])])
    out = tmp_path / 'fit'
    assert cli.main(['calibrate', '--targets', str(table), '--method', 'pid', '--params',
                     'plate_stiffness_nm_per_rad', '--repeats', '1', '--lsq-steps', '4',
                     '--workers', '1', '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'least squares evaluation' in printed and 'cost' in printed
    fitted = load_plant_params(out / 'plant.yaml')
    assert fitted.plate_stiffness_nm_per_rad == pytest.approx(
        truth.plate_stiffness_nm_per_rad, rel=0.03)
    assert replace(fitted, plate_stiffness_nm_per_rad=1.0) == replace(
        PlantParams(), plate_stiffness_nm_per_rad=1.0)          # nothing else changed
    header = (out / 'plant.yaml').read_text().splitlines()[1]
    assert header.startswith('#') and 'dualpam calibrate --targets' in header
    with open(out / 'residuals.csv', newline='') as f:
        res = list(csv.DictReader(f))
    assert len(res) == 4 and max(abs(float(r['after'])) for r in res) < 0.2
    with open(out / 'convergence.csv', newline='') as f:
        conv = list(csv.DictReader(f))
    assert conv[0]['stage'] == 'start'
    best = np.array([float(r['best_cost']) for r in conv])
    assert np.all(np.diff(best) <= 0)                          # best so far never rises
    assert (out / 'convergence.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'target, before, after' in (out / 'before_after.md').read_text()
    with open(out / 'parameters.csv', newline='') as f:
        (p,) = list(csv.DictReader(f))
    assert p['name'] == 'plate_stiffness_nm_per_rad' and p['unit'] == 'N m/rad'
    assert yaml.safe_load((out / 'plant.yaml').read_text())['plant_params']['substeps'] == 1
