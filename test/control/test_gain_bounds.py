"""The bounds of the adaptive law (`GainBounds`) against values worked out by hand, and the
paper-exact mode against the paper's law as it was written before the bounds (bit for bit).

Paper parameters: M1 = 0.06, b1 = 6, c1 = 3.2e4, Theta = 60, mu = 0.6; on the d2 < 0 branch
with theta_d = 40 deg, d1 = 10 deg/s, d2 = -100 deg/s^2 (h = -1, D = +1):
    dK_P = 0.06 * 40 * 100 / ((6 + 10) * (32000 + 100)) = 240 / 513600 kPa/deg per sample.
"""
# The law is scalar now (`adaptive_gain` on `AdaptiveGainParams.vector`); K_P over a reference
# runs the compensator, and the paper's law as written walks `pseudo_diff` and
# `gain_increment`.  Nothing was dropped.
import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.adaptive_gain import AdaptiveGainParams, adaptive_gain, gain_increment
from dualpam_control.core.compensator import Compensator, CompensatorConfig
from dualpam_control.core.compound_references import COMPOUND_REFERENCES, Steps, played
from dualpam_control.core.gain_bounds import GainBounds, leak_and_ceiling, step_guard
from dualpam_control.core.outer_loop import OuterGains
from dualpam_control.core.pseudo_diff import pseudo_diff
from dualpam_control.core.references import Sinusoid

T = 0.002
KP0 = 0.08
STEP = 240.0 / 513600.0          # dK_P of one sample at (40 deg, 10 deg/s, -100 deg/s^2)


def bounded(**changes):
    return AdaptiveGainParams(bounds=GainBounds(**changes)).vector(T)


def test_ceiling_caps_the_ratio_by_hand():
    # r_max = 1.01: ceiling 0.0808 kPa/deg; one step gives 0.080467, the second would give
    # 0.080935 > 0.0808, so it is cut to 0.0808 and stays there.
    p, kp = bounded(kp_max_ratio=1.01), KP0
    for expected in (KP0 + STEP, 0.0808, 0.0808):
        kp = adaptive_gain(kp, KP0, 40.0, 10.0, -100.0, p)
        assert kp == pytest.approx(expected, rel=1e-12)
    assert (KP0 + 2 * STEP) > 0.0808                        # the cap did act


def test_leak_decays_as_exp_minus_t_over_tau():
    tau = 0.5
    p, kp = bounded(leak_tau_s=tau), KP0
    for _ in range(100):
        kp = adaptive_gain(kp, KP0, 40.0, 10.0, -100.0, p)  # not quiet: no leak
    excess = kp - KP0
    assert excess == pytest.approx(100 * STEP, rel=1e-9)
    # Quiet (|d1| = 0.5 < 1 deg/s, d2 = 0): dK_P = 0 and only the leak acts.
    for k in range(1, 501):
        kp = adaptive_gain(kp, KP0, 40.0, 0.5, 0.0, p)
        if k in (1, 250, 500):
            assert kp - KP0 == pytest.approx(excess * math.exp(-k * T / tau), rel=1e-9)
    # After t = tau (250 samples) the excess is 1/e of what it was, after 2 tau 1/e^2.
    assert kp - KP0 == pytest.approx(excess * math.exp(-2.0), rel=1e-9)


def test_leak_only_below_both_thresholds():
    p = bounded()
    held = adaptive_gain(KP0, KP0, 40.0, 10.0, -100.0, p)
    assert adaptive_gain(held, KP0, 40.0, 1.0, 0.0, p) == held   # |d1| = 1 is not < 1 deg/s
    assert adaptive_gain(held, KP0, 40.0, 0.0, 2.0, p) == held   # |d2| = 2 is not < 2 deg/s^2
    assert adaptive_gain(held, KP0, 40.0, 0.0, 1.0, p) < held    # both below: it leaks


def test_step_guard_limits_what_the_law_sees_by_hand():
    # d1 = 1000 deg/s, d2 = -1e5 deg/s^2 are seen as 100 and -500 (the default guard):
    #   0.06 * 40 * 500 / ((6 + 100) * (32000 + 500)) = 1200 / 3445000
    assert adaptive_gain(KP0, KP0, 40.0, 1000.0, -1.0e5, bounded()) == pytest.approx(
        KP0 + 1200.0 / 3445000.0, rel=1e-12)
    # The paper's law takes them whole: 0.06 * 40 * 1e5 / (1006 * 132000)
    paper = AdaptiveGainParams.paper().vector(T)
    assert adaptive_gain(KP0, KP0, 40.0, 1000.0, -1.0e5, paper) == pytest.approx(
        KP0 + 2.4e5 / 132792000.0, rel=1e-12)


def test_compiled_equals_python_bit_for_bit():
    for args in [(1000.0, -1.0e5), (-3.0, 7.0), (-250.0, 600.0), (99.9, -500.1)]:
        assert step_guard(*args, 100.0, 500.0) == step_guard.py_func(*args, 100.0, 500.0)
    leak = GainBounds().leak_factor(T)
    for kp, d1, d2 in [(0.1, 0.5, 0.0), (0.3, 10.0, -100.0), (0.0801, -0.9, 1.9)]:
        args = (kp, KP0, d1, d2, 1.0, 2.0, leak, 3.0)
        assert leak_and_ceiling(*args) == leak_and_ceiling.py_func(*args)


def _stamps(reference):
    t = np.arange(int(round(reference.duration_s / T)) + 1) * T
    return t, reference.value(t)


def _kp_series(reference, params):
    """K_P(k) of the compensator (pid_af, tau = 0.02 s) following `reference` exactly."""
    t, x = _stamps(reference)
    comp = Compensator(CompensatorConfig(outer=OuterGains(kp0_kpa_per_deg=KP0), adaptive=params,
                                         pseudo_diff_tau_s=0.02), sample_period_s=T)
    return t, np.array([float(comp.update(tk, xk, xk).kp_kpa_per_deg) for tk, xk in zip(t, x)])


def _paper_law_as_written(reference):
    """The law before the bounds existed: K_P(k) = max(K_P(0), K_P(k-1) + dK_P(k)), on d1, d2
    of `pseudo_diff` (the first sample only stores: d1 = d2 = 0)."""
    t, x = _stamps(reference)
    params = AdaptiveGainParams.paper().vector(T)
    kp, d1, d2, out = KP0, 0.0, 0.0, []
    for k in range(len(t)):
        if k:
            d1, d2 = pseudo_diff(0.02, t[k] - t[k - 1], x[k] - x[k - 1], d1, d2)
        kp = max(kp + gain_increment(x[k], d1, d2, params), KP0)
        out.append(float(kp))
    return np.array(out)


@pytest.mark.parametrize('name', ['steps', 'ramp_hold'])
def test_paper_exact_is_the_paper_law_bit_for_bit(name):
    reference = played(COMPOUND_REFERENCES[name], 1)
    _, kp = _kp_series(reference, AdaptiveGainParams.paper())
    expected = _paper_law_as_written(reference)
    assert np.array_equal(kp, expected)                     # exactly, not approximately
    assert expected.max() > 3.0 * KP0                       # a case where the bounds would act


def test_a_step_cannot_pump_the_gain():
    # One jump of 30 deg (15 -> 45) after a hold: the paper's law multiplies K_P(0) at once.
    step = Steps((15.0, 45.0), 1.0)
    _, paper = _kp_series(step, AdaptiveGainParams.paper())
    _, ours = _kp_series(step, AdaptiveGainParams())
    assert paper.max() > 3.0 * KP0
    assert ours.max() <= 3.0 * KP0 * (1 + 1e-12)


def test_bounds_leave_a_protocol_sinusoid_alone():
    # 20 deg at 2 s (the protocol's fastest): never quiet, never past the guard after the first
    # period, peak ratio 2.36 < 3: both modes give the same gain over the central periods.
    ref = Sinusoid(30.0, 20.0, 2.0, 3)
    t, paper = _kp_series(ref, AdaptiveGainParams.paper())
    _, ours = _kp_series(ref, AdaptiveGainParams())
    central = t >= 2.0
    assert_allclose(ours[central], paper[central], rtol=1e-12)
    assert 2.0 * KP0 < paper.max() < 3.0 * KP0


@pytest.mark.parametrize('changes, message', [
    ({'kp_max_ratio': 0.9}, 'GainBounds.kp_max_ratio [1] must be >= 1.0'),
    ({'leak_tau_s': 0.0}, 'GainBounds.leak_tau_s [s] must be > 0.0'),
    ({'leak_d1_deg_per_s': 0.0}, 'GainBounds.leak_d1_deg_per_s [deg/s] must be > 0.0'),
    ({'leak_d2_deg_per_s2': 600.0},
     'GainBounds.leak_d2_deg_per_s2 (600 deg/s^2) must be < guard_d2_deg_per_s2 (500 deg/s^2)'),
    ({'leak_d1_deg_per_s': 5.0, 'guard_d1_deg_per_s': 5.0},
     'GainBounds.leak_d1_deg_per_s (5 deg/s) must be < guard_d1_deg_per_s (5 deg/s)'),
    ({'guard_d2_deg_per_s2': math.inf}, 'GainBounds.guard_d2_deg_per_s2 [deg/s^2] must be finite'),
    ({'paper_exact': 1}, 'GainBounds.paper_exact must be a bool'),
])
def test_bounds_are_validated_together_with_a_reason(changes, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        GainBounds(**changes)


def test_params_need_gain_bounds():
    with pytest.raises(ValueError, match='AdaptiveGainParams.bounds must be a GainBounds'):
        AdaptiveGainParams(bounds={'kp_max_ratio': 2.0})
