"""Volts <-> SI for the rig's analog channels (pure numpy, no rclpy).

The simulated plant uses these functions to make the volts a DAQ board would read, and the DAQ
driver uses them to turn volts back into angle and pressure, so both agree by construction
(doc/architecture.md, "Analog channels"). Every function is a numpy ufunc compiled from one
scalar function (`dualpam_drivers.compiled.ufunc`): it accepts scalars or arrays and returns
a numpy array of the same shape (a numpy scalar for a scalar), and compiled code (the plant
step, the closed loop) calls the very same function on floats.  NaN gives NaN.

Channels
--------
- AI board, Contec AI-1616L-LPE: +-10 V, 16 bit (LSB = 20 V / 65536 = 0.305 mV).
- AO: the twin's model, 16 bit over the valves' 0-10 V (LSB = 10 V / 65536 = 0.153 mV).
  The rig's AO-1608L-LPE spans +-10 V (``rig.ao_range: PM10``, LSB 0.305 mV): the Contec
  backend writes volts through libcaio, which codes them for the range it set on the board,
  and never uses these AO functions; commands stay within 0-10 V.
- Angle sensor (Bend Labs 1-axis, via its analog front end): ``V = 0.05 V/deg * angle_deg``.
- Pressure sensors, SMC PSE540A-R06: ``V = 1 V + 4 V * P_gauge / 1000 kPa`` (1-5 V over
  0-1 MPa gauge).
"""
import math

import numpy as np

from dualpam_drivers.compiled import compiled, ufunc

__all__ = ['AI_LSB_V', 'AI_MAX_V', 'AI_MIN_V', 'ANGLE_V_PER_DEG', 'AO_LSB_V', 'AO_MAX_V',
           'AO_MIN_V', 'DAQ_BITS', 'PRESSURE_OFFSET_V', 'PRESSURE_V_PER_KPA', 'ai_code_to_volts',
           'ai_volts_to_code', 'angle_deg_to_volts', 'ao_code_to_volts', 'ao_volts_to_code',
           'pressure_kpa_to_volts', 'quantize_ai', 'quantize_ao', 'volts_to_angle_deg',
           'volts_to_pressure_kpa']

#: AI board input range, V.
AI_MIN_V = -10.0
AI_MAX_V = 10.0
#: AO board output range, V.
AO_MIN_V = 0.0
AO_MAX_V = 10.0
#: Resolution of both boards, bits.
DAQ_BITS = 16
_CODES = 2 ** DAQ_BITS
#: One AI code, V.
AI_LSB_V = (AI_MAX_V - AI_MIN_V) / _CODES
#: One AO code, V.
AO_LSB_V = (AO_MAX_V - AO_MIN_V) / _CODES

#: Angle sensor gain, V/deg.
ANGLE_V_PER_DEG = 0.05
#: Pressure sensor output at 0 kPa gauge, V.
PRESSURE_OFFSET_V = 1.0
#: Pressure sensor gain, V/kPa (4 V over 1000 kPa).
PRESSURE_V_PER_KPA = 4.0 / 1000.0


_F = ['float64(float64)']


@compiled
def _to_code(volts: float, v_min: float, lsb: float) -> float:
    """Nearest code of an ideal 16-bit converter, saturating at both ends (NaN stays NaN)."""
    if math.isnan(volts):
        return volts
    code = np.floor((volts - v_min) / lsb + 0.5)
    return min(max(code, 0.0), _CODES - 1.0)


@compiled
def _to_volts(code: float, v_min: float, lsb: float) -> float:
    """The volts of `code` of a converter whose range starts at `v_min` with step `lsb`, V."""
    return v_min + code * lsb


@ufunc(_F)
def ai_volts_to_code(volts: float) -> float:
    """AI volts -> board code 0..65535 (float array of integers), saturating outside +-10 V."""
    return _to_code(volts, AI_MIN_V, AI_LSB_V)


@ufunc(_F)
def ai_code_to_volts(code: float) -> float:
    """AI board code -> V."""
    return _to_volts(code, AI_MIN_V, AI_LSB_V)


@ufunc(_F)
def quantize_ai(volts: float) -> float:
    """What the AI board reports for an input voltage, V (16 bit, clipped to +-10 V)."""
    return _to_volts(_to_code(volts, AI_MIN_V, AI_LSB_V), AI_MIN_V, AI_LSB_V)


@ufunc(_F)
def ao_volts_to_code(volts: float) -> float:
    """AO volts -> board code 0..65535 (float array of integers), saturating outside 0-10 V."""
    return _to_code(volts, AO_MIN_V, AO_LSB_V)


@ufunc(_F)
def ao_code_to_volts(code: float) -> float:
    """AO board code -> V."""
    return _to_volts(code, AO_MIN_V, AO_LSB_V)


@ufunc(_F)
def quantize_ao(volts: float) -> float:
    """What the AO board puts out for a commanded voltage, V (16 bit, clipped to 0-10 V)."""
    return _to_volts(_to_code(volts, AO_MIN_V, AO_LSB_V), AO_MIN_V, AO_LSB_V)


@ufunc(_F)
def angle_deg_to_volts(angle_deg: float) -> float:
    """Bending angle, deg -> angle-sensor voltage, V."""
    return ANGLE_V_PER_DEG * angle_deg


@ufunc(_F)
def volts_to_angle_deg(volts: float) -> float:
    """Angle-sensor voltage, V -> bending angle, deg."""
    return volts / ANGLE_V_PER_DEG


@ufunc(_F)
def pressure_kpa_to_volts(p_gauge_kpa: float) -> float:
    """Gauge pressure, kPa -> pressure-sensor voltage, V (no clipping: the sensor is linear)."""
    return PRESSURE_OFFSET_V + PRESSURE_V_PER_KPA * p_gauge_kpa


@ufunc(_F)
def volts_to_pressure_kpa(volts: float) -> float:
    """Pressure-sensor voltage, V -> gauge pressure, kPa."""
    return (volts - PRESSURE_OFFSET_V) / PRESSURE_V_PER_KPA
