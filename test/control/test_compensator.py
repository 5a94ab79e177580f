"""The compensator: the three methods against an independent scalar implementation of the
equations (plain floats, one sample at a time), bumpless switching, bad samples."""
import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_control.core.adaptive_gain import AdaptiveGainParams
from dualpam_control.core.compensator import Compensator, CompensatorConfig, Method
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.core.outer_loop import OuterGains, PressureLimits
from dualpam_control.core.references import Sinusoid

T = 0.002


def oracle(method, t, theta_d, theta, p_start=(200.0, 200.0), p_lim=(0.0, 600.0), tau=0.02):
    """paper Sec. III written out directly for one run; returns P_d (n, 2) and K_P (n,)."""
    kp0, ki, kff = 0.08, 2.0e-5, 0.01
    m1, b1, c1, m2, b2, c2, big_theta, mu = 0.06, 6.0, 3.2e4, 0.096, 6.0, 5.0e4, 60.0, 0.6
    t, theta_d, theta = t.tolist(), theta_d.tolist(), theta.tolist()
    p = list(p_start)
    s = [0.0, 0.0]
    kp, d1, d2 = kp0, 0.0, 0.0
    out_p, out_kp = [], []
    for k in range(len(t)):
        if k > 0:
            dt = t[k] - t[k - 1]
            d1_new = (tau * d1 + theta_d[k] - theta_d[k - 1]) / (tau + dt)
            d2 = (tau * d2 + d1_new - d1) / (tau + dt)
            d1 = d1_new
        if method == 'pid_af':
            h = (d1 * d2 > 0) - (d1 * d2 < 0)
            big_d = -(1 + mu * (1 + h) / 2) * h
            if d2 < 0:
                dk = m1 * theta_d[k] * abs(d2) / ((b1 + abs(d1)) * (c1 + abs(d2))) * big_d
            elif d2 > 0:
                dk = (m2 * (big_theta - theta_d[k]) * abs(d2)
                      / ((b2 + abs(d1)) * (c2 + abs(d2))) * big_d)
            else:
                dk = 0.0
            kp = max(kp0, kp + dk)
        e = theta_d[k] - theta[k]
        for side, sign in ((0, 1.0), (1, -1.0)):
            ff = sign * kff * d1 if method != 'pid' else 0.0
            s_try = s[side] + e
            p_try = p[side] + sign * (kp * e + ki * T * s_try) + ff
            push = sign * ki * e
            if (p_try > p_lim[1] and push > 0) or (p_try < p_lim[0] and push < 0):
                p_try = p[side] + sign * (kp * e + ki * T * s[side]) + ff
            else:
                s[side] = s_try
            p[side] = min(max(p_try, p_lim[0]), p_lim[1])
        out_p.append(list(p))
        out_kp.append(kp)
    return np.array(out_p), np.array(out_kp)


def lagging_run(n, seed=0):
    """A sinusoid reference and a noisy, lagging 'measurement' of it."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    theta_d = Sinusoid(30.0, 20.0, 2.0, 2).value(t)
    theta = Sinusoid(28.0, 17.0, 2.0, 2).value(t - 0.15) + rng.normal(0.0, 0.3, n)
    return t, theta_d, theta


@pytest.mark.parametrize('method', ['pid', 'pid_ff', 'pid_af'])
def test_methods_match_the_scalar_oracle(method):
    t, theta_d, theta = lagging_run(2000)
    comp = Compensator(CompensatorConfig.paper(method), limits=PressureLimits(0.0, 600.0),
                       p_start_kpa=(200.0, 200.0))
    steps = [comp.update(*sample) for sample in zip(t, theta_d, theta)]
    p_expected, kp_expected = oracle(method, t, theta_d, theta)
    assert_allclose([s.p_ref_kpa for s in steps], p_expected, rtol=1e-9, atol=1e-9)
    assert_allclose([s.kp_kpa_per_deg for s in steps], kp_expected, rtol=1e-12)
    if method == 'pid_af':
        assert max(kp_expected) > 1.5 * 0.08                  # the law did something
    else:
        assert np.all(kp_expected == 0.08)
    assert not any(bool(s.fault) for s in steps)


def test_batch_equals_single_runs_and_clamps():
    n_runs, n = 3, 1500
    runs = [lagging_run(n, seed) for seed in range(n_runs)]
    t = runs[0][0]
    theta_d = np.stack([r[1] for r in runs], axis=1)
    theta = np.stack([r[2] + 10.0 * i for i, r in enumerate(runs)], axis=1)  # run 2 clamps
    comp = Compensator(CompensatorConfig.paper(), limits=PressureLimits(0.0, 600.0),
                       p_start_kpa=(200.0, 200.0), shape=(n_runs,))
    steps = [comp.update(t[k], theta_d[k], theta[k]) for k in range(n)]
    p = np.array([s.p_ref_kpa for s in steps])
    assert p.shape == (n, n_runs, 2)
    for i in range(n_runs):
        p_expected, _ = oracle('pid_af', t, theta_d[:, i], theta[:, i])
        assert_allclose(p[:, i], p_expected, rtol=1e-9, atol=1e-9)
    assert p.min() == 0.0                                   # some run did hit a limit


def test_step_result_fields():
    comp = Compensator(CompensatorConfig(method='pid_ff'), p_start_kpa=(100.0, 100.0))
    comp.update(0.0, 30.0, 30.0)
    step = comp.update(0.002, 30.2, 30.0)
    assert step.d1_deg_per_s == pytest.approx(0.2 / 0.022)
    assert step.d2_deg_per_s2 == pytest.approx(0.2 / 0.022 / 0.022)
    assert_allclose(step.dp_ff_kpa, [0.01 * 0.2 / 0.022, -0.01 * 0.2 / 0.022])
    assert_allclose(step.dp_fb_kpa, [0.08 * 0.2 + 4e-8 * 0.2, -(0.08 * 0.2 + 4e-8 * 0.2)])
    assert_allclose(step.p_ref_kpa, 100.0 + step.dp_fb_kpa + step.dp_ff_kpa)
    assert step.kp_kpa_per_deg == 0.08 and not step.fault


def test_switching_is_bumpless():
    t, theta_d, theta = lagging_run(1200)
    comp = Compensator(p_start_kpa=(200.0, 200.0))
    for k in range(240):                                     # just before the top turn
        comp.update(t[k], theta_d[k], theta[k])
    assert comp.kp_kpa_per_deg > 1.5 * 0.08
    before = comp.p_ref_kpa
    comp.set_method('pid')
    assert comp.kp_kpa_per_deg == 0.08                      # back to K_P(0) ...
    assert_allclose(comp.p_ref_kpa, before)                 # ... with P_d untouched
    step = comp.update(t[240], theta_d[240], theta[240])
    e = theta_d[240] - theta[240]
    # the next P_d is the old one plus one PID increment with K_P(0) (no FF), I sum continued
    assert step.p_ref_kpa[0] - before[0] == pytest.approx(float(step.dp_fb_kpa[0]))
    assert step.dp_fb_kpa[0] == pytest.approx(0.08 * e, abs=1e-3)
    assert_allclose(step.dp_ff_kpa, [0.0, 0.0])
    comp.set_config(CompensatorConfig(method=Method.PID_AF))
    assert comp.kp_kpa_per_deg == 0.08                      # the law restarts from K_P(0)
    assert comp.config.method is Method.PID_AF


def test_new_kp0_while_adaptive_keeps_the_cutoff():
    t, theta_d, theta = lagging_run(240)
    comp = Compensator()
    for k in range(240):
        comp.update(t[k], theta_d[k], theta[k])
    kp = float(comp.kp_kpa_per_deg)
    assert kp > 0.1
    comp.set_config(CompensatorConfig(outer=OuterGains(kp0_kpa_per_deg=kp + 0.05)))
    assert comp.kp_kpa_per_deg == pytest.approx(kp + 0.05)


@pytest.mark.parametrize('period', [0.002, 0.004])
def test_leak_uses_the_compensators_sample_period(period):
    """Raise K_P on a ramp's end, then zero the law's M1, M2 (dK_P = 0): on the hold that follows
    K_P - K_P(0) shrinks by exactly exp(-T / tau_leak) per sample, T the nominal period."""
    config = CompensatorConfig(adaptive=replace(AdaptiveGainParams(),
                                                bounds=GainBounds(leak_tau_s=0.25)))
    comp = Compensator(config, sample_period_s=period)
    ramp = [30.0 + min(k, 100) * 0.04 for k in range(200)]      # 20 deg/s at 2 ms, then held
    for k, x in enumerate(ramp):
        comp.update(k * period, x, x)
    comp.set_config(replace(config, adaptive=replace(config.adaptive, m1_kpa_per_deg_s=0.0,
                                                     m2_kpa_per_deg_s=0.0)))
    excess = [float(comp.update((200 + k) * period, ramp[-1], ramp[-1]).kp_kpa_per_deg) - 0.08
              for k in range(50)]
    assert excess[0] > 0.005                                    # the ramp did raise K_P
    assert_allclose(np.array(excess[1:]) / excess[:-1], math.exp(-period / 0.25), rtol=1e-9)


def test_repeated_stamp_does_not_add_twice():
    comp = Compensator(p_start_kpa=(100.0, 100.0))
    comp.update(0.0, 30.0, 29.0)
    step = comp.update(0.002, 30.1, 29.0)
    again = comp.update(0.002, 30.1, 29.0)
    assert again.fault and not step.fault
    assert_allclose(again.p_ref_kpa, step.p_ref_kpa)
    assert_allclose(again.dp_fb_kpa, [0.0, 0.0])


@pytest.mark.parametrize('bad', ['t', 'theta_d', 'theta'])
def test_nan_element_is_rejected_alone(bad):
    comp = Compensator(p_start_kpa=(100.0, 100.0), shape=(2,))
    comp.update(0.0, 30.0, 29.0)
    before = comp.p_ref_kpa
    sample = {'t': np.array([0.002, 0.002]), 'theta_d': np.array([30.1, 30.1]),
              'theta': np.array([29.0, 29.0])}
    sample[bad][1] = math.nan
    step = comp.update(sample['t'], sample['theta_d'], sample['theta'])
    assert step.fault.tolist() == [False, True]
    assert_allclose(step.p_ref_kpa[1], before[1])
    assert np.all(np.isfinite(step.p_ref_kpa)) and np.all(np.isfinite(step.kp_kpa_per_deg))
    assert not np.allclose(step.p_ref_kpa[0], before[0])


def test_reset_and_config_validation():
    comp = Compensator(p_start_kpa=(100.0, 50.0))
    comp.update(0.0, 30.0, 0.0)
    comp.reset()
    assert_allclose(comp.p_ref_kpa, [100.0, 50.0])
    comp.reset(p_start_kpa=(10.0, 20.0))
    assert_allclose(comp.p_ref_kpa, [10.0, 20.0])
    assert [m.value for m in Method] == ['pid', 'pid_ff', 'pid_af']
    with pytest.raises(ValueError, match='method'):
        CompensatorConfig(method='adaptive')
    with pytest.raises(ValueError, match=r'pseudo_diff_tau_s \[s\]'):
        CompensatorConfig(pseudo_diff_tau_s=-1.0)
    with pytest.raises(TypeError):
        comp.set_config({'method': 'pid'})
    assert CompensatorConfig.paper('pid').method is Method.PID
    assert str(Method.PID_AF) == 'pid_af'


def test_flat_round_trip_for_ros_parameters():
    config = CompensatorConfig(method='pid_ff', outer=OuterGains(kp0_kpa_per_deg=0.1))
    flat = config.flat()
    assert flat['method'] == 'pid_ff' and flat['kp0_kpa_per_deg'] == 0.1
    assert flat['mu'] == 0.6 and flat['pseudo_diff_tau_s'] == 0.02
    assert flat['paper_exact'] is False and flat['kp_max_ratio'] == 3.0
    assert len(flat) == 1 + 4 + 8 + 7 + 1
    assert CompensatorConfig.from_flat(flat) == config
    exact = CompensatorConfig.from_flat({'paper_exact': True, 'leak_tau_s': 4.0}, base=config)
    assert exact.adaptive.bounds == GainBounds(paper_exact=True, leak_tau_s=4.0)
    assert exact.adaptive.mu == 0.6 and exact.outer == config.outer
    assert CompensatorConfig.paper().flat()['paper_exact'] is True
    with pytest.raises(ValueError, match='leak_d1_deg_per_s'):
        CompensatorConfig.from_flat({'leak_d1_deg_per_s': 200.0})
    changed = CompensatorConfig.from_flat({'mu': 0.3}, base=config)
    assert changed.adaptive.mu == 0.3 and changed.outer.kp0_kpa_per_deg == 0.1
    with pytest.raises(ValueError, match='kp_typo'):
        CompensatorConfig.from_flat({'kp_typo': 1.0})
    with pytest.raises(ValueError, match=r'c1_deg_per_s2 \[deg/s\^2\]'):
        CompensatorConfig.from_flat({'c1_deg_per_s2': 0.0})
