"""The accumulating outer loop: gain reading, hand-computed steps, mirroring, anti-windup
(`outer_loop` on floats, both sides), start pressures, batches, invalid elements (`Compensator`).
"""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.compensator import Compensator, CompensatorConfig
from dualpam_control.core.outer_loop import OuterGains, PressureLimits, outer_loop

T = 0.002
NO_I_NO_FF = OuterGains(kp0_kpa_per_deg=0.08, ki_kpa_per_deg_s=0.0, kff_kpa_s_per_deg=0.0)


class Sides:
    """A's and B's `outer_loop` (signs +1, -1) with P_d, S and e(k-1) carried between samples."""

    def __init__(self, gains=OuterGains(), limits=PressureLimits(), p_start=(100.0, 100.0),
                 law=outer_loop):
        self.consts = (gains.ki_kpa_per_deg_s * T, gains.kd_kpa_s_per_deg / T,
                       gains.kff_kpa_s_per_deg, limits.p_min_kpa, limits.p_max_kpa)
        self.law, self.p, self.error_sum = law, list(p_start), [0.0, 0.0]
        self.dp_fb, self.dp_ff = [0.0, 0.0], [0.0, 0.0]
        self.e_prev, self.has_prev = 0.0, False

    def update(self, e, kp, d1, feedforward=True):
        for side, sign in enumerate((1.0, -1.0)):
            self.p[side], self.error_sum[side], self.dp_fb[side], self.dp_ff[side] = self.law(
                self.p[side], self.error_sum[side], e, self.e_prev, self.has_prev, kp, d1, sign,
                feedforward, *self.consts)
        self.e_prev, self.has_prev = e, True
        return list(self.p)


def test_reading_of_kp_40_kpa_per_s_per_deg():
    loop = Sides(NO_I_NO_FF)
    for _ in range(500):                            # 1 s at 500 Hz, 1 deg error
        loop.update(1.0, 0.08, 0.0)
    assert_allclose(loop.p, [140.0, 60.0], rtol=1e-12)   # A +40 kPa, B mirrored -40 kPa


def test_reading_of_kff_78_kpa_per_s():
    loop = Sides(OuterGains(ki_kpa_per_deg_s=0.0, kff_kpa_s_per_deg=0.01), p_start=(100.0, 200.0))
    d1 = 2 * np.pi * 20 / 8                           # 15.7 deg/s: 20 deg amplitude, 8 s period
    for _ in range(500):
        loop.update(0.0, 0.08, d1)
    assert loop.p[0] - 100.0 == pytest.approx(78.54, abs=0.01)
    assert loop.p[1] - 200.0 == pytest.approx(-78.54, abs=0.01)


def test_hand_computed_steps_with_i_and_ff():
    # K_I T = 2e-5 * 0.002 = 4e-8 kPa/deg per sample, K_ff = 0.01.
    loop = Sides()
    # k1: e 1, K_P 0.08, d1 10: S 1, dP_fb 0.08 + 4e-8, dP_ff 0.1
    p = loop.update(1.0, 0.08, 10.0)
    assert_allclose(loop.dp_fb, [0.08000004, -0.08000004], rtol=1e-12)
    assert_allclose(loop.dp_ff, [0.1, -0.1], rtol=1e-12)
    assert_allclose(p, [100.18000004, 99.81999996], rtol=1e-14)
    # k2: e 2, K_P 0.09, d1 12: S 3, dP_fb 0.18 + 1.2e-7, dP_ff 0.12
    p = loop.update(2.0, 0.09, 12.0)
    assert_allclose(p, [100.48000016, 99.51999984], rtol=1e-14)
    # k3: e -0.5, K_P 0.1, d1 14: S 2.5, dP_fb -0.05 + 1e-7, dP_ff 0.14
    p = loop.update(-0.5, 0.1, 14.0)
    assert_allclose(p, [100.57000026, 99.42999974], rtol=1e-14)
    assert_allclose(loop.error_sum, [2.5, 2.5])


def test_derivative_term_per_sample():
    # K_D 0.001 kPa*s/deg / T = 0.5 kPa/deg per sample; no kick on the first sample.
    loop = Sides(OuterGains(kp0_kpa_per_deg=0.08, ki_kpa_per_deg_s=0.0, kd_kpa_s_per_deg=0.001,
                            kff_kpa_s_per_deg=0.0))
    loop.update(1.0, 0.08, 0.0)
    assert_allclose(loop.dp_fb, [0.08, -0.08])
    loop.update(3.0, 0.08, 0.0)
    assert_allclose(loop.dp_fb, [0.24 + 1.0, -1.24])


def test_feedforward_off_gives_zero_dp_ff():
    loop = Sides()
    loop.update(0.0, 0.08, 50.0, feedforward=False)
    assert loop.dp_ff == [0.0, 0.0]
    assert_allclose(loop.p, [100.0, 100.0])


def test_clamped_without_winding_up():
    # K_I large enough to see: 10 kPa/(deg*s) * T = 0.02 kPa/deg per sample.
    gains = OuterGains(kp0_kpa_per_deg=0.08, ki_kpa_per_deg_s=10.0, kff_kpa_s_per_deg=0.01)
    loop = Sides(gains, PressureLimits(0.0, 200.0), p_start=(199.5, 0.5))
    # e = 10: A unclamped 199.5 + 0.8 + 0.2 = 200.5 -> 200; B 0.5 - 1.0 -> 0.  Both frozen.
    for _ in range(1000):
        assert loop.update(10.0, 0.08, 0.0) == [200.0, 0.0]   # never past the limits
    assert loop.error_sum == [0.0, 0.0]                         # no wind-up while clamped
    # First reversed sample leaves the limits at once: S -1, dP_fb_A = -0.08 - 0.02.
    assert_allclose(loop.update(-1.0, 0.08, 0.0), [199.9, 0.1], rtol=1e-12)


def test_integration_continues_when_it_pulls_away_from_the_limit():
    gains = OuterGains(kp0_kpa_per_deg=0.08, ki_kpa_per_deg_s=10.0, kff_kpa_s_per_deg=0.01)
    loop = Sides(gains, PressureLimits(0.0, 200.0), p_start=(199.9, 100.0))
    # Feedforward pushes A over the top (199.9 - 0.08 - 0.02 + 1.0 = 200.8) while e < 0:
    # the integral increment points back into range, so S takes e.
    assert loop.update(-1.0, 0.08, 100.0)[0] == 200.0
    assert_allclose(loop.error_sum, [-1.0, -1.0])


def test_mirroring_for_any_sequence_inside_the_limits():
    rng = np.random.default_rng(3)
    loop = Sides(limits=PressureLimits(-1e6, 1e6), p_start=(250.0, 250.0))
    for _ in range(200):
        p = loop.update(rng.normal(0, 5), 0.08 + rng.uniform(0, 0.1), rng.normal(0, 20))
        assert p[0] - 250.0 == pytest.approx(-(p[1] - 250.0), rel=1e-9, abs=1e-9)


def test_batch_shape_and_invalid_elements():
    # Method pid: K_P = K_P(0) = 0.08, no feedforward; e = theta_d - theta with theta = 0.
    comp = Compensator(CompensatorConfig(method='pid', outer=NO_I_NO_FF),
                       p_start_kpa=(100.0, 100.0), shape=(3,))
    step = comp.update(0.0, np.array([1.0, np.nan, 2.0]), 0.0)
    assert step.p_ref_kpa.shape == (3, 2)
    assert_allclose(step.p_ref_kpa, [[100.08, 99.92], [100.0, 100.0], [100.16, 99.84]])
    assert_allclose(step.dp_fb_kpa[1], [0.0, 0.0])
    assert step.fault.tolist() == [False, True, False]
    # Element 2's stamp does not advance: rejected, held; element 1 takes its first sample.
    step = comp.update(np.array([0.002, 0.002, 0.0]), 1.0, 0.0)
    assert_allclose(step.p_ref_kpa, [[100.16, 99.84], [100.08, 99.92], [100.16, 99.84]])
    assert step.fault.tolist() == [False, False, True]
    with pytest.raises(ValueError):
        comp.update(0.004, np.ones(4), 0.0)


def test_start_pressures_per_run_and_clipped_into_limits():
    comp = Compensator(limits=PressureLimits(0.0, 500.0),
                       p_start_kpa=[[10.0, 20.0], [900.0, -5.0]], shape=(2,))
    assert_allclose(comp.p_ref_kpa, [[10.0, 20.0], [500.0, 0.0]])
    comp.update(0.0, 30.0, 29.0)                     # e = 1; run 1 sits at both limits,
    assert_allclose(comp.error_sum_deg, [[1.0, 1.0], [0.0, 0.0]])   # so its S stays frozen
    comp.reset()
    assert_allclose(comp.p_ref_kpa, [[10.0, 20.0], [500.0, 0.0]])
    assert_allclose(comp.error_sum_deg, [[0.0, 0.0], [0.0, 0.0]])
    comp.reset(p_start_kpa=(30.0, 40.0))
    assert_allclose(comp.p_ref_kpa, [[30.0, 40.0], [30.0, 40.0]])


@pytest.mark.parametrize('kwargs, match', [
    ({'kp0_kpa_per_deg': 0.0}, r'kp0_kpa_per_deg \[kPa/deg\]'),
    ({'ki_kpa_per_deg_s': -1.0}, r'ki_kpa_per_deg_s'),
    ({'kff_kpa_s_per_deg': float('nan')}, r'kff_kpa_s_per_deg'),
    ({'kd_kpa_s_per_deg': float('inf')}, r'kd_kpa_s_per_deg'),
])
def test_gains_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OuterGains(**kwargs)


def test_limits_validated_and_paper_defaults():
    with pytest.raises(ValueError, match='p_min_kpa'):
        PressureLimits(100.0, 100.0)
    assert OuterGains.paper() == OuterGains(0.08, 2.0e-5, 0.0, 0.01)
    with pytest.raises(ValueError, match='p_start_kpa'):
        Compensator(p_start_kpa=(float('nan'), 0.0))


@pytest.mark.parametrize('args', [
    # p, s, e, e_prev, has_prev, kp, d1, sign, feedforward, ki_t, kd_over_t, kff, p_min, p_max
    (100.0, 0.3, 1.7, -0.4, True, 0.093, 12.5, 1.0, True, 4e-8, 0.5, 0.01, 0.0, 700.0),
    (100.0, 0.3, 1.7, -0.4, False, 0.093, 12.5, -1.0, False, 4e-8, 0.5, 0.01, 0.0, 700.0),
    (199.5, 0.0, 10.0, 10.0, True, 0.08, 0.0, 1.0, True, 0.02, 0.0, 0.01, 0.0, 200.0),
    (0.5, 2.0, 10.0, 3.0, True, 0.08, 0.0, -1.0, True, 0.02, 0.0, 0.01, 0.0, 200.0),
    (199.9, -3.0, -1.0, 0.0, True, 0.08, 100.0, 1.0, True, 0.02, 0.0, 0.01, 0.0, 200.0),
])
def test_compiled_equals_python_bit_for_bit(args):
    got, want = outer_loop(*args), outer_loop.py_func(*args)
    assert [float(x).hex() for x in got] == [float(x).hex() for x in want]
