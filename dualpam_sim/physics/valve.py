"""Proportional 5/3 valve (Festo MPYE-5-M5-010-B): spool dynamics, flow curve, ISO 6358 flow.

Spool: the command first passes a play of width ``spool_hysteresis_fraction`` of the stroke
(the data sheet's hysteresis), then drives the spool's position loop, a second-order system
of natural frequency ``spool_frequency_hz`` and damping ratio ``spool_damping_ratio``, on the
normalised position ``s`` in [-1, 1] (``(u - u_centre) / u_half_span``). The update over a
sub-step is exact for a command held over it (matrix exponential), so it is stable at any step.

Flow curve: the spool position, read as the command volts it stands for, opens the supply
path (above the flow null) or the exhaust path (below it) by a progressive fraction of full
stroke: linear from 0 at the null to ``flow_band_fraction`` at +-``flow_band_half_width_v``
(the low-flow band), then to ``flow_knee_fraction`` at +-``flow_knee_v``, then to 1 at 0 V and
10 V. Around the centre both paths leak (``leakage_l_per_min``), fading out toward full stroke.

Flow: ISO 6358, ``mdot = C rho_ref p_up phi(p_down / p_up)`` (temperature factor 1 at room
temperature) with ``phi = 1`` when choked (ratio <= b) and ``sqrt(1 - ((r - b)/(1 - b))^2)``
above, continued linearly to zero beyond the laminar ratio so the flow is Lipschitz at equal
pressures. Pressures in Pa absolute, mass flow in kg/s.
"""
import math
from functools import lru_cache

import numpy as np
from scipy.linalg import expm

from dualpam_drivers.compiled import compiled
from dualpam_sim.physics.params import PlantParams

__all__ = ['LEAK_TEST_PRESSURE_PA', 'flow_curve_knots', 'leakage_conductance', 'mass_flow',
           'opening', 'play_update', 'spool_matrix', 'spool_step', 'spool_target',
           'valve_constants', 'valve_mass_flow']

#: Upstream pressure at which the data sheet states the leakage, Pa gauge (6 bar).
LEAK_TEST_PRESSURE_PA = 600e3

# Where `valve_constants` puts each number.
(CENTRE, HALF_SPAN, INV_HALF_SPAN, PLAY_HALF, G_SUPPLY, G_EXHAUST, G_LEAK, P_SUPPLY, P_ATM,
 CRITICAL, INV_ONE_MINUS_B, X_MAX, INV_ONE_MINUS_R_LAM) = range(13)


def flow_curve_knots(params: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Knots of the progressive flow curve: command volts (V) and signed opening (-).

    Positive openings connect the muscle to supply, negative ones to exhaust; the curve is
    linear between the knots: full stroke -1, knee, band edge, null 0, band edge, knee, +1.
    """
    null = params.valve_centre_v + params.flow_null_offset_v
    band, knee = params.flow_band_half_width_v, params.flow_knee_v
    fb, fk = params.flow_band_fraction, params.flow_knee_fraction
    low = params.valve_centre_v - params.valve_half_span_v
    high = params.valve_centre_v + params.valve_half_span_v
    volts = np.array([low, null - knee, null - band, null, null + band, null + knee, high])
    return volts, np.array([-1.0, -fk, -fb, 0.0, fb, fk, 1.0])


def leakage_conductance(params: PlantParams) -> float:
    """Sonic conductance of each path's mid-position leakage, m^3/(s Pa).

    Choked flow carries ``Q_ANR = C p_up`` standard m^3/s, so the data sheet's leakage at
    6 bar gauge gives ``C = Q_ANR / (600 kPa + p_atm)``.
    """
    q_anr_m3_per_s = params.leakage_l_per_min * 1e-3 / 60.0
    return q_anr_m3_per_s / (LEAK_TEST_PRESSURE_PA + params.p_atm_pa)


def spool_matrix(params: PlantParams, h: float) -> np.ndarray:
    """Exact transition over ``h`` s of (position - target, rate) of the spool, 2 x 2.

    The spool obeys ``s'' = w^2 (target - s) - 2 zeta w s'`` with ``w = 2 pi f``.
    """
    w = 2.0 * math.pi * params.spool_frequency_hz
    return expm(np.array([[0.0, 1.0], [-w * w, -2.0 * params.spool_damping_ratio * w]]) * h)


@lru_cache(maxsize=32)
def valve_constants(params: PlantParams) -> np.ndarray:
    """The valve's numbers as the compiled functions read them (index constants above):
    centre and half span V, play half width V, mass conductances kg/(s Pa), supply and
    atmosphere Pa absolute, and the ISO 6358 ratios."""
    g = params.sonic_conductance_m3_per_s_pa * params.rho_ref_kg_per_m3
    b, r_lam = params.critical_ratio, params.laminar_ratio
    out = np.array([params.valve_centre_v, params.valve_half_span_v,
                    1.0 / params.valve_half_span_v,
                    params.spool_hysteresis_fraction * params.valve_half_span_v,
                    g, g * params.exhaust_conductance_ratio,
                    leakage_conductance(params) * params.rho_ref_kg_per_m3,
                    params.p_atm_pa + params.p_supply_gauge_pa, params.p_atm_pa, b,
                    1.0 / (1.0 - b), (r_lam - b) / (1.0 - b), 1.0 / (1.0 - r_lam)])
    out.flags.writeable = False
    return out


@compiled
def play_update(y: float, u: float, half_width: float) -> float:
    """Output of a play (backlash) operator, V: `y` (the last output) moves only once the
    input `u` is `half_width` away, all in V."""
    return min(max(y, u - half_width), u + half_width)


@compiled
def spool_target(u_volts: float, centre_v: float, inv_half_span: float) -> float:
    """Spool position a constant command `u_volts` (V) drives toward, in [-1, 1]."""
    return min(max((u_volts - centre_v) * inv_half_span, -1.0), 1.0)


@compiled
def spool_step(s: float, rate: float, target: float,
               matrix: np.ndarray) -> tuple[float, float]:
    """Spool position (-) and rate (1/s) after one sub-step toward `target` (-); `matrix` is
    `spool_matrix` for the sub-step."""
    e = s - target
    return (target + matrix[0, 0] * e + matrix[0, 1] * rate,
            matrix[1, 0] * e + matrix[1, 1] * rate)


@compiled
def opening(s: float, c: np.ndarray, knots_v: np.ndarray, knots_f: np.ndarray) -> float:
    """Signed opening of the flow curve at spool position `s` (`flow_curve_knots`, linear
    between them; numpy.interp's arithmetic): > 0 toward supply, < 0 toward exhaust."""
    x = c[CENTRE] + c[HALF_SPAN] * s
    last = knots_v.shape[0] - 1
    if x > knots_v[last]:
        return knots_f[last]
    if x < knots_v[0]:
        return knots_f[0]
    j = 0
    while j < last and knots_v[j + 1] <= x:
        j += 1
    if j == last or knots_v[j] == x:
        return knots_f[j]
    slope = (knots_f[j + 1] - knots_f[j]) / (knots_v[j + 1] - knots_v[j])
    return slope * (x - knots_v[j]) + knots_f[j]


@compiled
def mass_flow(g: float, p_1: float, p_2: float, c: np.ndarray) -> float:
    """ISO 6358 mass flow from port 1 to port 2 (negative from 2 to 1), kg/s, through a path
    of mass conductance `g` [kg/(s Pa)]; pressures Pa absolute."""
    hi = p_1 if p_1 >= p_2 else p_2
    ratio = ((p_1 + p_2) - hi) / hi
    x = min(max((ratio - c[CRITICAL]) * c[INV_ONE_MINUS_B], 0.0), c[X_MAX])
    phi = math.sqrt(1.0 - x * x) * min(1.0, (1.0 - ratio) * c[INV_ONE_MINUS_R_LAM])
    return math.copysign(g * hi * phi, p_1 - p_2)


@compiled
def valve_mass_flow(s: float, p_chamber: float, c: np.ndarray, knots_v: np.ndarray,
                    knots_f: np.ndarray) -> float:
    """Net mass flow into a chamber at pressure `p_chamber` [Pa absolute] through the valve at
    spool position `s` (-), kg/s: supply path in, exhaust path out, both leaking near centre."""
    f = opening(s, c, knots_v, knots_f)
    leak = c[G_LEAK] * max(1.0 - abs(s), 0.0)
    return (mass_flow(c[G_SUPPLY] * max(f, 0.0) + leak, c[P_SUPPLY], p_chamber, c)
            - mass_flow(c[G_EXHAUST] * max(-f, 0.0) + leak, p_chamber, c[P_ATM], c))
