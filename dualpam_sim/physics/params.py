"""Physical constants of the simulated dual-PAM actuator (`PlantParams`).

Every field carries its unit in its name and its source in the comment above it; doc/plant.md
("Constants") lists them as a table. Internally the physics runs in SI (Pa absolute, m, kg,
rad, s); the plant's interface is volts (doc/architecture.md). Fields marked "calibrated"
were fitted to the paper's PID and PID+FF figures by ``dualpam calibrate`` within the bounds
of `dualpam_sim.calibration.parameters`; the defaults here are that fit (`config/plant.yaml`
holds the same values as a file).
"""
from dataclasses import dataclass, fields

from dualpam_drivers import rig

__all__ = ['PlantParams']


@dataclass(frozen=True)
class PlantParams:
    """Constants of the dual-PAM actuator, its valves, lines, sensors and numerics (SI units)."""

    # --- air and supply ---------------------------------------------------------------------
    #: Atmospheric pressure, Pa (standard atmosphere).
    p_atm_pa: float = rig.P_ATM_PA
    #: Supply pressure, Pa gauge (lab line regulated to 0.8 MPa, the DMSP's rated maximum;
    #: leaves headroom above the 700 kPa pressure limit of `dualpam_drivers.rig`).
    p_supply_gauge_pa: float = 800e3
    #: Air and wall temperature, K (20 degC room).
    temperature_k: float = 293.15
    #: Specific gas constant of dry air, J/(kg K).
    gas_constant_j_per_kg_k: float = 287.05
    #: Polytropic exponent of fast charging/discharging, - (Richer and Hurmuzlu 2000: 1 < n < 1.4).
    polytropic_n: float = 1.2
    #: Time constant of heat exchange pulling the chamber back to wall temperature, s
    #: (small rubber chambers: of order 1 s).
    thermal_tau_s: float = 1.0
    #: Density of air at ISO 8778 reference conditions (100 kPa, 293.15 K), kg/m^3.
    rho_ref_kg_per_m3: float = 1.185

    # --- valve: Festo MPYE-5-M5-010-B, one per PAM --------------------------------------------
    #: Command at which the spool rests centred, V (Festo data sheet: 5 V mid position).
    valve_centre_v: float = 5.0
    #: Command change from centre to full stroke, V (0 V and 10 V are full strokes).
    valve_half_span_v: float = 5.0
    #: Natural frequency of the spool's position loop (second order), Hz (data sheet: limit
    #: frequency 115 Hz for the M5 size at full stroke).
    spool_frequency_hz: float = 115.0
    #: Damping ratio of the spool's position loop, - (assumed 0.7: a -3 dB frequency at the
    #: natural frequency, no visible overshoot).
    spool_damping_ratio: float = 0.7
    #: Hysteresis of the spool position, fraction of the full stroke 0-10 V, - (data sheet:
    #: at most 0.4 %), as a play of that width on the command.
    spool_hysteresis_fraction: float = 0.004
    #: Offset of the flow null from `valve_centre_v`, V (the 2006 catalogue flow curve: 1.6 %
    #: at 5.56 V and 13.5 % at 4.20 V put the null of the low-flow band at about 5.1 V).
    flow_null_offset_v: float = 0.1
    #: Half width of the progressive curve's low-flow band about the null, V (catalogue
    #: curve: about +-0.5 V carry under 3 % of the flow).
    flow_band_half_width_v: float = 0.46
    #: Flow at the edge of the low-flow band, fraction of nominal, - (catalogue: 1.6 % at
    #: 5.56 V); the flow rises linearly from the null to it.
    flow_band_fraction: float = 0.016
    #: Command beyond the null where the curve's slope drops from about 28 %/V to 20 %/V, V
    #: (catalogue curve: at 7 V).
    flow_knee_v: float = 1.9
    #: Flow at the knee, fraction of nominal, - (catalogue: 1.6 % + 28 %/V x 1.44 V); full
    #: stroke (0 V and 10 V) gives 1.
    flow_knee_fraction: float = 0.419
    #: ISO 6358 sonic conductance of one flow path at full stroke, m^3/(s Pa) (data sheet:
    #: nominal flow 100 l/min from 6 to 5 bar gauge, i.e. 0.39 dm^3/(s bar)).
    sonic_conductance_m3_per_s_pa: float = 3.9e-9
    #: Sonic conductance of the exhaust path relative to the supply path, - (the exhaust
    #: ports breathe through M5 silencers; set with the bending mode, see doc/plant.md).
    exhaust_conductance_ratio: float = 0.598
    #: ISO 6358 critical pressure ratio, - (typical spool valve: 0.3).
    critical_ratio: float = 0.3
    #: Pressure ratio above which the flow law is continued linearly to zero (laminar end of
    #: ISO 6358 as in Simscape's pneumatic blocks), - .
    laminar_ratio: float = 0.995
    #: Mid-position leakage of each flow path (supply to muscle, muscle to exhaust), standard
    #: l/min at 6 bar upstream, choked (data sheet: up to 7 l/min; a valve in good order, 0.5);
    #: it fades out toward full stroke.
    leakage_l_per_min: float = 0.5

    # --- AO board and line from valve to muscle -----------------------------------------------
    #: Time from writing a command to the AO board to its output, s (the board latches what
    #: the loop wrote at the next sample clock: one sample, 2 ms at 500 Hz).
    ao_hold_s: float = rig.SAMPLE_PERIOD_S
    #: Length of the tube from valve to muscle, m (assumed: valves on the bench, 2 m).
    line_length_m: float = 2.0
    #: Bore of the tube, m (2.5 mm bore polyurethane tube, 4 mm outside).
    line_bore_m: float = 2.5e-3
    #: Transport delay per metre of tube, s/m (L / c with the wave speed in a small-bore
    #: tube, about 300 m/s: 3.3 ms per metre).
    line_delay_s_per_m: float = 3.3e-3
    #: Volume of the valve port, fittings and the muscle's end caps, m^3 (M5 fittings: about
    #: 1 cm^3); the tube's volume is added to it.
    fitting_volume_m3: float = 1.0e-6

    # --- McKibben muscles (FESTO DMSP-10 class), Tondu-Lopez force ---------------------------
    #: Active length of each muscle at rest, m.
    muscle_length_m: float = 0.15
    #: Inner radius of the bladder at rest, m (DMSP-10: 10 mm inner diameter).
    muscle_radius_m: float = 0.005
    #: Braid angle at rest, deg (Tondu and Lopez 2000 report 20-30 deg).
    braid_angle_deg: float = 23.0
    #: Tondu-Lopez correction of contraction, - (k in (1 - k eps)^2, 1.1-1.4).
    tondu_k: float = 1.25
    #: Pressure the bladder's elasticity takes before the braid pulls, Pa gauge (thick-walled
    #: bladders: 30-60 kPa; set by hand in stage 3 of doc/plant.md's shipped twin).
    threshold_pressure_pa: float = 48e3

    # --- bending mechanics ---------------------------------------------------------------------
    #: Distance from the plate's neutral plane to a muscle axis, m (plate plus muscle radius).
    lever_arm_m: float = 0.007
    #: Bending stiffness of plate, sheath and the muscles' rubber, N m/rad (the steel plate
    #: alone, 0.3 x 20 x 150 mm, has EI/L = 0.06; the sheath and the bladders carry the rest;
    #: calibrated).
    plate_stiffness_nm_per_rad: float = 2.0860313300805373
    #: Natural frequency of the bending mode with both muscles vented, Hz (beam theory: the
    #: plate with the muscles' mass, 5-15 Hz; set near the low end, where the loop's gain
    #: limit falls where the paper found it, by a search on the gain limit and the trends:
    #: doc/plant.md). Sets the inertia J = (k + k_creep) / (2 pi f)^2.
    bending_mode_hz: float = 5.1
    #: Damping ratio of the bending mode, - (lightly damped: 0.05-0.2; set with the
    #: frequency). Sets the viscous damping c = 2 zeta sqrt((k + k_creep) J).
    bending_damping_ratio: float = 0.06
    #: Stiffness of the viscoelastic (creeping) part of the bladders and the sheath, N m/rad: a
    #: spring in series with a dashpot, in parallel with the plate (standard linear solid of
    #: rubber; set with the mode). It holds against fast bending and relaxes under a
    #: steady one.
    creep_stiffness_nm_per_rad: float = 0.67
    #: Relaxation time of the viscoelastic part, s (rubber and fabric creep: 0.05-1 s; set
    #: with the mode).
    creep_time_s: float = 0.6

    # --- braid friction: Maxwell-slip elements per muscle ---------------------------------------
    #: Stiffness of each pre-sliding element, N/m of muscle contraction (pre-sliding
    #: displacements of 0.05-1 mm; set with the mode).
    friction_stiffness_n_per_m: tuple[float, ...] = (7.31e5, 2.09e5, 7.31e4)
    #: Slip force of each element per Pa of gauge pressure at ``friction_ref_pressure_pa`` and
    #: rest geometry, N/Pa (braid friction grows with the pressure pressing the fibres on the
    #: bladder; Tondu and Lopez 2000; calibrated).
    friction_slip_n_per_pa: tuple[float, ...] = (2.1478685177356536e-05,) * 3
    #: Exponent of the pressure dependence of the slip force, - (1 = Coulomb with the pressure
    #: as normal load; above 1 the bladder is pressed ever deeper into the braid's openings).
    friction_pressure_exponent: float = 1.43
    #: Gauge pressure at which ``friction_slip_n_per_pa`` holds, Pa.
    friction_ref_pressure_pa: float = 100e3
    #: Rate dependence of the braid friction, N s/(Pa m): a sliding force of this times the
    #: slip force's normal load (Pa, as ``friction_slip_n_per_pa`` sees it) and the muscle's
    #: contraction speed (m/s) opposes the motion, so the friction of the rubber bladder on the
    #: braid grows with the sliding speed (rubber friction is velocity-strengthening at low
    #: speeds: Grosch 1963; the rate-dependent slip of the generalized Maxwell-slip model:
    #: Al-Bender, Lampaert and Swevers 2005); 0 = rate independent.  Plausible 0-0.05: at the
    #: paper's fastest 8 s reference (about 3 mm/s) up to about twice the shipped elements'
    #: total slip force (6.4e-5 N/Pa).
    friction_rate_n_s_per_pa_m: float = 0.0

    # --- sensors ---------------------------------------------------------------------------------
    #: Angle sensor noise, standard deviation, deg (Bend Labs 1-axis: 0.1 deg class).
    angle_noise_deg: float = 0.05
    #: Resolution of the angle sensor's digital output, deg (Bend Labs: 1/64 deg steps).
    angle_resolution_deg: float = 1.0 / 64.0
    #: Sample rate of the free-running angle sensor, Hz (Bend Labs: up to 500 Hz on its own
    #: clock, not synchronised with the DAQ: 100 ppm off its 500 Hz).
    angle_sensor_rate_hz: float = 499.95
    #: Time from the angle sensor's sample to its value at the DAQ input, s (conversion and
    #: transfer: 1 ms; with the age of the held sample, 1-3 ms of delay in all).
    angle_sensor_latency_s: float = 1.0e-3
    #: Pressure sensor noise, standard deviation, Pa (SMC PSE540: 0.2 % of span class).
    pressure_noise_pa: float = 300.0

    # --- run-to-run variation ---------------------------------------------------------------------
    #: Half width of the uniform per-run variation of friction, fraction.
    friction_variation: float = 0.02
    #: Half width of the uniform per-run variation of plate stiffness, fraction.
    stiffness_variation: float = 0.02

    # --- numerics ---------------------------------------------------------------------------------
    #: Sample period of the DAQ loop, s (500 Hz).
    sample_period_s: float = rig.SAMPLE_PERIOD_S
    #: Integration sub-steps per sample, - .
    substeps: int = 1

    def __hash__(self) -> int:
        # Hashed once: the physics looks its derived constants up by params at every step.
        try:
            return self.__dict__['_hash']
        except KeyError:
            value = hash(tuple(getattr(self, f.name) for f in fields(self)))
            object.__setattr__(self, '_hash', value)
            return value

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if not (isinstance(v, (int, float)) and v == v and abs(v) != float('inf')):
                    raise ValueError(f'PlantParams.{f.name} must be finite, got {value!r}')
        if len(self.friction_stiffness_n_per_m) != len(self.friction_slip_n_per_pa):
            raise ValueError('friction_stiffness_n_per_m and friction_slip_n_per_pa differ '
                             'in length')
        positive = ('p_atm_pa', 'p_supply_gauge_pa', 'temperature_k', 'gas_constant_j_per_kg_k',
                    'thermal_tau_s', 'rho_ref_kg_per_m3', 'valve_half_span_v',
                    'spool_frequency_hz', 'spool_damping_ratio', 'flow_band_half_width_v',
                    'flow_band_fraction', 'flow_knee_v', 'flow_knee_fraction',
                    'sonic_conductance_m3_per_s_pa', 'muscle_length_m', 'muscle_radius_m',
                    'braid_angle_deg', 'tondu_k', 'lever_arm_m', 'line_bore_m',
                    'plate_stiffness_nm_per_rad', 'bending_mode_hz', 'bending_damping_ratio',
                    'sample_period_s', 'substeps', 'exhaust_conductance_ratio',
                    'friction_pressure_exponent', 'friction_ref_pressure_pa',
                    'angle_resolution_deg', 'angle_sensor_rate_hz', 'creep_time_s')
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f'PlantParams.{name} must be > 0, got {getattr(self, name)!r}')
        non_negative = ('ao_hold_s', 'spool_hysteresis_fraction', 'leakage_l_per_min',
                        'line_length_m', 'line_delay_s_per_m', 'fitting_volume_m3',
                        'threshold_pressure_pa',
                        'angle_noise_deg', 'pressure_noise_pa', 'angle_sensor_latency_s',
                        'friction_variation', 'stiffness_variation', 'creep_stiffness_nm_per_rad',
                        'friction_rate_n_s_per_pa_m')
        for name in non_negative:
            if getattr(self, name) < 0:
                raise ValueError(f'PlantParams.{name} must be >= 0, got {getattr(self, name)!r}')
        if not 1.0 <= self.polytropic_n <= 1.4:
            raise ValueError(f'polytropic_n must lie in [1, 1.4], got {self.polytropic_n}')
        if not 0.0 < self.critical_ratio < self.laminar_ratio < 1.0:
            raise ValueError('need 0 < critical_ratio < laminar_ratio < 1')
        centre_room = self.valve_half_span_v - abs(self.flow_null_offset_v)
        if not self.flow_band_half_width_v < self.flow_knee_v < centre_room:
            raise ValueError('need flow_band_half_width_v < flow_knee_v < valve_half_span_v - '
                             '|flow_null_offset_v| (the flow curve must rise inside 0-10 V)')
        if not self.flow_band_fraction < self.flow_knee_fraction < 1.0:
            raise ValueError('need flow_band_fraction < flow_knee_fraction < 1')
        if self.spool_hysteresis_fraction >= 0.5:
            raise ValueError('spool_hysteresis_fraction must be < 0.5 of the stroke')
        if min(self.friction_stiffness_n_per_m) <= 0 or min(self.friction_slip_n_per_pa) < 0:
            raise ValueError('friction element stiffness must be > 0 and slip force >= 0')
        if int(self.substeps) != self.substeps:
            raise ValueError('substeps must be an integer')
