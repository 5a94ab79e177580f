"""Inner pressure loop: hand-computed volts, sign, clamping, anti-windup, invalid samples."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.pressure_loop import PressureLoop, PressureLoopGains


def test_hand_computed_volts_with_paper_gains():
    loop = PressureLoop()                                # P 0.04 V/kPa, I 2e-6 V/(kPa*s)
    # error 10 kPa: 5 + 0.04*10 + 2e-6*10*0.002 = 5.40000004 V
    assert loop.update(100.0, 90.0, 0.002) == pytest.approx(5.40000004, rel=1e-14)
    # error 20 kPa: I term 4e-8 + 8e-8 = 1.2e-7 V
    assert loop.update(100.0, 80.0, 0.002) == pytest.approx(5.80000012, rel=1e-14)
    assert loop.p_term_v == pytest.approx(0.8)
    assert loop.i_term_v == pytest.approx(1.2e-7)
    assert loop.d_term_v == 0.0


def test_above_centre_pressurises_below_exhausts():
    loop = PressureLoop(shape=(2,))
    volts = loop.update(np.array([200.0, 100.0]), np.array([100.0, 200.0]), 0.002)
    assert volts[0] > 5.0 > volts[1]


def test_output_clamped_to_0_10_volts():
    loop = PressureLoop(shape=(2,))
    assert_allclose(loop.update(np.array([1000.0, 0.0]), np.array([0.0, 1000.0]), 0.002),
                    [10.0, 0.0])


def test_no_windup_while_saturated():
    loop = PressureLoop(PressureLoopGains(p_v_per_kpa=0.04, i_v_per_kpa_s=1.0))
    for _ in range(1000):
        assert loop.update(500.0, 0.0, 0.002) == 10.0    # 20 V asked, 10 V given
    assert loop.i_term_v == 0.0                          # frozen all along
    # Reversal: leaves the limit at once, 5 + 0.04*(-10) + 1*(-10)*0.002 = 4.58 V
    assert loop.update(0.0, 10.0, 0.002) == pytest.approx(4.58)


@pytest.mark.parametrize('p_ref, p, dt', [
    (math.nan, 0.0, 0.002), (100.0, math.inf, 0.002), (100.0, 0.0, 0.0), (100.0, 0.0, -1.0),
    (100.0, 0.0, math.nan)])
def test_invalid_sample_commands_centre_and_keeps_state(p_ref, p, dt):
    loop = PressureLoop(PressureLoopGains(p_v_per_kpa=0.01, i_v_per_kpa_s=1.0))
    loop.update(100.0, 90.0, 0.002)                      # I term 0.02 V
    assert loop.update(p_ref, p, dt) == 5.0
    assert loop.fault
    assert loop.i_term_v == pytest.approx(0.02)
    # next valid sample as if the bad one never came: I 0.04, P 0.1
    assert loop.update(100.0, 90.0, 0.002) == pytest.approx(5.14)
    assert not loop.fault


def test_batch_of_runs_and_sides():
    loop = PressureLoop(shape=(3, 2))
    p = np.full((3, 2), 50.0)
    p[1, 0] = np.nan
    volts = loop.update(np.full((3, 2), 60.0), p, 0.002)
    assert volts.shape == (3, 2)
    assert volts[1, 0] == 5.0 and loop.fault[1, 0] and loop.fault.sum() == 1
    assert_allclose(volts[0], 5.4 + 2e-6 * 10 * 0.002)


def test_gains_swap_and_validation():
    loop = PressureLoop()
    loop.gains = PressureLoopGains(p_v_per_kpa=0.1, i_v_per_kpa_s=0.0)
    assert loop.update(10.0, 0.0, 0.002) == pytest.approx(6.0)
    with pytest.raises(ValueError, match=r'p_v_per_kpa \[V/kPa\]'):
        PressureLoopGains(p_v_per_kpa=-0.1)
    with pytest.raises(ValueError, match='i_v_per_kpa_s'):
        PressureLoopGains(i_v_per_kpa_s=float('nan'))
    with pytest.raises(ValueError, match='centre_v'):
        PressureLoop(centre_v=10.0)
    with pytest.raises(TypeError):
        loop.gains = (0.1, 0.0, 0.0)
    assert PressureLoopGains.paper() == PressureLoopGains(0.04, 2.0e-6, 0.0)


def test_reset_commands_centre():
    loop = PressureLoop()
    loop.update(100.0, 0.0, 0.002)
    loop.reset()
    assert loop.volts == 5.0 and loop.i_term_v == 0.0
