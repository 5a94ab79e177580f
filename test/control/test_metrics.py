"""Metrics on known error signals, central-period and window masks, gain amplification."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.evaluation.metrics import (
    Metrics,
    central_periods_mask,
    gain_amplification,
    score,
    tracking_error,
    window_mask,
)

T = 0.002


def test_sinusoidal_error_over_whole_periods():
    # e = A sin: MAE 2A/pi, RMSE A/sqrt 2, Var A^2/2, e_max A, e_min -A
    amp = 3.0
    t = np.arange(20000) * T                        # 5 periods of 8 s
    m = Metrics.from_error(amp * np.sin(2 * np.pi * t / 8.0))
    assert m.mae_deg == pytest.approx(2 * amp / math.pi, rel=1e-6)
    assert m.rmse_deg == pytest.approx(amp / math.sqrt(2), rel=1e-9)
    assert m.var_deg2 == pytest.approx(amp ** 2 / 2, rel=1e-9)
    assert m.e_max_deg == pytest.approx(amp, rel=1e-9)
    assert m.e_min_deg == pytest.approx(-amp, rel=1e-9)


def test_offset_error_variance_is_population_variance():
    # e = c + A sin: mean c, Var A^2/2 (ddof 0), RMSE sqrt(c^2 + A^2/2)
    t = np.arange(4000) * T
    e = 1.5 + 2.0 * np.sin(2 * np.pi * t / 8.0)
    m = Metrics.from_error(e[:4000])
    assert m.var_deg2 == pytest.approx(2.0, rel=1e-9)
    assert m.rmse_deg == pytest.approx(math.sqrt(1.5 ** 2 + 2.0), rel=1e-9)
    short = np.array([1.0, 2.0, 4.0])
    assert Metrics.from_error(short).var_deg2 == pytest.approx(np.var(short, ddof=0))
    assert Metrics.from_error(short).mae_deg == pytest.approx(7.0 / 3.0)


def test_central_periods_mask_selects_the_central_five():
    t = np.arange(28000) * T                        # 7 periods of 8 s at 500 Hz
    mask = central_periods_mask(t, 8.0)
    assert mask.sum() == 20000
    assert t[mask][0] == pytest.approx(8.0) and t[mask][-1] == pytest.approx(47.998)


def test_mask_and_score_ignore_samples_outside():
    t = np.arange(28000) * T
    theta_d = 30 + 20 * np.sin(2 * np.pi * t / 8.0)
    theta = theta_d - 1.0
    theta[:100] = np.nan                            # outside the mask: ignored
    theta[-100:] += 50.0
    m = score(theta_d, theta, central_periods_mask(t, 8.0))
    assert (m.mae_deg, m.rmse_deg, m.e_max_deg, m.e_min_deg) == pytest.approx((1, 1, 1, 1))
    assert m.var_deg2 == pytest.approx(0.0, abs=1e-18)
    theta[5000] = np.nan                            # inside: the run is not scorable
    assert math.isnan(score(theta_d, theta, central_periods_mask(t, 8.0)).rmse_deg)


def test_batch_of_runs_gives_arrays():
    t = np.arange(1000) * T
    e = np.stack([np.full(1000, 1.0), np.linspace(-2.0, 2.0, 1000)])
    m = Metrics.from_error(e, window_mask(t, 0.0, 1.0))      # the first 500 samples
    assert m.mae_deg.shape == (2,)
    assert_allclose(m.e_max_deg, [1.0, -2.0 + 4.0 * 499 / 999])
    assert_allclose(m.e_min_deg, [1.0, -2.0])
    assert set(m.as_dict()) == {'mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg', 'var_deg2'}


def test_window_mask_is_half_open_and_validated():
    t = np.arange(10) * 0.1
    assert window_mask(t, 0.2, 0.5).tolist() == [False, False, True, True, True] + [False] * 5
    with pytest.raises(ValueError, match='start_s'):
        window_mask(t, 0.5, 0.5)
    with pytest.raises(ValueError, match='total_periods'):
        central_periods_mask(t, 8.0, total_periods=2, skip=1)
    with pytest.raises(ValueError, match='no sample'):
        Metrics.from_error(np.ones(10), np.zeros(10, dtype=bool))


def test_tracking_error_sign_and_gain_amplification():
    assert tracking_error(30.0, 28.0) == 2.0                 # e = theta_d - theta
    assert_allclose(gain_amplification([0.08, 0.16, 0.2], 0.08), [1.0, 2.0, 2.5])
    with pytest.raises(ValueError, match='kp0_kpa_per_deg'):
        gain_amplification([0.1], 0.0)
