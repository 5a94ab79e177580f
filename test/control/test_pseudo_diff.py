"""Pseudo-differentiator: polynomials and sinusoids, even and jittered stamps, bad stamps.

Tolerances.  Ramps are exact after the transient for any intervals.  A parabola gives an exact
d2 with even intervals and d2 within 1 % with +-25 % interval jitter.  Sinusoids are compared
with two oracles: the exact frequency response of the backward-Euler filter (even intervals,
1e-9 of the amplitude) and the continuous filter s/(tau s + 1) (any intervals; the half-sample
delay of backward Euler bounds the error near w*dt/2 = 0.3 % at 2 s period, so d1 within 1 % of
A w and d2 within 1.5 % of A w^2).
"""
# The filter maths runs `pseudo_diff` step by step (`run`); stamps, faults and batches run the
# compensator, which owns those rules now.  The old `valid=` mask is gone: its test rejects the
# element with a NaN measured angle instead.
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.compensator import Compensator, CompensatorConfig
from dualpam_control.core.pseudo_diff import pseudo_diff

TAU = 0.02
DT = 0.002


def even_stamps(duration_s):
    return np.arange(round(duration_s / DT)) * DT


def jittered_stamps(duration_s, seed=1):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.uniform(0.75 * DT, 1.25 * DT, round(duration_s / DT)))


STAMPS = {'even': even_stamps, 'jittered': jittered_stamps}


def run(t, x, tau=TAU):
    """d1, d2 of x at advancing stamps t: the first sample only stores (d1 = d2 = 0), then one
    `pseudo_diff` step per interval."""
    assert np.all(np.diff(t) > 0)
    d1, d2 = np.zeros(len(t)), np.zeros(len(t))
    for k in range(1, len(t)):
        d1[k], d2[k] = pseudo_diff(tau, t[k] - t[k - 1], x[k] - x[k - 1], d1[k - 1], d2[k - 1])
    return d1, d2


def compensator(shape=()):
    return Compensator(CompensatorConfig(pseudo_diff_tau_s=TAU), sample_period_s=DT, shape=shape)


def diffs(step):
    return float(step.d1_deg_per_s), float(step.d2_deg_per_s2)


@pytest.mark.parametrize('stamps', STAMPS)
def test_ramp_gives_exact_slope(stamps):
    t = STAMPS[stamps](3.0)
    d1, d2 = run(t, 7.5 * t - 3.0)
    settled = t > 1.0                                   # 45+ time constants
    assert_allclose(d1[settled], 7.5, rtol=1e-9)
    assert_allclose(d2[settled], 0.0, atol=1e-7)


def test_parabola_even_stamps_exact():
    c = 50.0                                            # x = c t^2 / 2: slope c t, curvature c
    t = even_stamps(3.0)
    d1, d2 = run(t, c * t ** 2 / 2)
    settled = t > 1.5
    assert_allclose(d2[settled], c, rtol=1e-9)
    assert_allclose(d1[settled], c * (t[settled] - TAU - DT / 2), rtol=1e-9)


def test_parabola_jittered_stamps_within_tolerance():
    c = 50.0
    t = jittered_stamps(3.0)
    d1, d2 = run(t, c * t ** 2 / 2)
    settled = t > 1.5
    assert_allclose(d2[settled], c, rtol=0.01)
    # d1 lags the true slope by tau plus about half an interval
    lag = (c * t[settled] - d1[settled]) / c
    assert np.all((lag > TAU) & (lag < TAU + 1.25 * DT))


@pytest.mark.parametrize('period_s', [2.0, 8.0])
def test_sinusoid_matches_exact_discrete_response(period_s):
    w, amp = 2 * np.pi / period_s, 20.0
    t = even_stamps(2.0 * period_s)
    d1, d2 = run(t, amp * np.sin(w * t))
    z = np.exp(1j * w * DT)
    h = (1 - 1 / z) / ((TAU + DT) - TAU / z)            # backward Euler of s/(tau s + 1)
    phasor = amp * np.exp(1j * w * t)
    settled = t > 1.0
    assert_allclose(d1[settled], np.imag(phasor * h)[settled], atol=1e-9 * amp * w)
    assert_allclose(d2[settled], np.imag(phasor * h * h)[settled], atol=1e-9 * amp * w * w)


@pytest.mark.parametrize('stamps', STAMPS)
@pytest.mark.parametrize('period_s', [2.0, 8.0])
def test_sinusoid_matches_continuous_filter(stamps, period_s):
    w, amp = 2 * np.pi / period_s, 20.0
    t = STAMPS[stamps](1.5 * period_s)
    d1, d2 = run(t, amp * np.sin(w * t))
    h = 1j * w / (1 + 1j * w * TAU)
    phasor = amp * np.exp(1j * w * t)
    settled = t > 1.0
    assert np.max(np.abs(d1 - np.imag(phasor * h))[settled]) < 0.01 * amp * w
    assert np.max(np.abs(d2 - np.imag(phasor * h * h))[settled]) < 0.015 * amp * w * w


def test_documented_lag_of_the_2s_reference():
    # atan(w tau) per stage: 3.6 deg at 2 s period with tau = 0.02 s
    w = 2 * np.pi / 2.0
    assert math.degrees(math.atan(w * TAU)) == pytest.approx(3.6, abs=0.05)


@pytest.mark.parametrize('args', [(0.02, 0.002, 0.04, 3.0, -150.0), (0.0, 0.003, 1.0, 0.0, 0.0),
                                  (0.02, 0.0013, -7.5, 1.0e3, 2.0e5),
                                  (0.5, 1.0e-6, 1.0e-9, -2.5, 7.0)])
def test_compiled_equals_python_bit_for_bit(args):
    assert pseudo_diff(*args) == pseudo_diff.py_func(*args)


def test_compensator_differentiates_like_the_steps():
    t = jittered_stamps(0.5)
    x = 20.0 * np.sin(np.pi * t)
    comp = compensator()
    got = np.array([diffs(comp.update(tk, xk, xk)) for tk, xk in zip(t, x)])
    assert np.array_equal(got, np.column_stack(run(t, x)))


def test_first_sample_outputs_zero_without_fault():
    step = compensator().update(5.0, 12.0, 12.0)
    assert diffs(step) == (0.0, 0.0)
    assert not step.fault


BAD_STAMPS = {'repeated': lambda last: last, 'out of order': lambda last: last - 0.5,
              'nan': lambda last: math.nan, 'inf': lambda last: math.inf}


@pytest.mark.parametrize('bad', BAD_STAMPS)
def test_bad_stamps_hold_outputs_and_never_give_nan(bad):
    comp = compensator()
    t = even_stamps(1.0) + 0.002
    for ti in t:
        step = comp.update(ti, 4.0 * ti, 4.0 * ti)
    held = diffs(step)
    step = comp.update(BAD_STAMPS[bad](t[-1]), 123.0, 123.0)
    assert step.fault
    assert diffs(step) == held
    # The next good sample differentiates over the whole gap from the last valid one.
    step = comp.update(t[-1] + 0.004, 4.0 * (t[-1] + 0.004), 4.0 * (t[-1] + 0.004))
    d1, d2 = diffs(step)
    assert not step.fault
    assert np.isfinite(d1) and np.isfinite(d2)
    assert d1 == pytest.approx(4.0, rel=1e-9)


@pytest.mark.parametrize('nan_in', ['theta_d', 'theta'])
def test_nan_sample_holds(nan_in):
    comp = compensator()
    comp.update(0.0, 0.0, 0.0)
    held = diffs(comp.update(0.002, 0.02, 0.02))
    sample = {'theta_d': 0.04, 'theta': 0.04, nan_in: math.nan}
    step = comp.update(0.004, sample['theta_d'], sample['theta'])
    assert diffs(step) == held
    assert step.fault


def test_batch_with_per_element_stamps():
    comp = compensator(shape=(3,))
    comp.update(0.0, np.zeros(3), np.zeros(3))
    x = np.array([0.02, 5.0, 0.02])
    step = comp.update(np.array([0.002, 0.0, 0.004]), x, x)
    assert step.fault.tolist() == [False, True, False]
    assert_allclose(step.d1_deg_per_s, [0.02 / (TAU + 0.002), 0.0, 0.02 / (TAU + 0.004)])
    # a common scalar stamp again afterwards
    step = comp.update(0.006, np.full(3, 0.06), np.full(3, 0.06))
    assert not step.fault.any()
    # element 1: over the whole 6 ms gap
    assert step.d1_deg_per_s[1] == pytest.approx(0.06 / (TAU + 0.006))


def test_nan_element_is_rejected_alone():
    comp = compensator(shape=(2,))
    comp.update(0.0, np.zeros(2), np.zeros(2))
    step = comp.update(0.002, np.ones(2), np.array([1.0, np.nan]))
    assert step.fault.tolist() == [False, True]
    assert step.d1_deg_per_s[1] == 0.0
    assert step.d1_deg_per_s[0] == pytest.approx(1.0 / (TAU + 0.002))


def test_tau_zero_is_backward_difference_and_negative_tau_refused():
    t = np.array([0.0, 0.002, 0.005])
    d1, d2 = run(t, np.array([0.0, 1.0, 4.0]), tau=0.0)
    assert_allclose(d1, [0.0, 500.0, 1000.0])
    assert_allclose(d2, [0.0, 250000.0, 500.0 / 0.003])
    with pytest.raises(ValueError, match=r'pseudo_diff_tau_s \[s\]'):
        CompensatorConfig(pseudo_diff_tau_s=-0.01)
