"""Positional PID: hand-computed sequences and conditional integration (`pid` on floats);
invalid samples, batches and copies through its caller `PressureLoop`.

The validation tests of the removed `PidGains` and `PidLimits` are dropped: `pid` takes plain
floats, and the pressure loop's gains are validated by `PressureLoopGains`
(test/control/test_pressure_loop.py).
"""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.pid import pid
from dualpam_control.core.pressure_loop import PressureLoop, PressureLoopGains

INF = math.inf


class Loop:
    """`pid` with the I term and e(k-1) carried between samples; unbounded unless told."""

    def __init__(self, p, i=0.0, d=0.0, out=(-INF, INF), integral=(-INF, INF), i_term=0.0,
                 law=pid):
        self.gains, self.out, self.integral, self.law = (p, i, d), out, integral, law
        self.i_term, self.e_prev, self.has_prev = i_term, 0.0, False
        self.output = self.p_term = self.d_term = 0.0

    def update(self, e, dt):
        self.output, self.p_term, self.i_term, self.d_term = self.law(
            e, dt, self.i_term, self.e_prev, self.has_prev, *self.gains, *self.out,
            *self.integral)
        self.e_prev, self.has_prev = e, True
        return self.output


def test_hand_computed_sequence():
    loop = Loop(p=2.0, i=0.5, d=0.1)
    # k1: p 2*1 = 2, i 0.5*1*0.1 = 0.05, d 0 (first sample)           -> 2.05
    assert loop.update(1.0, 0.1) == pytest.approx(2.05)
    assert (loop.p_term, loop.i_term, loop.d_term) == pytest.approx((2.0, 0.05, 0.0))
    # k2: p 6, i 0.05 + 0.5*3*0.1 = 0.2, d 0.1*(3-1)/0.1 = 2              -> 8.2
    assert loop.update(3.0, 0.1) == pytest.approx(8.2)
    assert loop.d_term == pytest.approx(2.0)
    # k3: p -4, i 0.2 + 0.5*(-2)*0.2 = 0, d 0.1*(-2-3)/0.2 = -2.5        -> -6.5
    assert loop.update(-2.0, 0.2) == pytest.approx(-6.5)
    assert loop.i_term == pytest.approx(0.0, abs=1e-15)


def test_output_clamp_with_conditional_integration():
    loop = Loop(p=0.5, i=1.0, out=(-1.0, 1.0))
    for _ in range(10):
        # p term 5 saturates; the increment 1*10*0.1 = 1 pushes further out: I term frozen.
        assert loop.update(10.0, 0.1) == 1.0
    assert loop.i_term == 0.0
    # Error reverses: the output leaves the limit at once (p -0.05, i -0.01).
    assert loop.update(-0.1, 0.1) == pytest.approx(-0.06)
    # Below the lower limit with a negative increment: frozen.
    loop = Loop(p=0.5, i=1.0, out=(-1.0, 1.0), i_term=0.5)
    assert loop.update(-10.0, 0.1) == -1.0   # unclamped -5 + (0.5 - 1) = -5.5
    assert loop.i_term == 0.5
    # Saturated high by the I term while the error pulls back: integrated.
    loop = Loop(p=0.5, i=1.0, out=(-1.0, 1.0), i_term=3.0)
    assert loop.update(-0.5, 0.1) == 1.0     # unclamped -0.25 + (3 - 0.05) = 2.7
    assert loop.i_term == pytest.approx(2.95)


def test_integral_limits_bound_the_i_term():
    loop = Loop(p=0.0, i=1.0, integral=(-0.3, 0.3))
    for _ in range(10):
        loop.update(1.0, 0.1)
    assert loop.i_term == pytest.approx(0.3)
    assert loop.output == pytest.approx(0.3)
    loop.integral = (-0.1, 0.1)              # narrower bounds hold from the next sample on
    assert loop.update(0.0, 0.1) == pytest.approx(0.1)
    assert loop.i_term == pytest.approx(0.1)


def test_gain_swap_is_bumpless_through_the_integral():
    loop = Loop(p=1.0, i=2.0)
    for _ in range(5):
        loop.update(1.0, 0.1)
    assert loop.i_term == pytest.approx(1.0)              # 5 * 2 * 1 * 0.1
    loop.gains = (1.0, 20.0, 0.0)
    assert loop.update(0.0, 0.1) == pytest.approx(1.0)    # zero error: output = stored I term


@pytest.mark.parametrize('error, dt', [
    (1.0, 0.0), (1.0, -0.1), (1.0, math.nan), (1.0, math.inf), (math.nan, 0.1),
    (math.inf, 0.1), (-math.inf, 0.1)])
def test_invalid_sample_leaves_state_untouched(error, dt):
    # The pressure loop refuses the sample: centre volts (5 V), state held, fault.
    loop = PressureLoop(PressureLoopGains(p_v_per_kpa=1.0, i_v_per_kpa_s=1.0, d_v_s_per_kpa=0.1))
    assert loop.update(2.0, 0.0, 0.1) == pytest.approx(5.0 + 2.2)   # p 2, i 0.2, d 0
    before = (float(loop.i_term_v), float(loop.p_term_v), float(loop.d_term_v))
    assert loop.update(error, 0.0, dt) == 5.0
    assert loop.fault
    assert (float(loop.i_term_v), float(loop.p_term_v), float(loop.d_term_v)) == before
    # The next valid sample continues as if the bad one never came: d uses e_prev = 2.
    assert loop.update(3.0, 0.0, 0.1) == pytest.approx(5.0 + 3.0 + 0.5 + 1.0)
    assert not loop.fault
    assert loop.d_term_v == pytest.approx(0.1 * (3.0 - 2.0) / 0.1)


def test_batch_masks_only_the_invalid_elements():
    loop = PressureLoop(PressureLoopGains(p_v_per_kpa=1.0, i_v_per_kpa_s=1.0), shape=(3,))
    loop.update(1.0, 0.0, 0.1)
    volts = loop.update(np.array([1.0, np.nan, 1.0]), 0.0, np.array([0.1, 0.1, 0.0]))
    assert loop.fault.tolist() == [False, True, True]
    assert_allclose(volts, [5.0 + 1.2, 5.0, 5.0])
    assert_allclose(loop.i_term_v, [0.2, 0.1, 0.1])


def test_returned_output_is_a_copy():
    loop = PressureLoop(PressureLoopGains(p_v_per_kpa=1.0, i_v_per_kpa_s=0.0))
    volts = loop.update(np.float64(1.0), 0.0, 0.1)
    volts[...] = 99.0
    assert loop.volts == 6.0


def test_caller_validation():
    with pytest.raises(TypeError):
        PressureLoop().gains = (1.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        PressureLoop(shape=(2,)).update(np.ones(3), 0.0, 0.1)


@pytest.mark.parametrize('args', [
    # e, dt, i_term, e_prev, has_prev, p, i, d, out_min, out_max, int_min, int_max
    (1.3, 0.1, 0.07, -0.4, True, 2.0, 0.5, 0.1, -INF, INF, -INF, INF),
    (1.3, 0.1, 0.07, -0.4, False, 2.0, 0.5, 0.1, -INF, INF, -INF, INF),
    (10.0, 0.1, 0.0, 10.0, True, 0.5, 1.0, 0.0, -1.0, 1.0, -1.0, 1.0),
    (-0.5, 0.1, 3.0, 0.2, True, 0.5, 1.0, 0.0, -1.0, 1.0, -INF, INF),
    (1.0, 0.002, 0.29, 0.7, True, 0.0, 300.0, 0.03, -5.0, 5.0, -0.3, 0.3),
])
def test_compiled_equals_python_bit_for_bit(args):
    got, want = pid(*args), pid.py_func(*args)
    assert [float(x).hex() for x in got] == [float(x).hex() for x in want]
