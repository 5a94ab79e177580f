"""Proportional 5/3 valve (Festo MPYE-5-M5-010-B): spool dynamics and ISO 6358 mass flow.

Spool: first-order lag of the normalised position ``s`` in [-1, 1] toward the command
``(u - u_centre) / u_half_span``, integrated exactly over a sub-step (stable for any step).
``s > 0`` opens the muscle port to supply, ``s < 0`` to exhaust; an overlap keeps both closed
near the centre, where only a small leakage flows on both paths (none at full stroke).

Flow: ISO 6358, ``mdot = C rho_ref p_up phi(p_down / p_up)`` (temperature factor 1 at room
temperature) with ``phi = 1`` when choked (ratio <= b) and ``sqrt(1 - ((r - b)/(1 - b))^2)``
above, continued linearly to zero beyond the laminar ratio so the flow is Lipschitz at equal
pressures. Pressures in Pa absolute, mass flow in kg/s.
"""
import numpy as np


def spool_step(s, u_volts, params, h):
    """Spool position after a sub-step of ``h`` s at valve command ``u_volts`` (V)."""
    target = np.clip((u_volts - params.valve_centre_v) / params.valve_half_span_v, -1.0, 1.0)
    return target + (s - target) * np.exp(-h / params.spool_tau_s)


def path_openings(s, params):
    """Fractions of full-stroke conductance of the supply and exhaust paths, each in [0, 1 + leak].

    Beyond the overlap a path opens linearly with the spool; across the lands a leakage of
    ``leakage_fraction`` flows at the centre and fades out toward full stroke.
    """
    lap = params.spool_overlap
    leak = params.leakage_fraction
    open_supply = np.clip((s - lap) / (1.0 - lap), 0.0, 1.0)
    open_exhaust = np.clip((-s - lap) / (1.0 - lap), 0.0, 1.0)
    leakage = leak * np.maximum(1.0 - np.abs(s), 0.0)
    return open_supply + leakage, open_exhaust + leakage


def flow_function(ratio, b, r_lam):
    """ISO 6358 flow function phi of the pressure ratio p_down/p_up in [0, 1] (dimensionless)."""
    ratio = np.minimum(ratio, 1.0)
    sub = np.clip((np.minimum(ratio, r_lam) - b) / (1.0 - b), 0.0, None)
    phi = np.sqrt(1.0 - sub * sub)
    return np.where(ratio > r_lam, phi * (1.0 - ratio) / (1.0 - r_lam), phi)


def mass_flow(conductance, p_1, p_2, params):
    """Mass flow from port 1 to port 2, kg/s (negative when it runs from 2 to 1).

    ``conductance`` is the sonic conductance of the path, m^3/(s Pa); pressures in Pa absolute.
    """
    p_up = np.maximum(p_1, p_2)
    p_down = np.minimum(p_1, p_2)
    phi = flow_function(p_down / p_up, params.critical_ratio, params.laminar_ratio)
    return np.sign(p_1 - p_2) * conductance * params.rho_ref_kg_per_m3 * p_up * phi


def valve_mass_flow(s, p_chamber, params):
    """Net mass flow into a chamber through the valve at spool position ``s``, kg/s."""
    open_supply, open_exhaust = path_openings(s, params)
    c = params.sonic_conductance_m3_per_s_pa
    p_supply = params.p_atm_pa + params.p_supply_gauge_pa
    return (mass_flow(c * open_supply, p_supply, p_chamber, params)
            - mass_flow(c * params.exhaust_conductance_ratio * open_exhaust, p_chamber,
                        params.p_atm_pa, params))
