"""Property tests (hypothesis): K_P >= K_P(0), finite outputs, NaN samples change nothing,
the compiled adaptive law equals its Python version.

Domain of "every finite input": angles and pressures within +-1e9 (deg, kPa), stamps moving
by -10 .. +10 ms per sample (so repeated and out-of-order stamps occur), dt of the pressure
loop within -1 .. +1 s.  Beyond ~1e150 products overflow; no sensor produces such numbers.
"""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

from dualpam_control.core.adaptive_gain import AdaptiveGainParams, adaptive_gain
from dualpam_control.core.compensator import Compensator, CompensatorConfig
from dualpam_control.core.outer_loop import PressureLimits
from dualpam_control.core.pressure_loop import PressureLoop

SETTINGS = settings(max_examples=60, deadline=None)
BIG = st.floats(-1e9, 1e9, allow_nan=False)
ANGLE = st.floats(-90.0, 150.0, allow_nan=False)
STEP = st.floats(-0.01, 0.01, allow_nan=False)
METHOD = st.sampled_from(['pid', 'pid_ff', 'pid_af'])
LAWS = st.sampled_from([AdaptiveGainParams().vector(0.002),
                        AdaptiveGainParams.paper().vector(0.002)])


@SETTINGS
@given(st.lists(st.tuples(BIG, BIG, BIG), min_size=1, max_size=50))
def test_adaptive_gain_never_below_kp0(samples):
    kp, law = 0.08, AdaptiveGainParams().vector(0.002)
    for theta_d, d1, d2 in samples:
        kp = adaptive_gain(kp, 0.08, theta_d, d1, d2, law)
        assert math.isfinite(kp) and kp >= 0.08


@SETTINGS
@given(LAWS, st.floats(0.08, 1.0), st.lists(st.tuples(BIG, BIG, BIG), min_size=1, max_size=20))
def test_compiled_adaptive_gain_equals_python_bit_for_bit(law, kp, samples):
    py_kp = kp
    for theta_d, d1, d2 in samples:
        kp = adaptive_gain(kp, 0.08, theta_d, d1, d2, law)
        py_kp = adaptive_gain.py_func(py_kp, 0.08, theta_d, d1, d2, law)
        assert kp.hex() == py_kp.hex()


@SETTINGS
@given(METHOD, st.lists(st.tuples(STEP, BIG, BIG, BIG, BIG), min_size=1, max_size=50))
def test_cascade_outputs_finite_for_finite_inputs(method, samples):
    comp = Compensator(CompensatorConfig(method=method))
    inner = PressureLoop(shape=(2,))
    t = 0.0
    for dt, theta_d, theta, p_a, p_b in samples:
        t += dt
        step = comp.update(t, theta_d, theta)
        for value in step:
            assert np.all(np.isfinite(value))
        assert np.all(step.kp_kpa_per_deg >= 0.08)
        lim = comp.limits
        assert np.all((step.p_ref_kpa >= lim.p_min_kpa) & (step.p_ref_kpa <= lim.p_max_kpa))
        volts = inner.update(step.p_ref_kpa, np.array([p_a, p_b]), max(dt, 0.0) * 100)
        assert np.all((volts >= 0.0) & (volts <= 10.0))


def run_compensator(method, samples):
    comp = Compensator(CompensatorConfig(method=method), limits=PressureLimits(0.0, 600.0),
                       p_start_kpa=(300.0, 300.0))
    return [comp.update(*sample) for sample in samples]


@SETTINGS
@given(METHOD,
       st.lists(st.tuples(st.floats(0.001, 0.003), ANGLE, ANGLE), min_size=2, max_size=60),
       st.data())
def test_nan_sample_never_corrupts_compensator_state(method, clean, data):
    t = np.cumsum([c[0] for c in clean])
    samples = [(ti, c[1], c[2]) for ti, c in zip(t, clean)]
    # Insert bad samples (NaN in one field, or a repeated stamp) before random positions.
    positions = data.draw(st.lists(st.integers(1, len(samples) - 1), max_size=5, unique=True))
    dirty, is_bad = [], []
    for k, sample in enumerate(samples):
        if k in positions:
            which = data.draw(st.integers(0, 3))
            bad = list(sample)
            if which == 3:
                bad[0] = samples[k - 1][0]                   # repeated stamp
            else:
                bad[which] = math.nan
            dirty.append(tuple(bad))
            is_bad.append(True)
        dirty.append(sample)
        is_bad.append(False)
    expected = run_compensator(method, samples)
    got = [s for s, bad in zip(run_compensator(method, dirty), is_bad) if not bad]
    rejected = [s for s, bad in zip(run_compensator(method, dirty), is_bad) if bad]
    assert all(bool(s.fault) for s in rejected)
    for g, e in zip(got, expected):
        for field in ('p_ref_kpa', 'kp_kpa_per_deg', 'd1_deg_per_s', 'd2_deg_per_s2',
                      'dp_fb_kpa', 'dp_ff_kpa'):
            assert_array_equal(getattr(g, field), getattr(e, field))


@SETTINGS
@given(st.lists(st.tuples(st.floats(-100.0, 700.0), st.floats(-100.0, 700.0)),
                min_size=1, max_size=40),
       st.lists(st.integers(0, 39), max_size=5, unique=True))
def test_nan_sample_never_corrupts_pressure_loop_state(clean, positions):
    def run(samples):
        loop = PressureLoop()
        return [float(loop.update(p_ref, p, 0.002)) for p_ref, p in samples]
    dirty, is_bad = [], []
    for k, sample in enumerate(clean):
        if k in positions:
            dirty.append((math.nan, sample[1]) if k % 2 else (sample[0], math.inf))
            is_bad.append(True)
        dirty.append(sample)
        is_bad.append(False)
    out = run(dirty)
    assert [v for v, bad in zip(out, is_bad) if bad] == [5.0] * sum(is_bad)
    assert [v for v, bad in zip(out, is_bad) if not bad] == run(clean)
