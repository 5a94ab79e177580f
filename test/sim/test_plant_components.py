"""Plant components against hand-computed values and data-sheet figures: valve, line, sensors,
McKibben, friction, scaling."""
import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualpam_drivers.daq import analog_scaling as sc
from dualpam_sim.physics import chamber, hysteresis, line, mckibben, mechanics, sensors, valve
from dualpam_sim.physics.params import PlantParams

P = PlantParams()
VC = valve.valve_constants(P)
KNOTS = valve.flow_curve_knots(P)
MC = mckibben.muscle_constants(P)


def test_analog_scaling_known_points_and_round_trip():
    assert_allclose(sc.pressure_kpa_to_volts([0.0, 500.0, 1000.0]), [1.0, 3.0, 5.0])
    assert_allclose(sc.angle_deg_to_volts([-180.0, 60.0]), [-9.0, 3.0])
    p = np.linspace(-10, 1000, 7)
    assert_allclose(sc.volts_to_pressure_kpa(sc.pressure_kpa_to_volts(p)), p)
    a = np.linspace(-180, 180, 7)
    assert_allclose(sc.volts_to_angle_deg(sc.angle_deg_to_volts(a)), a)


def test_daq_quantisation_is_16_bit_and_saturates():
    assert sc.AI_LSB_V == pytest.approx(20.0 / 65536)
    assert sc.AO_LSB_V == pytest.approx(10.0 / 65536)
    v = np.array([-12.0, -10.0, 0.0, 1.23456, 9.9, 12.0])
    q = sc.quantize_ai(v)
    assert q[0] == -10.0 and q[-1] == pytest.approx(10.0 - sc.AI_LSB_V)
    assert np.all(np.abs(q[1:-1] - v[1:-1]) <= sc.AI_LSB_V / 2 + 1e-12)
    codes = sc.ai_volts_to_code(v)
    assert_allclose(codes, np.round(codes)) and np.all((codes >= 0) & (codes <= 65535))
    assert sc.quantize_ao(-1.0) == 0.0 and sc.quantize_ao(5.0) == 5.0
    assert sc.quantize_ao(11.0) == pytest.approx(10.0 - sc.AO_LSB_V)


def test_choked_flow_equals_iso6358_formula():
    g = 1e-8 * P.rho_ref_kg_per_m3         # sonic conductance 1e-8 m^3/(s Pa) as mass
    p_up, p_down = 700e3, 100e3            # ratio 0.14 < b: choked
    expected = 1e-8 * P.rho_ref_kg_per_m3 * p_up
    assert valve.mass_flow(g, p_up, p_down, VC) == pytest.approx(expected)
    assert valve.mass_flow(g, p_down, p_up, VC) == pytest.approx(-expected)


def test_subsonic_flow_formula_and_continuity():
    g, b = 1e-8 * P.rho_ref_kg_per_m3, P.critical_ratio
    r = 0.6
    expected = 1e-8 * P.rho_ref_kg_per_m3 * 500e3 * math.sqrt(1 - ((r - b) / (1 - b)) ** 2)
    assert valve.mass_flow(g, 500e3, r * 500e3, VC) == pytest.approx(expected)
    # phi(r) = flow of a unit mass conductance from 500 kPa, over 500 kPa
    ratios = np.linspace(0.0, 1.0, 20001)
    phi = np.array([valve.mass_flow(1.0, 500e3, x * 500e3, VC) for x in ratios]) / 500e3
    assert phi[0] == 1.0 and phi[-1] == 0.0
    assert np.all(np.diff(phi) <= 1e-12)                     # monotone
    assert np.max(np.abs(np.diff(phi))) < 0.01               # no jump at b or at r_lam
    assert valve.mass_flow(g, 300e3, 300e3, VC) == 0.0


def test_spool_is_second_order_at_the_data_sheet_frequency():
    """Exact update: N sub-steps equal the analytic step response; -3 dB near 115 Hz."""
    h = 1e-4
    matrix = valve.spool_matrix(P, h)
    w, z = 2 * math.pi * P.spool_frequency_hz, P.spool_damping_ratio
    wd = w * math.sqrt(1 - z * z)
    s, rate = 0.0, 0.0
    for k in range(1, 61):
        s, rate = valve.spool_step(s, rate, 1.0, matrix)
        t = k * h
        expected = 1 - math.exp(-z * w * t) * (math.cos(wd * t) + z / math.sqrt(1 - z * z)
                                                 * math.sin(wd * t))
        assert s == pytest.approx(expected, abs=1e-9)
    # A sine command at the natural frequency comes out at 1 / (2 zeta) of its amplitude.
    s, rate = 0.0, 0.0
    out = []
    for k in range(4000):
        s, rate = valve.spool_step(s, rate, 0.1 * math.sin(w * k * h), matrix)
        out.append(s)
    assert max(out[2000:]) / 0.1 == pytest.approx(1 / (2 * z), rel=0.01)
    targets = [valve.spool_target(u, P.valve_centre_v, 1.0 / P.valve_half_span_v)
               for u in (10.0, 5.0, 0.0, 12.0)]
    assert targets == pytest.approx([1.0, 0.0, -1.0, 1.0])


def test_spool_hysteresis_is_a_play_of_the_data_sheet_width():
    width_v = 0.004 * 10.0                              # 0.4 % of the 0-10 V stroke
    y = valve.play_update(5.0, 6.0, width_v / 2)
    assert y == pytest.approx(6.0 - width_v / 2)
    y2 = valve.play_update(y, 6.0 - width_v / 2, width_v / 2)   # back a little:
    assert y2 == y                                               # no motion
    y3 = valve.play_update(y, 5.0, width_v / 2)
    assert y3 == pytest.approx(5.0 + width_v / 2)


def openings(volts):
    """Supply and exhaust openings at the spool positions standing for `volts`."""
    f = np.array([valve.opening((v - P.valve_centre_v) / P.valve_half_span_v, VC, *KNOTS)
                  for v in np.atleast_1d(volts)])
    return np.maximum(f, 0.0), np.maximum(-f, 0.0)


def test_flow_curve_passes_the_catalogue_points():
    """Festo MPYE-5 2006 catalogue curve: 1.6 % at 5.56 V, 13.5 % at 4.20 V, a low-flow band
    about 5 V, about 28 %/V from 5.6 to 7 V and 20 %/V from 7 to 10 V, full flow at 0 and 10 V."""
    supply, exhaust = openings([5.56, 4.20, 7.0, 10.0, 0.0, 5.1])
    assert supply[0] == pytest.approx(0.016, abs=1e-3)
    assert exhaust[1] == pytest.approx(0.135, abs=0.005)
    assert supply[3] == 1.0 and exhaust[4] == 1.0 and supply[5] == exhaust[5] == 0.0
    assert supply[1] == supply[4] == 0.0 and exhaust[0] == exhaust[2] == 0.0
    slope_low = (openings(7.0)[0][0] - openings(5.6)[0][0]) / 1.4
    slope_high = (1.0 - supply[2]) / 3.0
    assert slope_low == pytest.approx(0.28, abs=0.01)
    assert slope_high == pytest.approx(0.20, abs=0.01)
    sup, ex = openings(np.linspace(4.6, 5.6, 101))       # +-0.5 V about the null: under 3 %
    assert np.all(sup < 0.03) and np.all(ex < 0.03)
    sup, ex = openings(np.linspace(0, 10, 1001))
    assert np.all(np.diff(sup) >= 0) and np.all(np.diff(ex) <= 0)   # monotone both ways


def test_leakage_is_the_data_sheet_flow_at_6_bar():
    """7 standard l/min at the centre, choked from 6 bar gauge into a chamber at atmosphere."""
    params = replace(P, leakage_l_per_min=7.0, p_supply_gauge_pa=600e3, flow_null_offset_v=0.0)

    def mdot(s, params):
        return valve.valve_mass_flow(s, P.p_atm_pa, valve.valve_constants(params),
                                     *valve.flow_curve_knots(params))

    assert mdot(0.0, params) == pytest.approx(7e-3 / 60 * P.rho_ref_kg_per_m3, rel=1e-9)
    assert mdot(0.0, replace(params, leakage_l_per_min=0.0)) == 0.0
    assert mdot(1.0, params) == pytest.approx(P.sonic_conductance_m3_per_s_pa
                                              * P.rho_ref_kg_per_m3 * (600e3 + P.p_atm_pa),
                                              rel=1e-9)         # leak gone at full stroke


def test_line_delay_weights_hold_the_written_commands():
    """Each sub-step sees the average of the delayed zero-order-hold commands over it."""
    one_sample = replace(P, ao_hold_s=P.sample_period_s, line_length_m=0.0, substeps=1)
    assert line.delay_weights(one_sample) == pytest.approx(np.array([[0.0, 1.0, 0.0]]))
    half = replace(P, ao_hold_s=0.0, line_length_m=1e-3 / P.line_delay_s_per_m, substeps=1)
    assert line.delay_weights(half)[0, :2] == pytest.approx([0.5, 0.5])
    two = replace(P, ao_hold_s=0.0, line_length_m=1e-3 / P.line_delay_s_per_m, substeps=2)
    assert_allclose(line.delay_weights(two)[:, :2], [[0.0, 1.0], [1.0, 0.0]], atol=1e-12)
    for params in (P, one_sample, half, two):
        assert line.delay_weights(params).sum(axis=1) == pytest.approx(1.0)
    assert line.delay_s(P) == pytest.approx(P.ao_hold_s + 3.3e-3 * P.line_length_m)
    bore_area = math.pi * (P.line_bore_m / 2) ** 2
    assert line.dead_volume_m3(P) == pytest.approx(bore_area * P.line_length_m
                                                   + P.fitting_volume_m3)


def test_angle_sensor_reads_a_held_sample_1_to_3_ms_old_in_1_64_deg_steps():
    h = P.sample_period_s / P.substeps
    rate, phase = P.angle_sensor_rate_hz, 0.3
    t = np.arange(1, 4001) * P.sample_period_s
    index = np.array([sensors.angle_sample_index(x, phase, P.angle_sensor_latency_s, rate)
                      for x in t])
    taken = (index + phase) / rate
    age = t - taken
    assert np.all(age >= P.angle_sensor_latency_s - 1e-12)
    assert np.all(age < P.angle_sensor_latency_s + 1 / rate + 1e-12)
    assert 1e-3 - 1e-9 <= age.min() and age.max() <= 3.01e-3
    assert np.any(np.diff(index) == 0)                  # slower clock: a sample read twice
    # The sampled value is the angle at the sampling instant, rounded to 1/64 deg (no noise).
    slope = 10.0                                        # deg/s
    hist = np.deg2rad(slope * (t[:, None] - h * np.arange(sensors.history_length(P))))
    value = np.array([sensors.angle_sample(j, phase, x, row, 0.0, h, rate, 0.0,
                                           P.angle_resolution_deg)
                      for j, x, row in zip(index, t, hist)])
    assert np.all(np.abs(value - slope * taken) <= 1 / 128 + 1e-9)
    assert value * 64 == pytest.approx(np.round(value * 64))


def test_tondu_lopez_force_hand_computed():
    a0 = math.radians(P.braid_angle_deg)
    p = 300e3
    area = math.pi * P.muscle_radius_m ** 2
    at_rest = area * (p - P.threshold_pressure_pa) * (3 / math.tan(a0) ** 2 - 1 / math.sin(a0) ** 2)
    assert mckibben.force_n(p, 0.0, MC) == pytest.approx(at_rest)
    eps = 0.05
    shape = 3 / math.tan(a0) ** 2 * (1 - P.tondu_k * eps) ** 2 - 1 / math.sin(a0) ** 2
    expected = area * (p - P.threshold_pressure_pa) * shape
    assert mckibben.force_n(p, eps, MC) == pytest.approx(expected)
    assert mckibben.force_n(P.threshold_pressure_pa * 0.5, 0.0, MC) == 0.0
    assert mckibben.force_n(p, 0.5, MC) == 0.0                 # past maximal contraction


def test_braid_volume_and_contact_area_geometry():
    v0 = math.pi * P.muscle_radius_m ** 2 * P.muscle_length_m
    assert mckibben.volume_m3(0.0, MC) == pytest.approx(v0)
    assert mckibben.contact_area_ratio(0.0, MC) == pytest.approx(1.0)
    # The volume of a braid is largest at the "magic" angle, cos^2(alpha) = 1/3.
    eps = np.linspace(-0.05, 0.6, 65001)
    volume = np.array([mckibben.volume_m3(e, MC) for e in eps])
    eps_magic = 1 - 1 / (math.sqrt(3) * math.cos(math.radians(P.braid_angle_deg)))
    assert eps[np.argmax(volume)] == pytest.approx(eps_magic, abs=1e-4)
    # Fibres straight: a stretched muscle has neither volume nor contact area.
    eps_straight = 1 - 1 / math.cos(math.radians(P.braid_angle_deg))
    assert mckibben.volume_m3(eps_straight - 0.01, MC) == pytest.approx(0.0, abs=1e-15)
    assert mckibben.contact_area_ratio(eps_straight - 0.01, MC) == pytest.approx(0.0, abs=1e-12)


def test_maxwell_slip_sticks_then_slides_and_is_rate_independent():
    # slip limits normal * scale * slip_per_pa: 2e5 Pa * 0.5 * (1e-9, 3e-9) m/Pa = 1e-4, 3e-4 m
    normal, scale, slip_per_pa = 2e5, 0.5, np.array([1e-9, 3e-9])

    def slip(z, dx):
        hysteresis.slip_update(z, dx, normal, scale, slip_per_pa)
        return z

    z = slip(np.zeros(2), 2e-4)                         # first slides, second sticks
    assert_allclose(z, [1e-4, 2e-4])
    z = slip(z, -5e-4)
    assert_allclose(z, [-1e-4, -3e-4])
    assert hysteresis.friction_force(z, np.array([1e4, 2e4])) == pytest.approx(-1.0 - 6.0)
    # Same path in 1 or 100 increments -> same state (no rate in the operator).
    path = np.concatenate([np.linspace(0, 5e-4, 101), np.linspace(5e-4, 1e-4, 101)[1:]])
    z_fine = np.zeros(2)
    for dx in np.diff(path):
        slip(z_fine, dx)
    z_coarse = slip(slip(np.zeros(2), 5e-4), -4e-4)
    assert_allclose(z_fine, z_coarse, atol=1e-15)


def test_rate_dependent_friction_is_a_bending_damping_of_the_normal_load():
    """At rest geometry (S/S0 = 1) and 300 kPa gauge with gamma = 1.43 about 100 kPa, the normal
    load is 100e3 * 3^1.43 Pa; the damping is that times the factor; nothing when vented."""
    factor = 0.5 * P.lever_arm_m ** 2 * 0.02               # friction factor x r^2 x eta
    expected = 100e3 * 3.0 ** 1.43 * factor
    assert hysteresis.rate_damping(300e3, 0.0, 100e3, 1.43, factor, MC) == pytest.approx(
        expected, rel=1e-12)
    assert hysteresis.rate_damping(-5e3, 0.0, 100e3, 1.43, factor, MC) == 0.0


def test_the_plant_takes_the_rate_term_as_implicit_bending_damping():
    """One sample from a bending state (0.5 rad/s, A at 300 kPa and B at 150 kPa gauge): with
    eta the new bending rate is the one without it times den / (den + h/J c_f), c_f = r^2 eta
    (N_A S_A + N_B S_B) x the run's friction factor (implicit, so stable at any eta); every
    other part of the step is the same."""
    from dualpam_sim.physics import plant as pl

    eta = 0.03
    rates = []
    for params in (P, replace(P, friction_rate_n_s_per_pa_m=eta)):
        k = pl.plant_constants(params)
        row = pl.vented_rows(params, 1)[0]
        row[pl.THETA], row[pl.OMEGA] = math.radians(10.0), 0.5
        row[pl.PRESSURE], row[pl.PRESSURE + 1] = P.p_atm_pa + 300e3, P.p_atm_pa + 150e3
        pl.plant_step(row, k, 5.0, 5.0, np.zeros(3), np.zeros(3))
        rates.append(row[pl.OMEGA])
    k = pl.plant_constants(P)
    eps = P.lever_arm_m / P.muscle_length_m * math.radians(10.0)
    loads = [100e3 * (p / 100e3) ** P.friction_pressure_exponent
             * mckibben.contact_area_ratio(e, MC) for p, e in ((300e3, eps), (150e3, -eps))]
    scale = pl.vented_rows(P, 1)[0][pl.F_SCALE]
    c_f = P.lever_arm_m ** 2 * eta * sum(loads) * scale
    den = k.c[pl.DAMPING_DEN]
    assert rates[1] == pytest.approx(rates[0] * den / (den + k.c[pl.H_PER_J] * c_f), rel=1e-12)
    assert rates[1] < rates[0]


def bits(x):
    return np.float64(x).tobytes()


def test_compiled_laws_equal_their_python_source_bit_for_bit():
    rng = np.random.default_rng(11)
    hist = rng.normal(0.0, 0.3, sensors.history_length(P))
    h = P.sample_period_s / P.substeps
    for _ in range(5):
        p1, p2 = rng.uniform(0.5e5, 7e5, 2)
        cases = [
            (valve.mass_flow, (rng.uniform(1e-9, 1e-8), p1, p2, VC)),
            (valve.valve_mass_flow, (rng.uniform(-1, 1), p1, VC, *KNOTS)),
            (mckibben.force_n, (p1 - 1e5, rng.uniform(-0.05, 0.2), MC)),
            (mckibben.volume_m3, (rng.uniform(-0.05, 0.2), MC)),
            (chamber.pressure_rate, (p1, 1e-4, 2e-5, rng.normal(0, 1e-4), rng.normal(0, 1e-4),
                                     287.0 * 293.0, 1.2, 0.05)),
            (hysteresis.normal_load_pa, (p1 - 1e5, 2e5, 1.3)),
            (sensors.angle_sample, (int(rng.integers(0, 10)), 0.3, 0.02, hist, rng.normal(),
                                    h, P.angle_sensor_rate_hz, 0.02, 1 / 64)),
            (mechanics.omega_update, (*rng.normal(0, 1, 2), *rng.uniform(0, 50, 2),
                                      rng.normal(), 0.01, 0.5, 0.2, 1e-2, 1.05)),
        ]
        for law, args in cases:
            assert bits(law(*args)) == bits(law.py_func(*args)), law.__name__


def test_params_refuse_bad_values():
    with pytest.raises(ValueError, match='finite'):
        PlantParams(lever_arm_m=float('nan'))
    with pytest.raises(ValueError, match='> 0'):
        PlantParams(bending_mode_hz=0.0)
    with pytest.raises(ValueError, match='polytropic'):
        PlantParams(polytropic_n=1.6)
    with pytest.raises(ValueError, match='length'):
        PlantParams(friction_slip_n_per_pa=(1e-5,))
    with pytest.raises(ValueError, match='flow curve'):
        PlantParams(flow_knee_v=0.3)                    # knee inside the low-flow band
    with pytest.raises(ValueError, match='>= 0'):
        PlantParams(leakage_l_per_min=-1.0)
