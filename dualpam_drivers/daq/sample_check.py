"""The driver's check of one AI sample: volts -> angle and pressures, or the fault's name.

A sample that is not finite, saturates the AI board or lies outside a sensor's valid range is
rejected (the driver counts the fault and publishes nothing), so it cannot reach a valve.
"""
import math

from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.daq.driver_config import DriverConfig

__all__ = ['AI_RAIL_V', 'check_sample']

#: AI volts at or beyond which the board is saturated (one code inside its range), V.
AI_RAIL_V = scaling.AI_MAX_V - 2 * scaling.AI_LSB_V


def check_sample(volts: tuple, cfg: DriverConfig) -> tuple | str:
    """Convert one AI sample ``(v_angle, v_pressure_a, v_pressure_b)`` [V].

    Returns ``(angle_deg, p_a_kpa, p_b_kpa)`` (deg, kPa gauge), or the fault's name:
    ``nonfinite_sample``, ``saturated_sample``, ``pressure_out_of_range`` or
    ``angle_out_of_range``.
    """
    v_angle, v_a, v_b = volts
    if not (math.isfinite(v_angle) and math.isfinite(v_a) and math.isfinite(v_b)):
        return 'nonfinite_sample'
    if max(abs(v_angle), abs(v_a), abs(v_b)) >= AI_RAIL_V:
        return 'saturated_sample'
    lo, hi = cfg.pressure_sensor_min_v, cfg.pressure_sensor_max_v
    if not (lo <= v_a <= hi and lo <= v_b <= hi):
        return 'pressure_out_of_range'
    angle = float(scaling.volts_to_angle_deg(v_angle))
    if not cfg.angle_min_deg <= angle <= cfg.angle_max_deg:
        return 'angle_out_of_range'
    return (angle, float(scaling.volts_to_pressure_kpa(v_a)),
            float(scaling.volts_to_pressure_kpa(v_b)))
