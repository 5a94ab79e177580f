"""The evaluation layer: a run record, its reference's periods, the one scoring window, bands.

Expectations are hand-computed from the rules (paper Sec. IV: 7 periods played, the central 5
scored; a demonstration played three times, the middle play scored).
"""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.compensator import Method
from dualpam_control.core.references import Compound, Sinusoid, TableReference, repeated
from dualpam_control.evaluation.band_plots import band
from dualpam_control.evaluation.reference_info import (
    ReferenceInfo,
    describe_reference,
    recorded_reference,
    reference_from_params,
)
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_control.evaluation.scoring import (
    ScoringError,
    score_record,
    scoring_window,
)

T = 0.002


def test_periods_of_the_references():
    sine = describe_reference(Sinusoid(30.0, 20.0, 8.0, 7))
    assert (sine.period_s, sine.periods) == (8.0, 7)
    assert sine.params == {'kind': 'sinusoid', 'center_deg': 30.0, 'amplitude_deg': 20.0,
                           'period_s': 8.0, 'cycles': 7}
    assert sine.description == 'sinusoid 20 deg, 8 s about 30 deg, 7 cycles'
    # a periodic reference played 3 times: its own period, 3 x 7 periods
    again = describe_reference(repeated(Sinusoid(30.0, 20.0, 8.0, 7), 3))
    assert (again.period_s, again.periods, again.params['repeats']) == (8.0, 21, 3)
    # a non-periodic one played 3 times: one play is the period
    compound = describe_reference(repeated(Compound(duration_s=10.0), 3))
    assert (compound.period_s, compound.periods) == (10.0, 3)
    assert compound.description.endswith('played 3 times')
    for alone in (Compound(duration_s=10.0), TableReference([0.0, 1.0], [0.0, 1.0])):
        info = describe_reference(alone)
        assert (info.period_s, info.periods) == (None, None)
    with pytest.raises(TypeError):
        sine.params['cycles'] = 3                               # metadata is read-only


def test_recorded_reference_parameters_rebuild_the_reference():
    """The ``reference`` node's parameters (as a bag records them) give the same periods as
    the generator itself; the recorded parameters are kept as they were."""
    sine = recorded_reference({'kind': 'sinusoid', 'period_s': 0.4, 'cycles': 7, 'x': 'y'})
    assert (sine.period_s, sine.periods) == (0.4, 7)
    assert sine.description == 'sinusoid 20 deg, 0.4 s about 30 deg, 7 cycles'  # defaults
    assert dict(sine.params) == {'kind': 'sinusoid', 'period_s': 0.4, 'cycles': 7, 'x': 'y'}
    played = recorded_reference({'kind': 'compound', 'compound_duration_s': 10.0, 'repeats': 3})
    assert (played.period_s, played.periods) == (10.0, 3)
    again = recorded_reference({'kind': 'sinusoid', 'period_s': 2.0, 'cycles': 7, 'repeats': 3})
    assert (again.period_s, again.periods) == (2.0, 21)
    for params in ({}, {'kind': 'table', 'table_csv': ''}, {'kind': 'sinusoid', 'cycles': 0}):
        assert reference_from_params(params) is None
        assert recorded_reference(params).period_s is None


def test_the_scoring_window_rule():
    sine = describe_reference(Sinusoid(30.0, 20.0, 8.0, 7))
    w = scoring_window(sine)
    assert (w.start_s, w.end_s, w.description) == (8.0, 48.0, 'periods 2-6 of 7 x 8 s')
    w = scoring_window(sine, skip_periods=2)
    assert (w.start_s, w.end_s) == (16.0, 40.0)
    w = scoring_window(sine, window_s=(1.0, 3.0))               # explicit window wins
    assert (w.start_s, w.end_s, w.description, w.period_s) == (1.0, 3.0, 'window 1-3 s', None)
    w = scoring_window(sine, period_s=2.0)                      # a period alone: 7 periods
    assert (w.start_s, w.end_s) == (2.0, 12.0)
    w = scoring_window(sine, period_s=2.0, total_periods=4)
    assert (w.start_s, w.end_s) == (2.0, 6.0)
    middle = scoring_window(describe_reference(repeated(Compound(duration_s=10.0), 3)))
    assert (middle.start_s, middle.end_s) == (10.0, 20.0)      # the middle play
    with pytest.raises(ScoringError, match='no reference period'):
        scoring_window(ReferenceInfo())
    with pytest.raises(ValueError, match='total_periods - 2\\*skip'):
        scoring_window(describe_reference(Sinusoid(30.0, 20.0, 8.0, 2)))
    with pytest.raises(ValueError, match='start_s'):
        scoring_window(sine, window_s=(3.0, 1.0))


def _record(n_periods=7, period=0.4, **kw):
    """theta_d a sinusoid, e = +1 deg in the first half of each period and -1 in the second,
    +50 deg outside the central periods."""
    k = np.arange(round(n_periods * period / T) + 1)
    t = k * T
    n_per = round(period / T)
    e = np.where(k % n_per < n_per // 2, 1.0, -1.0)
    e[(t < period - 1e-9) | (t >= (n_periods - 1) * period - 1e-9)] = 50.0
    theta_d = 30 + 20 * np.sin(2 * np.pi * t / period)
    ref = describe_reference(Sinusoid(30.0, 20.0, period, n_periods))
    return RunRecord(t_s=t, theta_d_deg=theta_d, theta_deg=theta_d - e, reference=ref, **kw)


def test_score_record_over_the_central_periods_by_hand():
    kp = np.linspace(1.0, 3.0, round(7 * 0.4 / T) + 1)
    scored = score_record(_record(kp_amplification=kp))
    m = scored.metrics
    assert (m.mae_deg, m.rmse_deg, m.e_max_deg, m.e_min_deg) == pytest.approx((1, 1, 1, -1))
    assert m.var_deg2 == pytest.approx(1.0)
    assert scored.mask.sum() == 5 * 200
    # the largest gain inside [0.4, 2.4) s: the last scored sample, t = 2.398 s
    assert scored.kp_amplification_max == pytest.approx(1.0 + 2.0 * 1199 / 1400)
    assert math.isnan(score_record(_record()).kp_amplification_max)
    # the record's own window wins over the reference's periods
    wide = score_record(_record(window_s=(0.0, 2.8)))
    assert wide.metrics.e_max_deg == 50.0 and wide.window.description == 'window 0-2.8 s'


def test_a_run_short_of_its_periods_is_refused():
    full = _record()
    cut = RunRecord(t_s=full.t_s[:1000], theta_d_deg=full.theta_d_deg[:1000],
                    theta_deg=full.theta_deg[:1000], reference=full.reference)
    with pytest.raises(ScoringError, match='the run lasts 2 s, shorter than the scored '
                                           'periods \\(up to 2.4 s\\)'):
        score_record(cut)
    early = RunRecord(t_s=full.t_s[:100], theta_d_deg=full.theta_d_deg[:100],
                      theta_deg=full.theta_deg[:100], reference=full.reference)
    with pytest.raises(ScoringError, match='no sample inside periods 1-6 of 0.4 s'):
        score_record(early)
    with pytest.raises(ValueError, match='no reference angle'):
        score_record(RunRecord(t_s=full.t_s, theta_deg=full.theta_deg,
                               reference=full.reference, source='open loop'))


def test_record_checks_shapes_and_normalises_metadata():
    t = np.arange(5) * T
    rec = RunRecord(t_s=t, theta_deg=np.zeros(5), p_kpa=np.zeros((5, 2)), method='pid_ff',
                    window_s=(0, 1))
    assert rec.method is Method.PID_FF and rec.method_label == 'PID+FF'
    assert rec.window_s == (0.0, 1.0) and rec.theta_d_deg is None
    assert RunRecord(t_s=t, theta_deg=np.zeros(5)).method_label == ''
    with pytest.raises(ValueError, match='p_kpa must have shape \\(5, 2\\)'):
        RunRecord(t_s=t, theta_deg=np.zeros(5), p_kpa=np.zeros(5))
    with pytest.raises(ValueError, match='theta_deg must have shape \\(5,\\)'):
        RunRecord(t_s=t, theta_deg=np.zeros(4))
    with pytest.raises(ValueError, match='window_s'):
        RunRecord(t_s=t, theta_deg=np.zeros(5), window_s=(1.0, 1.0))
    with pytest.raises(ValueError):
        RunRecord(t_s=t, theta_deg=np.zeros(5), method='pd')


def test_band_interpolates_each_run_onto_the_common_time_axis():
    # two runs on different grids: theta = t and theta = 2 t + 1 (linear: exact interpolation)
    a = RunRecord(t_s=np.arange(11) * 0.1, theta_deg=np.arange(11) * 0.1)
    b = RunRecord(t_s=np.arange(0, 1.01, 0.25), theta_deg=2 * np.arange(0, 1.01, 0.25) + 1,
                  kp_amplification=np.ones(5))
    grid = np.array([0.0, 0.3, 0.55, 1.0])
    mean, lo, hi = band([a, b], lambda r: r.theta_deg, grid)
    assert_allclose(lo, grid)
    assert_allclose(hi, 2 * grid + 1)
    assert_allclose(mean, (3 * grid + 1) / 2)
    mean, lo, hi = band([a, b], lambda r: r.kp_amplification, grid)   # a has none: left out
    assert_allclose(mean, 1.0)
    assert_allclose(hi, 1.0)
    assert band([a], lambda r: r.kp_amplification, grid) is None
