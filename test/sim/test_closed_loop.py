"""The vectorised closed-loop runner: wiring on a hand-checkable plant, batch = single runs, seeds,
and the records it hands out (one per job, trimmed, with their metadata)."""
from dataclasses import dataclass

import numpy as np
import pytest

from dualpam_control.core.compensator import Method
from dualpam_control.core.references import Sinusoid
from dualpam_control.evaluation.scoring import ScoringError, score_record, scoring_window
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_sim.experiments.closed_loop import Job, simulate, simulate_jobs
from dualpam_sim.physics.plant import Plant

T = 0.002


@dataclass(frozen=True)
class Hold:
    """A constant reference (deg) of a given duration (s)."""

    angle_deg: float
    duration_s: float

    def value(self, t_s):
        return np.full(np.shape(t_s), self.angle_deg)


@dataclass
class LinearState:
    p_kpa: np.ndarray   # (n, 2)


class LinearPlant:
    """Each valve integrates into its pressure: p(k+1) = p(k) + C (u(k) - 5 V); theta = G (p_A -
    p_B).

    Noise-free and unquantised, so every number the runner produces can be checked by hand.
    """

    sample_period_s = T
    C = 5.0    # kPa per V per sample (inner loop: p moves 0.2 of its error per sample)
    G = 0.1    # deg per kPa

    def initial_state(self, rngs):
        return LinearState(np.zeros((len(rngs), 2)))

    def read(self, state, noise):
        ai = np.empty((state.p_kpa.shape[0], 3))
        ai[:, 0] = scaling.angle_deg_to_volts(self.G * (state.p_kpa[:, 0] - state.p_kpa[:, 1]))
        ai[:, 1:] = scaling.pressure_kpa_to_volts(state.p_kpa)
        return ai

    def step(self, state, ao_volts, noise):
        new = LinearState(state.p_kpa + self.C * (ao_volts - 5.0))
        return new, self.read(new, noise)


@pytest.mark.slow
def test_wiring_on_a_linear_plant_by_hand():
    (r,) = simulate(Hold(10.0, 1.5), 'pid', repeats=1, plant=LinearPlant(), window_s=(0.0, 1.5))
    assert r.t_s.size == 751 and r.t_s[1] == pytest.approx(T)
    p_a, p_b = r.p_kpa[:, 0], r.p_kpa[:, 1]
    u_a, u_b = r.valve_v[:, 0], r.valve_v[:, 1]
    # Sample 0: the plant rests, e = 10 deg. Outer PID (paper gains): P_d,A = K_P e + K_I T e.
    assert r.theta_deg[0] == pytest.approx(0.0, abs=1e-12)
    p_d = 0.08 * 10 + 2e-5 * T * 10
    assert r.p_ref_kpa[0, 0] == pytest.approx(p_d, rel=1e-12)
    assert r.p_ref_kpa[0, 1] == 0.0                   # B mirrored, clamped at the 0 kPa floor
    # Inner PID: u = 5 V + 0.04 V/kPa * (P_d - p) + 2e-6 V/(kPa s) * T * (P_d - p), AO-quantised.
    u_a0 = scaling.quantize_ao(5.0 + 0.04 * p_d + 2e-6 * T * p_d)
    assert u_a[0] == u_a0
    assert u_b[0] == scaling.quantize_ao(5.0)
    # Causality: the command of sample k is what moves the pressure measured at k+1, exactly.
    np.testing.assert_allclose(np.diff(p_a), LinearPlant.C * (u_a[:-1] - 5.0), atol=1e-9)
    np.testing.assert_allclose(np.diff(p_b), LinearPlant.C * (u_b[:-1] - 5.0), atol=1e-9)
    assert p_a[1] == pytest.approx(LinearPlant.C * (u_a0 - 5.0), rel=1e-9)
    np.testing.assert_allclose(r.theta_deg, LinearPlant.G * (p_a - p_b), atol=1e-9)
    # The loop converges on this plant, and K_P stays at K_P(0) under PID.
    assert abs(r.theta_deg[-1] - 10.0) < 0.5
    assert np.all(r.kp_kpa_per_deg == 0.08) and np.all(r.kp_amplification == 1.0)
    # Metrics come from the error over the job's window [0, 1.5) s: every sample but the last.
    e = r.theta_d_deg - r.theta_deg
    scored = score_record(r)
    assert scored.mask.sum() == 750 and not scored.mask[-1]
    assert scored.metrics.mae_deg == pytest.approx(np.mean(np.abs(e[:-1])), rel=1e-9)
    assert r.method is Method.PID and r.method_label == 'PID' and r.repeat == 0


def test_overshoot_drives_side_b():
    # Start the reference high, then drop it: when theta exceeds theta_d, B's reference rises.
    @dataclass(frozen=True)
    class Step:
        duration_s: float = 0.6

        def value(self, t_s):
            return np.where(np.asarray(t_s) < 0.3, 20.0, 5.0)

    (r,) = simulate(Step(), 'pid', repeats=1, plant=LinearPlant(), window_s=(0.0, 0.6))
    late = r.t_s > 0.35
    assert np.any(r.p_ref_kpa[late, 1] > 0.0)
    assert np.all(r.p_ref_kpa[r.t_s < 0.3, 1] == 0.0)


def _jobs():
    ref_long = Sinusoid(center_deg=30.0, amplitude_deg=20.0, period_s=0.3, cycles=2)
    ref_short = Sinusoid(center_deg=30.0, amplitude_deg=10.0, period_s=0.2, cycles=2)
    return [Job(ref_long, 'pid_af', 0), Job(ref_short, 'pid', 1), Job(ref_long, 'pid_ff', 2),
            Job(ref_short, 'pid_af', 1), Job(ref_long, 'pid', 0)]


def test_batch_equals_single_runs_on_the_simulated_plant():
    jobs = _jobs()
    batch = simulate_jobs(jobs, seed=7)
    assert len(batch) == len(jobs)
    for i, job in enumerate(jobs):
        (single,) = simulate_jobs([job], seed=7)
        # each record holds its own samples only: duration / T + 1
        assert batch[i].t_s.size == single.t_s.size == round(job.duration_s / T) + 1
        for name in ('theta_d_deg', 'theta_deg', 'p_kpa', 'p_ref_kpa', 'valve_v',
                     'kp_kpa_per_deg', 'kp_amplification'):
            np.testing.assert_allclose(getattr(batch[i], name), getattr(single, name),
                                       rtol=1e-12, atol=1e-12, err_msg=f'{name} of job {i}')
        whole = scoring_window(single.reference, window_s=(0.0, job.duration_s + T))
        assert score_record(batch[i], whole).metrics.as_dict() == pytest.approx(
            score_record(single, whole).metrics.as_dict())
        assert (batch[i].method, batch[i].repeat, batch[i].seed) == (job.method, job.repeat, 7)


def test_a_run_is_the_plant_class_driven_by_the_same_commands():
    # The runner's per-run plant equals Plant(n=1, seed=[seed, repeat]) fed the recorded volts.
    job = _jobs()[0]
    (res,) = simulate_jobs([job], seed=3)
    plant = Plant(n=1, seed=[3, job.repeat])
    ai = plant.reset()
    theta = [scaling.volts_to_angle_deg(ai[0, 0])]
    for k in range(res.t_s.size - 1):
        ai = plant.step(res.valve_v[k][None, :])
        theta.append(scaling.volts_to_angle_deg(ai[0, 0]))
    np.testing.assert_allclose(res.theta_deg, theta, rtol=1e-12, atol=1e-12)


def test_same_seed_same_trajectory_other_seed_other_noise():
    job = _jobs()[1]
    (a,) = simulate_jobs([job], seed=11)
    (b,) = simulate_jobs([job], seed=11)
    (c,) = simulate_jobs([job], seed=12)
    np.testing.assert_array_equal(a.theta_deg, b.theta_deg)
    np.testing.assert_array_equal(a.valve_v, b.valve_v)
    assert not np.array_equal(a.theta_deg, c.theta_deg)


def test_methods_of_one_repeat_share_plant_and_noise_and_differ_in_kp():
    ref = Sinusoid(center_deg=30.0, amplitude_deg=20.0, period_s=0.4, cycles=2)
    pid, ff, af = simulate_jobs([Job(ref, m, 0) for m in ('pid', 'pid_ff', 'pid_af')], seed=1)
    kp0 = pid.kp0_kpa_per_deg
    assert kp0 == 0.08                                          # paper Table I, K_P(0)
    # Same plant, same noise: the first sample (before any command acts) is identical.
    assert pid.theta_deg[0] == ff.theta_deg[0] == af.theta_deg[0]
    assert np.all(pid.kp_kpa_per_deg == kp0) and np.all(ff.kp_kpa_per_deg == kp0)
    assert af.kp_kpa_per_deg.max() > kp0 and af.kp_kpa_per_deg.min() >= kp0
    np.testing.assert_allclose(af.kp_amplification, af.kp_kpa_per_deg / 0.08, rtol=1e-15)
    assert not np.array_equal(pid.p_ref_kpa[:, 0], ff.p_ref_kpa[:, 0])   # feedforward acts


def test_bad_jobs_are_refused():
    with pytest.raises(ValueError, match='duration_s'):
        Job(object(), 'pid')
    with pytest.raises(ValueError, match='method|pid'):
        Job(Hold(1.0, 1.0), 'pd')
    with pytest.raises(ValueError, match='window_s'):
        Job(Hold(1.0, 1.0), 'pid', window_s=(0.5, 2.0))
    with pytest.raises(ValueError, match='at least one'):
        simulate_jobs([])


def test_records_carry_the_reference_and_score_its_central_periods():
    """A sinusoid of 4 periods scores periods 2-3; one too short for its periods is refused."""
    ref = Sinusoid(center_deg=30.0, amplitude_deg=20.0, period_s=0.2, cycles=4)
    full, cut = simulate_jobs([Job(ref, 'pid_af', 0), Job(ref, 'pid_af', 0, duration_s=0.5)])
    assert full.reference.period_s == 0.2 and full.reference.periods == 4
    assert full.reference.params['amplitude_deg'] == 20.0
    scored = score_record(full)
    assert (scored.window.start_s, scored.window.end_s) == pytest.approx((0.2, 0.6))
    assert scored.mask.sum() == 200                             # 0.4 s at 500 Hz
    e = full.theta_d_deg - full.theta_deg
    inside = (full.t_s >= 0.2 - 1e-9) & (full.t_s < 0.6 - 1e-9)
    assert scored.metrics.rmse_deg == pytest.approx(np.sqrt(np.mean(e[inside] ** 2)), rel=1e-12)
    assert scored.kp_amplification_max == pytest.approx(full.kp_amplification[inside].max())
    np.testing.assert_array_equal(cut.theta_deg, full.theta_deg[:cut.t_s.size])
    with pytest.raises(ScoringError, match='shorter than the scored periods'):
        score_record(cut)
