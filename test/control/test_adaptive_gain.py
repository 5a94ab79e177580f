"""The adaptive gain law (paper Sec. III) against values worked out by hand.

Paper parameters: M1 = 0.06, b1 = 6, c1 = 3.2e4, M2 = 0.096, b2 = 6, c2 = 5e4, Theta = 60,
mu = 0.6, so D = +1 for h = -1, D = -(1 + 0.6) = -1.6 for h = +1, D = 0 for h = 0.
"""
# The law is scalar now (`gain_increment`, `adaptive_gain` on `AdaptiveGainParams.vector`); the
# batch, the NaN hold and the reset of K_P run the compensator.  The vectorisation test became
# the compiled-equals-Python test; K_P(0) > 0 is checked by `OuterGains`.
import math
import re

import numpy as np
import pytest

from dualpam_control.core.adaptive_gain import AdaptiveGainParams, adaptive_gain, gain_increment
from dualpam_control.core.compensator import Compensator, CompensatorConfig
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.core.outer_loop import OuterGains

T = 0.002
KP0 = 0.08
P = AdaptiveGainParams.paper().vector(T)

# d2 < 0 branch, theta_d = 40, |d1| = 10, |d2| = 100:
#   0.06 * 40 * 100 / ((6 + 10) * (32000 + 100)) = 240 / 513600 = 4.672897e-4
BRANCH1 = 240.0 / 513600.0
# d2 > 0 branch, theta_d = 20, |d1| = 5, |d2| = 200:
#   0.096 * (60 - 20) * 200 / ((6 + 5) * (50000 + 200)) = 768 / 552200 = 1.390800e-3
BRANCH2 = 768.0 / 552200.0


@pytest.mark.parametrize('d1, d2, theta_d, expected', [
    # d2 < 0
    (10.0, -100.0, 40.0, BRANCH1 * 1.0),     # h = -1: slowing toward the top turn, D = +1
    (-10.0, -100.0, 40.0, BRANCH1 * -1.6),   # h = +1: speeding away downward, D = -1.6
    (0.0, -100.0, 40.0, 0.0),                # h = 0: at the turn
    # d2 > 0
    (5.0, 200.0, 20.0, BRANCH2 * -1.6),      # h = +1: speeding up upward
    (-5.0, 200.0, 20.0, BRANCH2 * 1.0),      # h = -1: slowing toward the bottom turn
    (0.0, 200.0, 20.0, 0.0),                 # h = 0
    # d2 = 0: no change whatever d1 is
    (5.0, 0.0, 20.0, 0.0),
    (-5.0, 0.0, 20.0, 0.0),
    (0.0, 0.0, 20.0, 0.0),
])
def test_gain_increment_hand_values(d1, d2, theta_d, expected):
    assert gain_increment(theta_d, d1, d2, P) == pytest.approx(expected, rel=1e-12, abs=0.0)


def test_gain_increment_hand_values_numerically():
    assert BRANCH1 == pytest.approx(4.672897196e-4, rel=1e-9)
    assert BRANCH2 == pytest.approx(1.390800435e-3, rel=1e-9)


def test_compiled_equals_python_bit_for_bit():
    bounded = AdaptiveGainParams().vector(T)
    for theta_d, d1, d2 in [(40.0, 10.0, -100.0), (40.0, -10.0, -100.0), (20.0, 5.0, 200.0),
                            (20.0, -5.0, 200.0), (30.0, 3.0, 0.0), (40.0, 1000.0, -1.0e5)]:
        assert gain_increment(theta_d, d1, d2, P) == gain_increment.py_func(theta_d, d1, d2, P)
        for p in (P, bounded):
            assert (adaptive_gain(0.09, KP0, theta_d, d1, d2, p)
                    == adaptive_gain.py_func(0.09, KP0, theta_d, d1, d2, p))


def test_mu_scales_only_the_speeding_away_branch():
    params = AdaptiveGainParams(mu=0.0).vector(T)
    assert gain_increment(40.0, -10.0, -100.0, params) == pytest.approx(-BRANCH1)
    assert gain_increment(40.0, 10.0, -100.0, params) == pytest.approx(BRANCH1)


def test_accumulates_and_is_cut_off_at_kp0():
    def law(kp, theta_d, d1, d2):
        return adaptive_gain(kp, KP0, theta_d, d1, d2, P)
    # A negative increment from K_P(0) is cut off: K_P stays at 0.08.
    kp = law(KP0, 40.0, -10.0, -100.0)
    assert kp == pytest.approx(0.08, abs=0.0)
    # Two positive increments accumulate.
    kp = law(law(kp, 40.0, 10.0, -100.0), 40.0, 10.0, -100.0)
    assert kp == pytest.approx(0.08 + 2 * BRANCH1, rel=1e-12)
    # -1.6 * BRANCH2 = -2.2e-3 is larger than the 9.3e-4 gained: back to exactly K_P(0).
    assert law(kp, 20.0, 5.0, 200.0) == 0.08


def test_batch_elements_are_independent_nan_holds_and_reset():
    # 0.4 s of 30 + A sin(pi t) decelerating toward its top: the paper's law raises K_P.
    t = np.arange(200) * T
    refs = 30.0 + np.array([[20.0], [15.0], [10.0]]) * np.sin(np.pi * t)
    config = CompensatorConfig(outer=OuterGains(kp0_kpa_per_deg=KP0),
                               adaptive=AdaptiveGainParams.paper())
    batch = Compensator(config, sample_period_s=T, shape=(3,))
    singles = [Compensator(config, sample_period_s=T) for _ in range(3)]
    for k, tk in enumerate(t):
        x = refs[:, k].copy()
        if k == 150:
            x[1] = math.nan                         # element 1 only
        before = batch.kp_kpa_per_deg
        step = batch.update(tk, x, x)
        alone = [float(c.update(tk, xi, xi).kp_kpa_per_deg) for c, xi in zip(singles, x)]
        assert np.array_equal(step.kp_kpa_per_deg, alone)
        if k == 150:
            assert step.fault.tolist() == [False, True, False]
            assert step.kp_kpa_per_deg[1] == before[1]
            assert np.all(step.kp_kpa_per_deg[[0, 2]] > before[[0, 2]])
    assert np.all(batch.kp_kpa_per_deg > KP0 + 1e-3)
    batch.reset()
    assert np.all(batch.kp_kpa_per_deg == KP0)


@pytest.mark.parametrize('field, value, unit', [
    ('b1_deg_per_s', 0.0, 'deg/s'), ('c2_deg_per_s2', -1.0, 'deg/s^2'),
    ('m1_kpa_per_deg_s', float('nan'), 'kPa/(deg*s)'), ('mu', -0.1, '1'),
    ('theta_range_deg', float('inf'), 'deg'),
])
def test_params_are_validated_with_field_and_unit(field, value, unit):
    with pytest.raises(ValueError, match=re.escape(f'AdaptiveGainParams.{field} [{unit}]')):
        AdaptiveGainParams(**{field: value})


def test_paper_defaults():
    assert AdaptiveGainParams.paper() == AdaptiveGainParams(
        m1_kpa_per_deg_s=0.06, b1_deg_per_s=6.0, c1_deg_per_s2=3.2e4, m2_kpa_per_deg_s=0.096,
        b2_deg_per_s=6.0, c2_deg_per_s2=5.0e4, theta_range_deg=60.0, mu=0.6,
        bounds=GainBounds(paper_exact=True))
    assert AdaptiveGainParams().bounds == GainBounds()     # the defaults are bounded
    with pytest.raises(ValueError, match='kp0_kpa_per_deg'):
        OuterGains(kp0_kpa_per_deg=0.0)
