"""The straight line of errors against the reference's peak speed, by hand."""
import math

import pytest

from dualpam_sim.experiments.paper_figures import PAPER_PID_FF
from dualpam_sim.experiments.speed_fit import SpeedLine, peak_speed_deg_per_s, speed_line


def test_peak_speed_is_two_pi_amplitude_over_period():
    assert peak_speed_deg_per_s(20.0, 8.0) == pytest.approx(15.70796, abs=1e-5)
    assert peak_speed_deg_per_s(10.0, 2.0) == pytest.approx(10 * math.pi)


def test_points_on_a_line_give_it_back():
    # e = 0.3 + 0.1 v at v = 2 pi A / T for three references
    points = [(a, t, 0.3 + 0.1 * 2 * math.pi * a / t) for a, t in ((10, 8), (20, 8), (20, 4))]
    line = speed_line(points)
    assert (line.floor_deg, line.slope_s) == pytest.approx((0.3, 0.1))
    assert str(line) == '0.30 + 0.100 v'


def test_the_papers_pid_ff_amplitude_sweep_by_hand():
    # At 8 s, v = (pi / 4) A. Over A = 10..30 (mean 20, sum of squared deviations 250) the
    # RMSE 0.83, 0.94, 1.5, 1.7, 2.4 (mean 1.474) has the slope per deg of amplitude
    # (-10 * 0.83 - 5 * 0.94 + 5 * 1.7 + 10 * 2.4) / 250 = 0.078, so 0.078 / (pi / 4) per deg/s,
    # and the floor 1.474 - 0.078 * 20 = -0.086.
    rows = [(a, 8.0, PAPER_PID_FF[(a, 8.0)][1]) for a in (10.0, 15.0, 20.0, 25.0, 30.0)]
    line = speed_line(rows)
    assert line.slope_s == pytest.approx(0.078 / (math.pi / 4))
    assert line.floor_deg == pytest.approx(-0.086)
    assert str(line) == '-0.09 + 0.099 v'


@pytest.mark.parametrize('points', [
    [],
    [(20.0, 8.0, 1.0)],
    [(20.0, 8.0, 1.0), (10.0, 4.0, 2.0)],          # one speed twice
    [(20.0, 8.0, 1.0), (10.0, 8.0, math.nan)],
])
def test_too_few_speeds_or_a_nan_is_refused(points):
    with pytest.raises(ValueError, match='two or more peak speeds'):
        speed_line(points)


def test_a_line_is_a_frozen_value():
    with pytest.raises(AttributeError):
        SpeedLine(0.1, 0.2).floor_deg = 0.0
