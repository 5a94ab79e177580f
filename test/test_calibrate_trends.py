"""`dualpam calibrate --trends`: the hysteresis trends of paper Sec. II-B as residuals of a fit."""
import pickle
from dataclasses import replace

import pytest

from dualpam_control.core.compensator import Method
from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.problems import TableProblem
from dualpam_sim.calibration.targets import TargetRow
from dualpam_sim.calibration.trends_term import SCALES, TrendsTerm
from dualpam_sim.experiments.hysteresis_trends import TREND_NAMES
from dualpam_sim.physics.params import PlantParams


def test_residuals_by_hand(fixed_trends):
    """A held trend adds nothing; (a)'s top zones 5 kPa short are half a unit (10 kPa), the
    branches 0.5 deg apart beyond the degree two units (0.25 deg)."""
    residuals = fixed_trends().residuals(PlantParams())
    assert list(residuals) == pytest.approx([0.5, 0, 0, 0, 0, 0, 0, 2.0])
    assert SCALES.keys() == set(TREND_NAMES)
    assert TrendsTerm.labels() == [f'trend {n}' for n in TREND_NAMES]


def test_a_table_problem_appends_the_residuals_and_their_labels(fixed_trends):
    rows = parameters.parse_names(['plate_stiffness_nm_per_rad'])
    target = TargetRow('t', 20.0, 2.0, Method.PID, dict.fromkeys(
        ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg'), 1.0))
    problem = TableProblem((target,), rows, PlantParams(), 1, trends=fixed_trends())
    start = parameters.values_of(PlantParams(), rows)
    plain = replace(problem, trends=None)
    assert list(problem.residuals(start)) == pytest.approx(
        list(plain.residuals(start)) + list(fixed_trends.RESIDUALS))
    assert problem.labels() == plain.labels() + TrendsTerm.labels()


def test_the_term_is_sent_to_workers():
    """Problems go to worker processes or a Ray cluster by pickle."""
    rows = parameters.parse_names(['plate_stiffness_nm_per_rad'])
    target = TargetRow('t', 20.0, 2.0, Method.PID, dict.fromkeys(
        ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg'), 1.0))
    problem = TableProblem((target,), rows, PlantParams(), 1, trends=TrendsTerm(3, 20.0))
    assert pickle.loads(pickle.dumps(problem)) == problem


def test_the_command_reports_the_trends(capsys, fixed_trends, calibrate_start):
    """With no fit steps the command evaluates the start only: the eight residuals are in
    residuals.csv and before_after.md, and the header's command repeats the option."""
    out, res = calibrate_start('--trends')
    assert len(res) == 4 + len(TREND_NAMES)
    assert [res[label] for label in TrendsTerm.labels()] == list(fixed_trends.RESIDUALS)
    assert '| trend a_top_widens | 0.5 | 0.5 |' in (out / 'before_after.md').read_text()
    assert '--trends' in (out / 'plant.yaml').read_text().splitlines()[1]
    assert 'trend rate_independent_branches' in capsys.readouterr().out
