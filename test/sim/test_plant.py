"""The simulated plant as a whole: rest state, seeding, stability, mass balance, statics."""
import math
from dataclasses import fields, replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_drivers.daq import analog_scaling as sc
from dualpam_sim.physics import chamber, line, mckibben, mechanics
from dualpam_sim.physics import plant as plant_module
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.plant import Plant, plant_constants, plant_step, state_of, vented_rows

P = PlantParams()
STEPS_PER_S = int(round(1 / P.sample_period_s))


def hold(plant, volts, seconds):
    ai = None
    for _ in range(int(round(seconds * STEPS_PER_S))):
        ai = plant.step(volts)
    return ai


@pytest.mark.slow
def test_vented_plate_rests_straight_and_returns_there():
    plant = Plant(n=3, seed=1)
    hold(plant, [0.0, 0.0], 1.0)
    assert_allclose(plant.state.angle_deg, 0.0, atol=1e-9)
    # The spools pass the leaking centre for a millisecond on their way to full exhaust.
    assert_allclose(plant.state.p_gauge_kpa(P.p_atm_pa), 0.0, atol=0.01)
    hold(plant, [10.0, 0.0], 0.5)                      # inflate A: bends toward A
    assert np.all(plant.state.angle_deg > 20.0)
    # Vent both: the friction lets go at once; the viscoelastic branch's spring, in series with
    # its dashpot and loaded by the plate, relaxes with tau (k + k_creep) / k. Eight of those.
    relax_s = P.creep_time_s * (P.plate_stiffness_nm_per_rad + P.creep_stiffness_nm_per_rad) \
        / P.plate_stiffness_nm_per_rad
    hold(plant, [0.0, 0.0], 1.0 + 8.0 * relax_s)
    assert_allclose(plant.state.angle_deg, 0.0, atol=0.05)


def test_antagonism_b_bends_the_other_way():
    plant = Plant(n=1)
    hold(plant, [0.0, 10.0], 0.5)
    assert plant.state.angle_deg[0] < -20.0


def test_same_seed_same_trajectory_other_seed_differs_a_little():
    commands = np.where(np.arange(600)[:, None] % 200 < 100, [7.0, 3.0], [3.0, 7.0])

    def run(seed):
        plant = Plant(n=2, seed=seed)
        return np.array([plant.step(c) for c in commands]), plant.state.angle_deg

    ai_1, angle_1 = run(5)
    ai_2, angle_2 = run(5)
    ai_3, angle_3 = run(6)
    assert np.array_equal(ai_1, ai_2) and np.array_equal(angle_1, angle_2)
    assert not np.array_equal(ai_1, ai_3)
    assert not np.array_equal(ai_1[:, 0], ai_1[:, 1])  # runs of one batch differ too
    # ...but only by noise and a few per cent of plant variation.
    assert np.max(np.abs(angle_1 - angle_3)) < 3.0
    plant = Plant(n=2, seed=9)
    plant.step([5.0, 5.0])
    plant.reset(5)                                     # reset re-seeds: same as a fresh plant
    again = np.array([plant.step(c) for c in commands])
    assert np.array_equal(again, ai_1)


def test_ai_volts_are_quantised_readings_of_the_true_state():
    plant = Plant(n=4, seed=2)
    hold(plant, [6.0, 4.0], 0.3)
    ai = plant.step([6.0, 4.0])
    assert ai.shape == (4, 3)
    codes = (ai - sc.AI_MIN_V) / sc.AI_LSB_V
    assert_allclose(codes, np.round(codes), atol=1e-6)
    angle = sc.volts_to_angle_deg(ai[:, 0])
    p = sc.volts_to_pressure_kpa(ai[:, 1:])
    # The angle is a sensor sample 1-3 ms old in 1/64 deg steps: at most 3 ms of motion away.
    lag = 3e-3 * np.abs(np.rad2deg(plant.state.omega_rad_s))
    assert np.all(np.abs(angle - plant.state.angle_deg)
                  <= 5 * P.angle_noise_deg + 1 / 128 + 0.01 + lag)
    assert_allclose(p, plant.state.p_gauge_kpa(P.p_atm_pa), atol=5e-3 * P.pressure_noise_pa + 0.1)


def test_bad_commands_are_refused():
    plant = Plant(n=2)
    with pytest.raises(ValueError, match='finite'):
        plant.step([[5.0, np.nan], [5.0, 5.0]])
    with pytest.raises(ValueError):
        plant.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match='n must'):
        Plant(n=0)


def test_stable_and_bounded_at_every_valve_command():
    grid = np.linspace(0.0, 10.0, 21)
    ua, ub = np.meshgrid(grid, grid)
    u = np.stack([ua.ravel(), ub.ravel()], axis=1)
    plant = Plant(replace(P, leakage_l_per_min=0.0), n=len(u))   # no slow drift at the centre
    omega_end, angle_end = [], []
    for k in range(int(3.0 * STEPS_PER_S)):
        plant.step(u)
        if k >= int(2.5 * STEPS_PER_S):
            omega_end.append(np.rad2deg(plant.state.omega_rad_s))
            angle_end.append(plant.state.angle_deg)
    angle_end = np.array(angle_end)
    s = plant.state
    p_supply = P.p_atm_pa + P.p_supply_gauge_pa
    assert np.all(np.isfinite(s.p_pa)) and np.all(np.isfinite(s.theta_rad))
    assert np.all(s.p_pa > 0.9 * P.p_atm_pa) and np.all(s.p_pa < 1.01 * p_supply)
    assert np.all(np.abs(s.angle_deg) < 120.0)
    # No limit cycle: over the last 0.5 s the angle only drifts smoothly (commands inside the
    # low-flow band still fill a muscle slowly): what a 50 ms moving average leaves of it, where
    # a 5 Hz mode or a 20 Hz stick-slip cycle would show, is below 0.01 deg.
    omega_end = np.array(omega_end)
    kernel = np.ones(25) / 25
    smooth = np.stack([np.convolve(a, kernel, mode='valid') for a in angle_end.T], axis=1)
    residual = angle_end[12:-12] - smooth
    assert np.all(np.sqrt(np.mean(residual ** 2, axis=0)) < 0.01)
    null = P.valve_centre_v + P.flow_null_offset_v
    in_band = np.any(np.abs(u - null) <= P.flow_band_half_width_v + 0.05, axis=1)
    assert np.all(np.abs(omega_end[-1][~in_band]) < 1.0)
    assert np.all(np.abs(omega_end[-1]) < 20.0)
    # Fully open: the pressure goes to the port it is open to.
    full = (u[:, 0] == 10.0) & (u[:, 1] == 0.0)
    assert_allclose(s.p_pa[full, 0], p_supply, rtol=2e-3)
    assert_allclose(s.p_pa[full, 1], P.p_atm_pa, rtol=2e-3)


def test_substeps_converge():
    """The default sub-steps against 8: within 1.5 deg in the violent transients of full steps
    from rest (1.2 deg measured at 1 sub-step; first-order convergence), 0.5 deg once the
    lightly damped mode has rung down for 0.2 s (0.43 measured)."""
    commands = np.repeat([[8.0, 2.0], [2.0, 8.0], [5.5, 4.5]], 250, axis=0)
    finals = []
    for substeps in (P.substeps, 8):
        plant = Plant(replace(P, substeps=substeps, angle_noise_deg=0.0, pressure_noise_pa=0.0))
        angles = []
        for c in commands:
            plant.step(c)
            angles.append(plant.state.angle_deg[0])
        finals.append(np.array(angles))
    diff = np.abs(finals[0] - finals[1])
    assert np.max(diff) < 1.5
    after = (np.arange(diff.size) % 250) >= 100                # 0.2 s into each step
    assert np.max(diff[after]) < 0.5


def test_mass_balance_closed_chamber_and_thermal_equilibrium():
    """Integrated valve mass flow == chamber mass, and p V = m R T once the air has cooled.

    With no leakage, A is charged, then closed while B bends the plate: A's mass must not
    change although its volume and pressure do, and after the heat exchange has settled the
    pressure must equal the ideal-gas pressure of that mass in that volume.
    """
    # No leakage, the flow null at 5 V and no spool play: a 5 V command seals the port.
    params = replace(P, leakage_l_per_min=0.0, flow_null_offset_v=0.0,
                     spool_hysteresis_fraction=0.0)
    plant = Plant(params)
    m0 = plant.state.mass_kg.copy()
    hold(plant, [7.0, 0.0], 0.3)
    hold(plant, [5.0, 0.0], 0.05)                      # spool centred: A sealed
    m_charged = plant.state.mass_kg[0, 0]
    assert m_charged > 2 * m0[0, 0]
    hold(plant, [5.0, 8.0], 0.1)                       # A closed, B inflates and bends back
    hold(plant, [5.0, 5.0], 8.0)                       # both closed: let the air cool
    s = plant.state
    assert s.mass_kg[0, 0] == pytest.approx(m_charged, rel=1e-12)
    eps = params.lever_arm_m * s.theta_rad[0] / params.muscle_length_m
    mc = mckibben.muscle_constants(params)
    rt = params.gas_constant_j_per_kg_k * params.temperature_k
    volume = [line.dead_volume_m3(params) + mckibben.volume_m3(e, mc) for e in (eps, -eps)]
    m_from_p = [chamber.mass_at_rest(p, v, rt) for p, v in zip(s.p_pa[0], volume)]
    assert_allclose(m_from_p, s.mass_kg[0], rtol=2e-3)


def test_static_angle_matches_force_balance_without_friction():
    params = replace(P, friction_slip_n_per_pa=(0.0, 0.0, 0.0), angle_noise_deg=0.0)
    plant = Plant(params)
    hold(plant, [10.0, 0.0], 5.0)                     # the lightly damped mode has settled
    p_gauge = plant.state.p_pa[0, 0] - params.p_atm_pa
    mc = mckibben.muscle_constants(params)
    lo, hi = 0.0, 2.0                                 # bisection on r F(p, r th / L) = k th
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        eps = params.lever_arm_m * mid / params.muscle_length_m
        torque = (params.lever_arm_m * mckibben.force_n(p_gauge, eps, mc)
                  - params.plate_stiffness_nm_per_rad * plant.state.stiffness_scale[0] * mid)
        lo, hi = (mid, hi) if torque > 0 else (lo, mid)
    assert plant.state.angle_deg[0] == pytest.approx(math.degrees(lo), abs=0.05)


def test_compiled_step_on_rows_matches_the_class():
    """`plant_step` on `vented_rows` drawn from the Plant's seed is the Plant's trajectory: the
    true state does not depend on the noise (only the angle reading does)."""
    rows = vented_rows(P, 2, np.random.default_rng(3))
    plant = Plant(P, n=2, seed=3)
    k, ao, ai = plant_constants(P), np.array([[9.0, 1.0], [1.0, 9.0]]), np.empty(3)
    for _ in range(10):
        plant.step(ao)
        for row, (a, b) in zip(rows, ao):
            plant_step(row, k, a, b, np.zeros(3), ai)
    mine, theirs = state_of(rows, P), plant.state
    for field in fields(mine):
        if field.name != 'angle_reading_deg':
            assert np.array_equal(getattr(mine, field.name), getattr(theirs, field.name))
    assert mine.p_pa[0, 0] > P.p_atm_pa + 1e3 and mine.p_pa[1, 1] > P.p_atm_pa + 1e3
    assert np.all(np.isfinite(ai)) and np.all(np.abs(ai) <= 10.0)
    # step_one (the plant node's path) is step with n = 1: the same draws and trajectory.
    batch, single = Plant(seed=4), Plant(seed=4)
    for a, b in ao:
        assert batch.step([a, b])[0].tolist() == single.step_one(a, b)


def test_a_command_reaches_the_muscle_after_the_ao_hold_and_the_line():
    """Nothing moves before ao_hold_s + line delay (2 ms + 3.3 ms/m); then the pressure rises."""
    params = replace(P, leakage_l_per_min=0.0, pressure_noise_pa=0.0, angle_noise_deg=0.0)
    plant = Plant(params)
    delay = line.delay_s(params)
    rises = []
    for k in range(20):
        plant.step([10.0, 0.0])
        rises.append(plant.state.p_gauge_kpa(params.p_atm_pa)[0, 0])
    t_end = (np.arange(20) + 1) * params.sample_period_s
    assert np.all(np.abs(np.array(rises)[t_end <= delay]) < 1e-9)
    assert rises[-1] > 20.0


def test_vented_plate_rings_at_the_bending_mode():
    """Vented (no pull, no friction): a free vibration at f sqrt(1 - zeta^2), decaying as zeta
    (without the viscoelastic branch, which damps it a little more)."""
    params = replace(P, angle_noise_deg=0.0, creep_stiffness_nm_per_rad=0.0)
    rows, consts, ai = vented_rows(params, 1), plant_constants(params), np.empty(3)
    row = rows[0]
    row[plant_module.THETA] = np.deg2rad(5.0)
    angles = []
    for _ in range(1500):
        plant_step(row, consts, 0.0, 0.0, np.zeros(3), ai)
        angles.append(np.rad2deg(row[plant_module.THETA]))
    a = np.array(angles)
    peaks = [k for k in range(1, a.size - 1) if a[k - 1] < a[k] >= a[k + 1] and a[k] > 0]
    zeta, f = params.bending_damping_ratio, params.bending_mode_hz
    period = np.mean(np.diff(peaks)) * params.sample_period_s
    assert 1 / period == pytest.approx(f * math.sqrt(1 - zeta ** 2), rel=0.03)
    decrement = math.log(a[peaks[0]] / a[peaks[3]]) / 3
    assert decrement / (2 * math.pi) == pytest.approx(zeta / math.sqrt(1 - zeta ** 2), rel=0.1)
    j = mechanics.inertia_kg_m2(params)
    assert j == pytest.approx(params.plate_stiffness_nm_per_rad / (2 * math.pi * f) ** 2)
