"""`dualpam calibrate --gain-limit`: the gain sweep's shape as residuals of a fit."""
import math
import pickle
from dataclasses import replace

import pytest

from dualpam_sim.calibration.gain_limit import GainLimitTerm, shape_residuals
from dualpam_sim.experiments import gain_sweep
from dualpam_sim.experiments.closed_loop import ControllerSettings
from dualpam_sim.physics.params import PlantParams


def row(period, factor, rmse, hold, repeat=0):
    return gain_sweep.SweepRow(20.0, period, factor, 0.08 * factor, repeat, rmse, rmse, 0.0,
                               0.0, 0.0, hold)


def test_residuals_by_hand():
    """2 s: k = 6 settles to a quarter of the 0.3 deg threshold: two units (where the RMSE is
    lowest, k = 3 here, is not fitted). 8 s: the two repeats of k = 6 hold an std of 0.1 and
    0.5 deg, whose mean is the threshold: zero."""
    rmse_2 = {0.5: 10.0, 1.0: 6.0, 1.5: 5.0, 2.0: 4.4, 3.0: 4.0, 4.0: 4.4, 6.0: 40.0}
    rmse_8 = {0.5: 4.0, 1.0: 2.0, 1.5: 1.5, 2.0: 1.2, 3.0: 1.3, 4.0: 1.6, 6.0: 40.0}
    rows = [row(2.0, k, v, 0.075 if k == 6.0 else 0.05) for k, v in rmse_2.items()]
    for repeat, hold in enumerate((0.1, 0.5)):
        rows += [row(8.0, k, v, hold if k == 6.0 else 0.05, repeat) for k, v in rmse_8.items()]
    assert shape_residuals(rows) == pytest.approx([2.0, 0.0])
    assert GainLimitTerm.labels() == ['gain limit 20deg/2s ringing', 'gain limit 20deg/8s ringing']


def test_the_residuals_read_the_sweeps_own_verdicts():
    """On the shipped twin (3 periods per run, to keep it short): each residual is zero
    exactly when k = 6 rings. With the base gain a third of the paper's, k = 6 is twice the
    paper's gain: the loop settles, so both references' residuals rise."""
    term = GainLimitTerm(cycles=3)
    residuals = term.residuals(PlantParams())
    rows = gain_sweep.sweep_rows(gain_sweep.run_sweep(cycles=3))
    for i, (_, period) in enumerate(gain_sweep.REFERENCES):
        runs = {r.factor: r for r in rows if r.period_s == period}
        assert (residuals[i] == 0.0) == runs[6.0].rings
        expected = math.log(gain_sweep.RING_THRESHOLD_DEG / runs[6.0].hold_std_deg) / math.log(2)
        assert residuals[i] == pytest.approx(max(0.0, expected))
    base = ControllerSettings()
    low = replace(base, outer=replace(base.outer, kp0_kpa_per_deg=base.outer.kp0_kpa_per_deg / 3))
    slack = GainLimitTerm(cycles=3, settings=low).residuals(PlantParams())
    assert min(slack) > 0.5, slack


def test_a_table_problem_appends_the_residuals_and_their_labels(fixed_gain_limit,
                                                               one_row_problem):
    problem, plain, start = one_row_problem(gain_limit=fixed_gain_limit())
    assert list(problem.residuals(start)) == pytest.approx(
        list(plain.residuals(start)) + list(fixed_gain_limit.RESIDUALS))
    assert problem.labels() == plain.labels() + GainLimitTerm.labels()
    sent = replace(problem, gain_limit=GainLimitTerm(cycles=3))   # to worker processes
    assert pickle.loads(pickle.dumps(sent)) == sent


def test_the_command_reports_the_gain_limit(capsys, fixed_gain_limit, calibrate_start):
    """With no fit steps the command evaluates the start only: the two residuals are in
    residuals.csv and before_after.md, and the header's command repeats the option."""
    out, res = calibrate_start('--gain-limit')
    assert len(res) == 6
    assert [res[label] for label in GainLimitTerm.labels()] == list(fixed_gain_limit.RESIDUALS)
    assert '| gain limit 20deg/2s ringing |' in (out / 'before_after.md').read_text()
    assert '--gain-limit' in (out / 'plant.yaml').read_text().splitlines()[1]
    assert 'gain limit 20deg/8s ringing' in capsys.readouterr().out
