"""The trends of paper Sec. II-B as margins (`hysteresis_trends`), by hand and on twins."""
from types import SimpleNamespace

import numpy as np
import pytest

from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.trends_term import TrendsTerm
from dualpam_sim.experiments import hysteresis_trends
from dualpam_sim.physics.params import PlantParams


def loop(theta_max=0.0, top=0.0, bottom=0.0, p_max=420.0, p_min=0.0, start=0, stop=0):
    return SimpleNamespace(theta_max_deg=theta_max, top_width_kpa=top, bottom_width_kpa=bottom,
                           p_max_kpa=p_max, p_min_kpa=p_min, start=start, stop=stop)


def fake_run(name, loops, offsets=()):
    """A run whose first loops rise 0 -> p_max -> 0 kPa, the angle 0.1 deg/kPa up and
    0.1 deg/kPa + 1 deg + offset on the way down."""
    p, theta, out = [], [], []
    for lp, offset in zip(loops, offsets):
        up = np.linspace(0.0, lp.p_max_kpa, 101)
        down = up[::-1][1:]
        start = len(p)
        p += list(up) + list(down)
        theta += list(0.1 * up) + list(0.1 * down + 1.0 + offset)
        out.append(loop(lp.theta_max_deg, lp.top_width_kpa, lp.bottom_width_kpa, lp.p_max_kpa,
                        lp.p_min_kpa, start, len(p) - 1))
    out += loops[len(out):]
    p_kpa = np.stack([np.array(p), np.zeros(len(p))], axis=-1)
    return SimpleNamespace(zones=SimpleNamespace(loops=out),
                           record=SimpleNamespace(p_kpa=p_kpa, theta_deg=np.array(theta)),
                           protocol=SimpleNamespace(name=name,
                                                    wave=SimpleNamespace(period_s=16.0)))


A_LOOPS = [loop(th, top, bottom, p) for th, top, bottom, p in zip(
    (40, 35, 30, 25, 20, 15, 10), (120, 100, 80, 60, 40, 20, 10), (50, 45, 48, 52, 55, 50, 30),
    (420, 360, 300, 240, 180, 120, 60))]
B_LOOPS = [loop(0, 10, bottom, 420, 420 - span) for bottom, span in zip(
    (60, 20, 25, 30, 40, 50, 55), (420, 360, 300, 240, 180, 120, 60))]
SLOW_LOOPS = [loop(th, top, 0, p) for th, top, p in zip((40, 35, 30), (126, 98, 80),
                                                        (420, 360, 300))]


def test_margins_by_hand():
    """(a): top widths by bending 10, 20, ..., 120 kPa: steps of at least 20 but one of 10, the
    widest 70 above 50, the narrowest 14 below a fifth: 10. (b): 60 - 2 x 20 = 20 kPa; the bottom
    shares 20/360, 25/300, 30/240, 40/180 step up by 0.0278 at least. Ends: |120 - 50| - 30 and
    |10 - 60| - 15. Top ratio 120/20 against 5: ln 1.2; bottom 55/45 against 1.5: ln(1.5 * 45 /
    55). Slow widths 5 %, 2 %, 0 % off: 0.08 - 0.05. Branches 0.2, 0.4, 0.3 deg apart: 0.6."""
    a = fake_run('a', A_LOOPS, (0.0, 0.0, 0.0))
    slow = fake_run('a', SLOW_LOOPS, (0.2, -0.4, 0.3))
    found = hysteresis_trends.trends(a, fake_run('b', B_LOOPS), slow)
    assert [t.name for t in found] == list(hysteresis_trends.TREND_NAMES)
    expected = [10.0, 20.0, 25 / 300 - 20 / 360, 40.0, 35.0, np.log(1.2), 0.03, 0.6]
    assert [t.margin for t in found] == pytest.approx(expected, abs=1e-9)
    assert [t.unit for t in found] == ['kPa', 'kPa', '-', 'kPa', 'kPa', '-', '-', 'deg']
    assert found[0].margin_text() == '+10 kPa' and found[5].margin_text() == '+0.182'
    assert all(t.holds for t in found)


def test_a_missed_trend_has_a_negative_margin():
    """The widest top zone of (a) first in bending order, and the slow branch 1.5 deg off."""
    swapped = [loop(5, 130, 50, 420)] + A_LOOPS[1:]
    a = fake_run('a', swapped, (0.0, 0.0, 0.0))
    slow = fake_run('a', SLOW_LOOPS, (1.5, 0.0, 0.0))
    found = {t.name: t for t in hysteresis_trends.trends(a, fake_run('b', B_LOOPS), slow)}
    assert found['a_top_widens'].margin == pytest.approx(10.0 - 130.0)
    assert found['rate_independent_branches'].margin == pytest.approx(-0.5)
    assert not found['a_top_widens'].holds and not found['rate_independent_branches'].holds
    assert found['b_bottom_widens_unbending'].holds


def test_too_few_loops_is_refused():
    b = fake_run('b', B_LOOPS[:5])
    with pytest.raises(ValueError, match=r'protocol \(b\) at 16 s has 5 loops; the trends need 7'):
        hysteresis_trends.trends(fake_run('a', A_LOOPS, (0, 0, 0)), b,
                                 fake_run('a', SLOW_LOOPS, (0, 0, 0)))


@pytest.mark.slow
def test_a_soft_friction_loses_the_widening_and_the_rate_independence():
    """A twin a wide-bounds fit once reached (doc/plant.md, "The shipped twin": pre-sliding
    stiffness 1e5 N/m, exhaust ratio 0.2): its top dead-zones no longer widened with bending and
    its loops depended on the speed. Protocols at 16 s and 32 s (`TrendsTerm`'s runs), as
    test/sim/test_characterize.py's."""
    rows = parameters.parse_names(['exhaust_conductance_ratio', 'friction_stiffness_n_per_m'])
    soft = parameters.apply(PlantParams(), rows, [0.2, 1e5])
    found = {t.name: t for t in TrendsTerm().trends(soft)}
    assert not found['a_top_widens'].holds and not found['rate_independent_widths'].holds
    assert found['a_top_widens'].margin < -1.0 and found['rate_independent_widths'].margin < -0.1
