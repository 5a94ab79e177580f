"""The simulated dual-PAM actuator: state, the compiled step and the `Plant` class.

One call of :func:`step` is one 2 ms DAQ sample: the AO board quantises the valve commands,
the line delays them (`dualpam_sim.physics.line`), then ``params.substeps`` fixed sub-steps
integrate, per muscle, the valve (play, second-order spool: exact update), the chamber (mass
and Richer-Hurmuzlu pressure, explicit Euler), the bending (semi-implicit Euler: velocity
first, then angle) and the braid friction (Maxwell-slip elements updated with the angle
increment); finally the free-running angle sensor, the pressure sensors and the AI board make
volts (`dualpam_sim.physics.sensors`).

Units inside: SI, pressures absolute. `PlantState` exposes angle in deg and gauge pressures in
kPa for tests and plots.

One source: `plant_step` is that sample for one run, compiled (`dualpam_drivers.compiled`)
over a flat state row (`StateLayout`) and the constants of `plant_constants`; the plant node,
the rig emulator, the experiments' closed loop, calibration and tuning all run it.  Change the
physics in the component modules it calls, once.
"""
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from dualpam_drivers import rig
from dualpam_drivers.compiled import compiled
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_sim.physics import chamber, hysteresis, line, mckibben, mechanics, sensors, valve
from dualpam_sim.physics.params import PlantParams

__all__ = ['Plant', 'PlantConstants', 'PlantState', 'StateLayout', 'plant_batch',
           'plant_constants', 'plant_read', 'plant_read_batch', 'plant_step', 'state_of',
           'vented_rows']


@dataclass(frozen=True)
class PlantState:
    """True state of ``n`` independent actuators (arrays; ``(n, 2)`` columns are A, B)."""

    #: Normalised spool positions in [-1, 1] (+1 full to supply), shape (n, 2).
    spool: np.ndarray
    #: Spool rates, 1/s, shape (n, 2).
    spool_rate: np.ndarray
    #: Output of the spool's hysteresis play (the command the spool follows), V, shape (n, 2).
    spool_play_v: np.ndarray
    #: AO commands of this and the previous samples (newest first), V, shape (n, 2, M): the
    #: line's transport delay reads them.
    command_history_v: np.ndarray
    #: Air mass in each chamber, kg, shape (n, 2): the time integral of the valve mass flow.
    mass_kg: np.ndarray
    #: Chamber pressures, Pa absolute, shape (n, 2).
    p_pa: np.ndarray
    #: Bending angle, rad, shape (n,); positive toward A.
    theta_rad: np.ndarray
    #: Bending rate, rad/s, shape (n,).
    omega_rad_s: np.ndarray
    #: Dashpot position of the bladders' and sheath's viscoelastic branch, rad, shape (n,).
    creep_rad: np.ndarray
    #: Maxwell-slip element deflections, m of contraction, shape (n, 2, M).
    friction_z_m: np.ndarray
    #: Bending angle at the ends of the last sub-steps (newest first), rad, shape (n, H).
    angle_history_rad: np.ndarray
    #: The angle sensor's output held at the DAQ input, deg, shape (n,).
    angle_reading_deg: np.ndarray
    #: Index of the sensor sample held (-1 before the first), shape (n,).
    angle_sample_index: np.ndarray
    #: Sampling phase of the free-running angle sensor, fraction of its period, shape (n,).
    sensor_phase: np.ndarray
    #: DAQ samples since the vented start, shape (n,).
    sample_index: np.ndarray
    #: Per-run factor on the plate stiffness (drawn from the seed), shape (n,).
    stiffness_scale: np.ndarray
    #: Per-run factor on the braid friction (drawn from the seed), shape (n,).
    friction_scale: np.ndarray

    @property
    def angle_deg(self) -> np.ndarray:
        """Bending angle, deg, shape (n,)."""
        return np.rad2deg(self.theta_rad)

    def p_gauge_kpa(self, p_atm_pa: float = rig.P_ATM_PA) -> np.ndarray:
        """Gauge pressures of A and B, kPa, shape (n, 2), for atmosphere `p_atm_pa` [Pa]."""
        return (self.p_pa - p_atm_pa) * 1e-3

    @property
    def p_a_kpa(self) -> np.ndarray:
        """Gauge pressure of A, kPa (standard atmosphere), shape (n,)."""
        return self.p_gauge_kpa()[:, 0]

    @property
    def p_b_kpa(self) -> np.ndarray:
        """Gauge pressure of B, kPa (standard atmosphere), shape (n,)."""
        return self.p_gauge_kpa()[:, 1]


# One run's state row: these scalars, then both sides' command histories, both sides'
# friction elements and the angle history (`StateLayout` gives where).
(SPOOL, _SPOOL_B, RATE, _RATE_B, PLAY, _PLAY_B, MASS, _MASS_B, PRESSURE, _PRESSURE_B, THETA,
 OMEGA, CREEP, READING, READING_INDEX, PHASE, SAMPLE, K_SCALE, F_SCALE) = range(19)
_HEAD = 19
# The plant-level numbers of `plant_constants` (`PlantConstants.c`).
(H, PERIOD, SUBSTEPS, P_ATM, P_FLOOR, RT, POLY_N, THERMAL_TAU, CPR, LEVER, K_PLATE, K_CREEP,
 CREEP_GAIN, H_PER_J, DAMPING_DEN, DEAD_VOLUME, FRICTION_P_REF, GAMMA, LATENCY, SENSOR_RATE,
 NOISE_DEG, STEP_DEG, NOISE_KPA, N_COMMANDS, N_ELEMENTS, N_ANGLES, FRICTION_RATE) = range(27)


class StateLayout(NamedTuple):
    """Where each part of a run's state row lies (offsets and lengths, floats)."""

    commands: int      #: offset of side A's command history (B's follows), V
    n_commands: int    #: commands kept per side
    elements: int      #: offset of side A's friction elements (B's follows), m
    n_elements: int    #: friction elements per side
    angles: int        #: offset of the angle history (newest first), rad
    n_angles: int      #: angles kept
    size: int          #: row length

    @classmethod
    def of(cls, params: PlantParams) -> 'StateLayout':
        """The layout for `params` (its delay, friction elements and sensor history)."""
        hc, m = line.history_length(params), len(params.friction_stiffness_n_per_m)
        ha = sensors.history_length(params)
        return cls(_HEAD, hc, _HEAD + 2 * hc, m, _HEAD + 2 * hc + 2 * m, ha,
                   _HEAD + 2 * hc + 2 * m + ha)


class PlantConstants(NamedTuple):
    """Every per-params number of the step, as the compiled code reads them."""

    c: np.ndarray           #: plant-level numbers (index constants of this module)
    valve: np.ndarray       #: `valve.valve_constants`
    knots_v: np.ndarray     #: flow curve knots, V
    knots_f: np.ndarray     #: flow curve openings, -
    spool: np.ndarray       #: (2, 2) exact spool transition over a sub-step
    muscle: np.ndarray      #: `mckibben.muscle_constants`
    taps: np.ndarray        #: (substeps, n_commands) weights of the line's delay
    stiffness: np.ndarray   #: (M,) friction element stiffnesses, N/m
    slip_per_pa: np.ndarray  #: (M,) slip limit per Pa of normal load, m/Pa


@lru_cache(maxsize=32)
def plant_constants(params: PlantParams) -> PlantConstants:
    """The constants of `plant_step` for `params` (cached per params)."""
    layout = StateLayout.of(params)
    h = params.sample_period_s / params.substeps
    h_per_j = h / mechanics.inertia_kg_m2(params)
    stiffness = np.asarray(params.friction_stiffness_n_per_m, dtype=float)
    c = np.array([
        h, params.sample_period_s, params.substeps, params.p_atm_pa, 0.05 * params.p_atm_pa,
        params.gas_constant_j_per_kg_k * params.temperature_k, params.polytropic_n,
        params.thermal_tau_s, params.lever_arm_m / params.muscle_length_m, params.lever_arm_m,
        params.plate_stiffness_nm_per_rad, params.creep_stiffness_nm_per_rad,
        mechanics.creep_gain(params, h), h_per_j,
        1.0 + h_per_j * mechanics.damping_nms_per_rad(params), line.dead_volume_m3(params),
        params.friction_ref_pressure_pa, params.friction_pressure_exponent,
        params.angle_sensor_latency_s, params.angle_sensor_rate_hz, params.angle_noise_deg,
        params.angle_resolution_deg, 1e-3 * params.pressure_noise_pa, layout.n_commands,
        layout.n_elements, layout.n_angles,
        params.lever_arm_m ** 2 * params.friction_rate_n_s_per_pa_m])
    knots_v, knots_f = valve.flow_curve_knots(params)
    return PlantConstants(
        c, valve.valve_constants(params), knots_v, knots_f,
        valve.spool_matrix(params, h), mckibben.muscle_constants(params),
        line.delay_weights(params), stiffness,
        np.asarray(params.friction_slip_n_per_pa, dtype=float) / stiffness)


@compiled
def _volume(eps: float, dead_volume_m3: float, muscle: np.ndarray) -> float:
    """Chamber volume, m^3: the line and fittings `dead_volume_m3` plus the muscle (constants
    `muscle`) at contraction `eps`."""
    return dead_volume_m3 + mckibben.volume_m3(eps, muscle)


@compiled
def plant_read(row: np.ndarray, k: PlantConstants, noise: np.ndarray, ai: np.ndarray) -> None:
    """The AI volts of one run's state `row` into `ai` ([angle, pressure A, pressure B], V),
    with standard normal draws `noise` (3; the pressures use the last two)."""
    c = k.c
    ai[0] = sensors.analog_input(row[READING], False, 0.0, 0.0)
    for side in range(2):
        ai[1 + side] = sensors.analog_input((row[PRESSURE + side] - c[P_ATM]) * 1e-3, True,
                                            noise[1 + side], c[NOISE_KPA])


@compiled
def plant_read_batch(rows: np.ndarray, k: PlantConstants, noise: np.ndarray,
                     ai: np.ndarray) -> None:
    """`plant_read` for every run i: row i of `rows`, `noise` and `ai` (n, 3)."""
    for i in range(rows.shape[0]):
        plant_read(rows[i], k, noise[i], ai[i])


@compiled
def plant_step(row: np.ndarray, k: PlantConstants, ao_a: float, ao_b: float,
               noise: np.ndarray, ai: np.ndarray) -> None:
    """One DAQ sample of one run with valve volts `ao_a`, `ao_b` (V, quantised and clipped to
    0-10 V as the AO board does): `row` advanced in place, the AI volts into `ai` (3, V);
    `noise` are the sample's standard normal draws [angle, pressure A, pressure B]."""
    c, vc, mc = k.c, k.valve, k.muscle
    hc, n_el, ha = int(c[N_COMMANDS]), int(c[N_ELEMENTS]), int(c[N_ANGLES])
    n_sub, h, p_atm = int(c[SUBSTEPS]), c[H], c[P_ATM]
    cmd, el = _HEAD, _HEAD + 2 * hc
    angles = el + 2 * n_el
    for side in range(2):                         # the newest command first
        base = cmd + side * hc
        for j in range(hc - 1, 0, -1):
            row[base + j] = row[base + j - 1]
        row[base] = scaling.quantize_ao(ao_a if side == 0 else ao_b)
    for j in range(ha - 1, n_sub - 1, -1):        # room for this sample's angles
        row[angles + j] = row[angles + j - n_sub]
    k_plate = c[K_PLATE] * row[K_SCALE]
    theta, omega, creep = row[THETA], row[OMEGA], row[CREEP]
    eps = c[CPR] * theta
    mdot_a = mdot_b = pull_a = pull_b = 0.0
    for sub in range(n_sub):
        rate_damping = 0.0                        # the rate-dependent friction, N m s/rad
        for side in range(2):
            # the valve (play, spool, flow) with the pressure at the sub-step's start
            delayed = 0.0
            for j in range(hc):
                w = k.taps[sub, j]
                if w > 1e-12:
                    delayed = delayed + w * row[cmd + side * hc + j]
            play = valve.play_update(row[PLAY + side], delayed, vc[valve.PLAY_HALF])
            target = valve.spool_target(play, vc[valve.CENTRE], vc[valve.INV_HALF_SPAN])
            s, rate = valve.spool_step(row[SPOOL + side], row[RATE + side], target, k.spool)
            row[SPOOL + side], row[RATE + side], row[PLAY + side] = s, rate, play
            p = row[PRESSURE + side]
            mdot = valve.valve_mass_flow(s, p, vc, k.knots_v, k.knots_f)
            z = row[el + side * n_el:el + (side + 1) * n_el]
            pull = (mckibben.force_n(p - p_atm, eps if side == 0 else -eps, mc)
                    - hysteresis.friction_force(z, k.stiffness))
            if c[FRICTION_RATE] > 0.0:
                rate_damping = rate_damping + hysteresis.rate_damping(
                    p - p_atm, eps if side == 0 else -eps, c[FRICTION_P_REF], c[GAMMA],
                    row[F_SCALE] * c[FRICTION_RATE], mc)
            if side == 0:
                mdot_a, pull_a = mdot, pull
            else:
                mdot_b, pull_b = mdot, pull
        # the bending: semi-implicit Euler, then the viscoelastic branch
        omega = mechanics.omega_update(theta, omega, pull_a, pull_b, creep, c[LEVER],
                                       k_plate, c[K_CREEP], c[H_PER_J],
                                       c[DAMPING_DEN] + c[H_PER_J] * rate_damping)
        theta_new = theta + h * omega
        creep = creep + (theta_new - creep) * c[CREEP_GAIN]
        eps_new = c[CPR] * theta_new
        dtheta = c[LEVER] * (theta_new - theta)
        for side in range(2):
            e0, e1 = (eps, eps_new) if side == 0 else (-eps, -eps_new)
            v0, v1 = _volume(e0, c[DEAD_VOLUME], mc), _volume(e1, c[DEAD_VOLUME], mc)
            p, m = row[PRESSURE + side], row[MASS + side]
            mdot = mdot_a if side == 0 else mdot_b
            rate_p = chamber.pressure_rate(p, m, 0.5 * (v0 + v1), (v1 - v0) / h, mdot, c[RT],
                                           c[POLY_N], c[THERMAL_TAU])
            p = max(p + h * rate_p, c[P_FLOOR])
            row[PRESSURE + side], row[MASS + side] = p, m + h * mdot
            # the braid friction: Maxwell-slip elements with the pressure-dependent slip force
            normal = (hysteresis.normal_load_pa(p - p_atm, c[FRICTION_P_REF], c[GAMMA])
                      * mckibben.contact_area_ratio(e1, mc))
            hysteresis.slip_update(row[el + side * n_el:el + (side + 1) * n_el],
                                   dtheta if side == 0 else -dtheta, normal, row[F_SCALE],
                                   k.slip_per_pa)
        theta, eps = theta_new, eps_new
        row[angles + n_sub - 1 - sub] = theta
    row[THETA], row[OMEGA], row[CREEP] = theta, omega, creep
    # the free-running angle sensor, then the AI board
    row[SAMPLE] += 1.0
    t_s = row[SAMPLE] * c[PERIOD]
    index = sensors.angle_sample_index(t_s, row[PHASE], c[LATENCY], c[SENSOR_RATE])
    if index != row[READING_INDEX]:
        row[READING] = sensors.angle_sample(index, row[PHASE], t_s, row[angles:angles + ha],
                                            noise[0], h, c[SENSOR_RATE], c[NOISE_DEG],
                                            c[STEP_DEG])
    row[READING_INDEX] = index
    plant_read(row, k, noise, ai)


@compiled
def plant_batch(rows: np.ndarray, k: PlantConstants, ao_volts: np.ndarray, noise: np.ndarray,
                ai: np.ndarray) -> None:
    """`plant_step` for every run i: row i of `rows`, `ao_volts` (n, 2), `noise` and `ai`
    (n, 3)."""
    for i in range(rows.shape[0]):
        plant_step(rows[i], k, ao_volts[i, 0], ao_volts[i, 1], noise[i], ai[i])


def vented_rows(params: PlantParams, n: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """State rows (n, `StateLayout.size`) of ``n`` runs: both muscles at atmosphere, plate
    straight, valves centred, friction relaxed.

    With ``rng`` (a ``numpy.random.Generator``) the per-run stiffness and friction factors are
    drawn uniformly within ``params.stiffness_variation`` and ``params.friction_variation``,
    then the angle sensor's sampling phase uniformly in [0, 1); without it the factors are 1 and
    the phase 0.
    """
    layout, k = StateLayout.of(params), plant_constants(params)
    rows = np.zeros((n, layout.size))
    if rng is not None:
        rows[:, K_SCALE] = 1.0 + params.stiffness_variation * rng.uniform(-1.0, 1.0, n)
        rows[:, F_SCALE] = 1.0 + params.friction_variation * rng.uniform(-1.0, 1.0, n)
        rows[:, PHASE] = rng.uniform(0.0, 1.0, n)
    else:
        rows[:, K_SCALE] = rows[:, F_SCALE] = 1.0
    volume = _volume(0.0, k.c[DEAD_VOLUME], k.muscle)
    rows[:, PLAY:PLAY + 2] = params.valve_centre_v
    rows[:, layout.commands:layout.elements] = params.valve_centre_v
    rows[:, PRESSURE:PRESSURE + 2] = params.p_atm_pa
    rows[:, MASS:MASS + 2] = chamber.mass_at_rest(params.p_atm_pa, volume, k.c[RT])
    rows[:, READING_INDEX] = [sensors.angle_sample_index(0.0, phase, k.c[LATENCY],
                                                         k.c[SENSOR_RATE])
                              for phase in rows[:, PHASE]]
    return rows


def state_of(rows: np.ndarray, params: PlantParams) -> PlantState:
    """The `PlantState` (fresh arrays) of state rows (n, `StateLayout.size`)."""
    lay = StateLayout.of(params)
    pair = lambda at: rows[:, at:at + 2].copy()                          # noqa: E731
    n = rows.shape[0]
    return PlantState(
        spool=pair(SPOOL), spool_rate=pair(RATE), spool_play_v=pair(PLAY),
        command_history_v=rows[:, lay.commands:lay.elements].reshape(n, 2, lay.n_commands),
        mass_kg=pair(MASS), p_pa=pair(PRESSURE), theta_rad=rows[:, THETA].copy(),
        omega_rad_s=rows[:, OMEGA].copy(), creep_rad=rows[:, CREEP].copy(),
        friction_z_m=rows[:, lay.elements:lay.angles].reshape(n, 2, lay.n_elements),
        angle_history_rad=rows[:, lay.angles:lay.size].copy(),
        angle_reading_deg=rows[:, READING].copy(),
        angle_sample_index=rows[:, READING_INDEX].astype(np.int64),
        sensor_phase=rows[:, PHASE].copy(), sample_index=rows[:, SAMPLE].astype(np.int64),
        stiffness_scale=rows[:, K_SCALE].copy(), friction_scale=rows[:, F_SCALE].copy())


class Plant:
    """``n`` simulated dual-PAM actuators stepped together at the DAQ rate.

    Parameters
    ----------
    params : PlantParams, optional
        Physical constants (default: `PlantParams()`).
    n : int
        Number of independent runs stepped in parallel.
    seed : int or sequence of int
        Seed of the per-run plant variations and of the sensor noise; the same seed gives the
        same trajectory for the same commands.
    """

    def __init__(self, params: PlantParams | None = None, n: int = 1,
                 seed: int | tuple[int, ...] = 0) -> None:
        if int(n) != n or n < 1:
            raise ValueError(f'n must be a positive integer, got {n!r}')
        self.params = PlantParams() if params is None else params
        self.n = int(n)
        self._k = plant_constants(self.params)
        self._ai = np.empty((self.n, 3))
        self.reset(seed)

    @property
    def state(self) -> PlantState:
        """The true state (fresh arrays)."""
        return state_of(self._rows, self.params)

    def set_variation(self, stiffness_scale: ArrayLike, friction_scale: ArrayLike) -> None:
        """Put per-run factors on the plate stiffness and the braid friction (-, broadcast over
        the runs) in the place of the seed's draws, until the next `reset`."""
        self._rows[:, K_SCALE] = stiffness_scale
        self._rows[:, F_SCALE] = friction_scale

    def reset(self, seed: int | tuple[int, ...] | None = None) -> np.ndarray:
        """Vent both muscles and straighten the plate; re-seed when ``seed`` is given.

        Returns the AI volts of the vented state, shape (n, 3) (as `read`).
        """
        if seed is not None:
            self.seed = seed
        self._rng = np.random.default_rng(self.seed)
        self._rows = vented_rows(self.params, self.n, self._rng)
        return self.read()

    def read(self) -> np.ndarray:
        """AI volts of the current state without advancing, shape (n, 3)."""
        plant_read_batch(self._rows, self._k, self._rng.standard_normal((self.n, 3)), self._ai)
        return self._ai.copy()

    def step(self, ao_volts: ArrayLike) -> np.ndarray:
        """One sample with valve volts (n, 2) (or (2,) for all runs); returns AI volts (n, 3)."""
        ao = np.array(np.broadcast_to(np.asarray(ao_volts, dtype=float), (self.n, 2)))
        if not np.all(np.isfinite(ao)):
            raise ValueError('ao_volts must be finite')
        plant_batch(self._rows, self._k, ao, self._rng.standard_normal((self.n, 3)), self._ai)
        return self._ai.copy()

    def compile_now(self) -> None:
        """Compile (or load from the cache) the node's path now, on a scratch plant of these
        params, so that the first real sample does not wait for numba."""
        centre = self.params.valve_centre_v
        Plant(self.params).step_one(centre, centre)

    def step_one(self, ao_a: float, ao_b: float) -> list[float]:
        """`step` of the first run on floats (the plant node's path): valve volts of A and B
        (V) in, the AI volts ``[angle, pressure A, pressure B]`` (V) out; with ``n = 1`` the
        same draws and trajectory as `step`."""
        if not (math.isfinite(ao_a) and math.isfinite(ao_b)):
            raise ValueError('ao_volts must be finite')
        ai = self._ai[0]
        plant_step(self._rows[0], self._k, ao_a, ao_b, self._rng.standard_normal(3), ai)
        return ai.tolist()
