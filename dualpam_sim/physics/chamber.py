"""Chamber of compressible air with a moving wall (Richer and Hurmuzlu, ASME JDSMC 2000).

State: air mass ``m`` (kg) and pressure ``p`` (Pa absolute). Mass changes only by the valve's
mass flow. Pressure follows the polytropic Richer-Hurmuzlu form plus heat exchange that pulls
the gas back to wall temperature (where ``p V = m R T``):

    dp/dt = n (R T mdot - p dV/dt) / V + (m R T / V - p) / tau_th

``n = 1`` and ``tau_th -> 0`` would be isothermal, ``n = 1.4`` and ``tau_th -> inf`` adiabatic.
"""
from dualpam_drivers.compiled import compiled

__all__ = ['mass_at_rest', 'pressure_rate']


@compiled
def pressure_rate(p: float, m: float, volume: float, volume_rate: float, mdot: float,
                  rt: float, n: float, thermal_tau_s: float) -> float:
    """dp/dt of a chamber, Pa/s.

    `p` Pa absolute, `m` kg, `volume` m^3, `volume_rate` m^3/s, `mdot` (into the chamber) kg/s;
    `rt` = R T J/kg, `n` the polytropic exponent (-) and `thermal_tau_s` s.
    """
    relax = (m * rt - p * volume) / thermal_tau_s
    return (n * (rt * mdot - p * volume_rate) + relax) / volume


@compiled
def mass_at_rest(p: float, volume: float, rt: float) -> float:
    """Air mass of a chamber at pressure `p` (Pa absolute), volume `volume` (m^3) and wall
    temperature (`rt` = R T, J/kg), kg."""
    return p * volume / rt
