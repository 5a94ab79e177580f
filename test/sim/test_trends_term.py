"""`dualpam calibrate --trends`: the hysteresis trends of paper Sec. II-B as residuals of a fit."""
import pickle

import pytest

from dualpam_sim.calibration.gain_limit import GainLimitTerm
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


def test_a_table_problem_appends_the_gain_limit_then_the_trends(fixed_gain_limit, fixed_trends,
                                                               one_row_problem):
    problem, plain, start = one_row_problem(gain_limit=fixed_gain_limit(),
                                            trends=fixed_trends())
    assert list(problem.residuals(start)) == pytest.approx(
        list(plain.residuals(start)) + list(fixed_gain_limit.RESIDUALS + fixed_trends.RESIDUALS))
    assert problem.labels() == plain.labels() + GainLimitTerm.labels() + TrendsTerm.labels()
    sent, _, _ = one_row_problem(trends=TrendsTerm(3, 20.0))     # to worker processes
    assert pickle.loads(pickle.dumps(sent)) == sent


def test_the_command_reports_the_trends(capsys, fixed_trends, calibrate_start):
    """With no fit steps the command evaluates the start only: the eight residuals are in
    residuals.csv and before_after.md, and the header's command repeats the option."""
    out, res = calibrate_start('--trends')
    assert len(res) == 4 + len(TREND_NAMES)
    assert [res[label] for label in TrendsTerm.labels()] == list(fixed_trends.RESIDUALS)
    assert '| trend a_top_widens | 0.5 | 0.5 |' in (out / 'before_after.md').read_text()
    assert '--trends' in (out / 'plant.yaml').read_text().splitlines()[1]
    assert 'trend rate_independent_branches' in capsys.readouterr().out
