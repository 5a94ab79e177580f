# dualpam on the real rig: the DAQ driver's Contec backend (doc/rig.md).  ROS params-file
# format; load after config/dualpam.yaml.  Every `rig.*` parameter is read-only: boards,
# wiring, calibration and trip limits are fixed while the driver runs.  Units are in the names.
# `dualpam_drivers.daq.rig_config` holds the table (descriptions, ranges) and reads this file
# without ROS (`load_rig_file`).
#
# `dualpam rig --config config/rig.yaml` starts the graph on the rig with it (disarmed);
# `dualpam rig check --config config/rig.yaml` reads every channel first.

/**/daq_driver:
  ros__parameters:
    backend: contec
    sample_rate_hz: 500.0        # the AI board's sampling clock: 2000 us
    rig:
      # --- boards (Contec API-AIO(LNX)) ---
      library: libcaio.so        # a path, or a name the dynamic loader finds
      ai_device: AIO000          # AI-1616L-LPE, name as in /proc/contec_aio.config
      ao_device: AIO001          # AO-1608L-LPE
      ai_range: PM10             # +-10 V
      ao_range: PM10             # +-10 V (the AO-1608L-LPE's range); valve commands stay 0-10 V
      sampling: board_clock      # or `software`: AioMultiAiEx on a monotonic absolute-time loop
      clock_timeout_samples: 10  # trip when no sample for 10 periods (20 ms)
      first_sample_timeout_s: 1.0  # but wait 1 s for the first sample (board start-up)
      max_backlog_samples: 5     # trip when 5 sample sets wait at once (10 ms behind)
      guardian: true             # the dead-man guardian writes safe_v if the driver dies
      # --- wiring (doc/rig.md, "Wiring") ---
      ai_channel_pressure_a: 0   # SMC PSE540A-R06 on PAM A
      ai_channel_pressure_b: 1   # SMC PSE540A-R06 on PAM B
      ai_channel_angle: 2        # used only with angle_source: ai
      ao_channel_valve_a: 0      # Festo MPYE-5-M5-010-B of PAM A
      ao_channel_valve_b: 1      # Festo MPYE-5-M5-010-B of PAM B
      valve_a_reversed: false    # true if PAM A sits on the port that pressurises below 5 V
      valve_b_reversed: false
      # --- pressure calibration: P [kPa gauge] = (V - offset_v) * kpa_per_v ---
      pressure_a_offset_v: 1.0
      pressure_a_kpa_per_v: 250.0
      pressure_b_offset_v: 1.0
      pressure_b_kpa_per_v: 250.0
      # --- angle sensor (Bend Labs one-axis) ---
      angle_source: i2c          # i2c | serial | ai
      angle_i2c_bus: /dev/i2c-1
      angle_i2c_address: 18      # 0x12
      angle_i2c_mode: free_run   # or polled
      angle_rate_hz: 500.0
      angle_serial_port: /dev/ttyACM0
      angle_serial_baud: 115200
      # two-point calibration: raw reading (deg from the sensor; V for ai) at two true angles
      angle_cal_raw_1: 0.0
      angle_cal_deg_1: 0.0
      angle_cal_raw_2: 90.0
      angle_cal_deg_2: 90.0
      # --- safety (doc/rig.md, "What each trip means") ---
      safe_v: 0.0                # valve command while disarmed or tripped: full exhaust
      p_trip_kpa: 750.0          # above the 700 kPa reference limit, below the 1 MPa sensor
      sensor_margin_v: 0.25      # a pressure sensor outside 0.75-5.25 V: broken wire
      angle_trip_min_deg: -100.0
      angle_trip_max_deg: 100.0
      angle_stale_samples: 10    # no new angle sample for 10 samples (20 ms)

# The loops hold at their start while the rig is not armed (doc/rig.md, "Arming").
/**/position_loop:
  ros__parameters:
    hold_while_disarmed: true

/**/pressure_loop:
  ros__parameters:
    hold_while_disarmed: true
