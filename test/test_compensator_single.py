"""The position-loop node's scalar fast path (`SingleCompensator`) against `Compensator`.

Both run the same samples: a sinusoidal reference with stamp jitter, repeated and
out-of-order stamps, non-finite samples, errors large enough to drive P_d into both limits,
and mid-run switches of method, gains, bounds and the filter constant.  Every output (P_d of
the side, K_P, d1, d2, both increments, the fault flag) must be equal to the last bit.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from dualpam_control.core.compensator import (
    AdaptiveGainParams,
    Compensator,
    CompensatorConfig,
    Method,
    OuterGains,
    PressureLimits,
)
from dualpam_control.core.compensator_single import SingleCompensator
from dualpam_control.core.gain_bounds import GainBounds

_LIMITS = PressureLimits(0.0, 400.0)
#: An integrating, differentiating outer loop that reaches both limits.
_STRONG = OuterGains(kp0_kpa_per_deg=0.3, ki_kpa_per_deg_s=0.05, kd_kpa_s_per_deg=2e-3,
                     kff_kpa_s_per_deg=0.02)


def _samples(n, seed):
    """Stamps [s], references and angles [deg] with the defects the node can see."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1.5e-3, 2.5e-3, n))
    theta_d = 25.0 + 20.0 * np.sin(2 * np.pi * t / 1.5) + 15.0 * (rng.random(n) < 0.01)
    for start in (300, 1300, 2400):      # holds: the bounded law's leak acts there
        theta_d[start:start + 200] = theta_d[start]
    theta = theta_d + rng.normal(0.0, 3.0, n)
    theta[rng.integers(0, n, 15)] = math.nan
    theta_d[rng.integers(0, n, 8)] = math.inf
    theta[1200:1500] -= 80.0             # a long error: P_d runs into a limit
    theta[2500:2800] += 120.0            # and into the other
    for k in rng.integers(1, n, 15):     # repeated and out-of-order stamps
        t[k] = t[k - 1] - rng.choice((0.0, 1e-3))
    t[rng.integers(0, n, 4)] = math.nan
    return t, theta_d, theta


def _switches():
    """Config changes at given samples: method, gains, bounds, tau, in every combination."""
    bounded = CompensatorConfig(outer=_STRONG, method=Method.PID_AF)
    return {0: bounded,
            600: replace(bounded, method=Method.PID_FF),
            900: replace(bounded, method=Method.PID_AF),
            1100: replace(bounded, outer=replace(_STRONG, kp0_kpa_per_deg=0.2)),
            1700: replace(bounded, adaptive=AdaptiveGainParams.paper()),
            2000: replace(bounded, method=Method.PID, pseudo_diff_tau_s=0.0),
            2300: replace(bounded, adaptive=AdaptiveGainParams(
                m1_kpa_per_deg_s=3.0, m2_kpa_per_deg_s=5.0,
                bounds=GainBounds(kp_max_ratio=1.5, leak_tau_s=0.05, leak_d1_deg_per_s=5.0,
                                  leak_d2_deg_per_s2=50.0))),
            3100: CompensatorConfig.paper(Method.PID_AF)}


@pytest.mark.parametrize('side', [0, 1], ids=['A', 'B'])
def test_fast_path_gives_the_vectorised_compensators_outputs(side):
    n = 3500
    t, theta_d, theta = _samples(n, seed=side + 3)
    switches = _switches()
    vec = Compensator(switches[0], _LIMITS, (150.0, 250.0))
    one = SingleCompensator(switches[0], _LIMITS, (150.0, 250.0), side=side)
    faults, at_limit, raised, leaked, previous_kp = 0, set(), 0, 0, math.inf
    for k in range(n):
        if k in switches and k:
            vec.set_config(switches[k])
            one.set_config(switches[k])
        if k == 3300:
            vec.reset((100.0, 300.0))
            one.reset((100.0, 300.0)[side])
        v = vec.update(t[k], theta_d[k], theta[k])
        s = one.update(float(t[k]), float(theta_d[k]), float(theta[k]))
        assert s.p_ref_kpa == float(v.p_ref_kpa[side]), k
        assert s.kp_kpa_per_deg == float(v.kp_kpa_per_deg), k
        assert (s.d1_deg_per_s, s.d2_deg_per_s2) == (float(v.d1_deg_per_s),
                                                     float(v.d2_deg_per_s2)), k
        assert (s.dp_fb_kpa, s.dp_ff_kpa) == (float(v.dp_fb_kpa[side]),
                                              float(v.dp_ff_kpa[side])), k
        assert s.fault == bool(v.fault), k
        assert one.p_ref_kpa == s.p_ref_kpa and one.kp_kpa_per_deg == s.kp_kpa_per_deg
        faults += s.fault
        if s.p_ref_kpa in (_LIMITS.p_min_kpa, _LIMITS.p_max_kpa):
            at_limit.add(s.p_ref_kpa)
        kp0 = one.config.outer.kp0_kpa_per_deg
        leaked += kp0 < s.kp_kpa_per_deg < previous_kp     # only the leak lowers K_P
        raised += s.kp_kpa_per_deg > kp0
        previous_kp = s.kp_kpa_per_deg
    # the run covered what it claims: rejections, both limits, the law raising K_P, the leak
    assert faults >= 30 and at_limit == {0.0, 400.0} and raised > 100 and leaked > 50


def test_hand_computed_first_samples():
    """PID+FF on side B: P_d(k) = P_d(k-1) - (K_P e + K_I T S + K_ff d1), d1 backward Euler."""
    gains = OuterGains(kp0_kpa_per_deg=0.1, ki_kpa_per_deg_s=1.0, kd_kpa_s_per_deg=0.0,
                       kff_kpa_s_per_deg=0.01)
    one = SingleCompensator(CompensatorConfig(method=Method.PID_FF, outer=gains,
                                              pseudo_diff_tau_s=0.02),
                            p_start_kpa=(100.0, 200.0), side=1)
    first = one.update(0.0, 10.0, 8.0)             # e = 2, S = 2, d1 = 0
    assert first.p_ref_kpa == pytest.approx(200.0 - (0.1 * 2 + 1.0 * 2e-3 * 2))
    second = one.update(2e-3, 10.5, 8.0)           # e = 2.5, S = 4.5, d1 = 0.5 / 0.022
    d1 = 0.5 / (0.02 + 2e-3)
    assert second.d1_deg_per_s == pytest.approx(d1)
    assert second.p_ref_kpa == pytest.approx(
        first.p_ref_kpa - (0.1 * 2.5 + 1.0 * 2e-3 * 4.5 + 0.01 * d1))
    held = one.update(2e-3, 11.0, 8.0)             # the same stamp again: rejected
    assert held.fault and held.p_ref_kpa == second.p_ref_kpa and held.dp_fb_kpa == 0.0


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='side'):
        SingleCompensator(side=2)
    with pytest.raises(ValueError, match='p_start_kpa'):
        SingleCompensator(p_start_kpa=(math.nan, 0.0))
    with pytest.raises(TypeError):
        SingleCompensator().set_config({'method': 'pid'})
    with pytest.raises(ValueError, match='finite'):
        SingleCompensator().reset(math.inf)
