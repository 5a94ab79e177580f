# dualpam plant parameters, written by:
#   dualpam calibrate --targets test/data/paper_pid_baseline.csv test/data/paper_pid_ff.csv --method pid pid_ff --params plate_stiffness_nm_per_rad friction_slip_n_per_pa --repeats 5 --seed 0 --cma-evals 16 --lsq-steps 3 --rounds 1 --out out/calibrate
# PlantParams fields, SI units (the unit is in each name); doc/plant.md lists their sources.
plant_params:
  p_atm_pa: 101325.0
  p_supply_gauge_pa: 800000.0
  temperature_k: 293.15
  gas_constant_j_per_kg_k: 287.05
  polytropic_n: 1.2
  thermal_tau_s: 1.0
  rho_ref_kg_per_m3: 1.185
  valve_centre_v: 5.0
  valve_half_span_v: 5.0
  spool_frequency_hz: 115.0
  spool_damping_ratio: 0.7
  spool_hysteresis_fraction: 0.004
  flow_null_offset_v: 0.1
  flow_band_half_width_v: 0.46
  flow_band_fraction: 0.016
  flow_knee_v: 1.9
  flow_knee_fraction: 0.419
  sonic_conductance_m3_per_s_pa: 3.9e-09
  exhaust_conductance_ratio: 0.598
  critical_ratio: 0.3
  laminar_ratio: 0.995
  leakage_l_per_min: 0.5
  ao_hold_s: 0.002
  line_length_m: 2.0
  line_bore_m: 0.0025
  line_delay_s_per_m: 0.0033
  fitting_volume_m3: 1.0e-06
  muscle_length_m: 0.15
  muscle_radius_m: 0.005
  braid_angle_deg: 23.0
  tondu_k: 1.25
  threshold_pressure_pa: 48000.0
  lever_arm_m: 0.007
  plate_stiffness_nm_per_rad: 2.0860313300805373
  bending_mode_hz: 5.1
  bending_damping_ratio: 0.06
  creep_stiffness_nm_per_rad: 0.67
  creep_time_s: 0.6
  friction_stiffness_n_per_m: [731000.0, 209000.0, 73100.0]
  friction_slip_n_per_pa: [2.1478685177356536e-05, 2.1478685177356536e-05, 2.1478685177356536e-05]
  friction_pressure_exponent: 1.43
  friction_ref_pressure_pa: 100000.0
  angle_noise_deg: 0.05
  angle_resolution_deg: 0.015625
  angle_sensor_rate_hz: 499.95
  angle_sensor_latency_s: 0.001
  pressure_noise_pa: 300.0
  friction_variation: 0.02
  stiffness_variation: 0.02
  sample_period_s: 0.002
  substeps: 1
