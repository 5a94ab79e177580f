# dualpam node graph on the simulated plant: the paper's defaults (paper Tables I-II).
# Load with `--ros-args --params-file config/dualpam.yaml`.  Units are in the names.
# Both sides' loops share one block (`/**/position_loop`, `/**/pressure_loop`, any namespace)
# with side A's (positive) gains; the per-side blocks set only `side`: the core mirrors B
# (paper Sec. III).

/**:
  ros__parameters:
    sample_rate_hz: 500.0   # Hz; the adaptive law accumulates per sample
    atmospheric_pressure_pa: 101325.0   # Pa; FluidPressure = 1000 * P_gauge_kPa + this

/**/plant:
  ros__parameters:
    seed: 0
    lockstep_retry_s: 0.2
    lockstep_timeout_s: 2.0

/**/daq_driver:
  ros__parameters:
    backend: sim
    watchdog_samples: 10   # 20 ms at 500 Hz
    watchdog_timeout_ms: 20.0   # no new sample for this long: vent (real time)
    valve_min_v: 0.0
    valve_max_v: 10.0
    vent_v: 0.0   # full exhaust
    pressure_sensor_min_v: 0.5
    pressure_sensor_max_v: 5.5
    angle_min_deg: -120.0
    angle_max_deg: 120.0

/**/reference:
  ros__parameters:
    kind: sinusoid
    center_deg: 30.0
    amplitude_deg: 20.0
    period_s: 8.0
    cycles: 7
    repeats: 1
    autostart: true

/**/position_loop:
  ros__parameters:
    method: pid_af
    kp0_kpa_per_deg: 0.08
    ki_kpa_per_deg_s: 2.0e-05
    kd_kpa_s_per_deg: 0.0
    kff_kpa_s_per_deg: 0.01
    m1_kpa_per_deg_s: 0.06
    b1_deg_per_s: 6.0
    c1_deg_per_s2: 32000.0
    m2_kpa_per_deg_s: 0.096
    b2_deg_per_s: 6.0
    c2_deg_per_s2: 50000.0
    theta_range_deg: 60.0
    mu: 0.6
    # Bounds of the adaptive law, beyond the paper (doc/control.md#bounds-of-the-adaptive-law);
    # paper_exact: true gives the paper's law exactly.
    paper_exact: false
    kp_max_ratio: 3.0   # ceiling on K_P(k)/K_P(0)
    leak_tau_s: 1.0   # s; leak of K_P toward K_P(0) while |d1|, |d2| are below:
    leak_d1_deg_per_s: 1.0
    leak_d2_deg_per_s2: 2.0
    guard_d1_deg_per_s: 100.0   # step guard: limits on the |d1|, |d2| the law sees
    guard_d2_deg_per_s2: 500.0
    pseudo_diff_tau_s: 0.02
    p_min_kpa: 0.0
    p_max_kpa: 700.0
    p_start_kpa: 0.0

/**/pam_a/position_loop:
  ros__parameters:
    side: a

/**/pam_b/position_loop:
  ros__parameters:
    side: b   # B mirrors A: the core negates its outer gains and K_ff (paper Sec. III)

/**/pressure_loop:
  ros__parameters:
    p_v_per_kpa: 0.04
    i_v_per_kpa_s: 2.0e-06
    d_v_s_per_kpa: 0.0
    valve_centre_v: 5.0
    valve_min_v: 0.0
    valve_max_v: 10.0
    p_start_kpa: 0.0
    reference_delay_samples: 1   # pressure loop answers sample k with P_d(k-1)
    reference_timeout_samples: 5

/**/pam_a/pressure_loop:
  ros__parameters:
    side: a

/**/pam_b/pressure_loop:
  ros__parameters:
    side: b
