"""Sensor and DAQ models: true state -> the analog-input volts the AI board reports.

Angle sensor (Bend Labs 1-axis): a free-running digital sensor on its own clock
(``angle_sensor_rate_hz``, at a phase drawn per run, not synchronised with the DAQ). Each of
its samples takes the bending angle at its sampling instant, adds white noise of
``angle_noise_deg`` (std) and rounds to ``angle_resolution_deg`` (1/64 deg); the value reaches
the DAQ input ``angle_sensor_latency_s`` later and is held there until the next sample. So the
DAQ reads an angle 1-3 ms old, and now and then the same sample twice. The DAQ's angle channel
carries it at 0.05 V/deg.

Pressure sensors (SMC PSE540A-R06): analog, read at the DAQ's sampling instant, additive
white noise of ``pressure_noise_pa`` (std), then 1-5 V over 0-1 MPa gauge. The AI board
quantises to 16 bit over +-10 V (0.0061 deg and 0.076 kPa per code).
"""
import math

import numpy as np

from dualpam_drivers.compiled import compiled
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_sim.physics.params import PlantParams

__all__ = ['analog_input', 'angle_sample', 'angle_sample_index', 'history_length']


def history_length(params: PlantParams) -> int:
    """Angles kept at the ends of the last sub-steps for the sensor's delay (newest first), - ."""
    h = params.sample_period_s / params.substeps
    oldest = params.angle_sensor_latency_s + 1.0 / params.angle_sensor_rate_hz
    return int(np.ceil(oldest / h)) + 2


@compiled
def angle_sample_index(t_s: float, phase: float, latency_s: float, rate_hz: float) -> int:
    """Index of the newest sensor sample at the DAQ input at time `t_s` (s), -1 if none yet.

    Sensor sample j is taken at ``(j + phase) / rate`` (`phase` in [0, 1), per run) and
    arrives `latency_s` later.
    """
    return math.floor((t_s - latency_s) * rate_hz - phase)


@compiled
def angle_sample(index: int, phase: float, t_s: float, history_rad: np.ndarray, noise: float,
                 h: float, rate_hz: float, noise_deg: float, step_deg: float) -> float:
    """The value of sensor sample `index`, deg: the noisy angle rounded to `step_deg`.

    `history_rad` holds the true angle, rad, at `t_s`, `t_s - h`, ... (`h` the sub-step, s);
    the angle at the sampling instant is interpolated linearly from it.  `noise` is a
    standard normal draw scaled by `noise_deg`.  Sample times before the history's start take
    its oldest angle.
    """
    n_hist = history_rad.shape[0]
    age = t_s - (index + phase) / rate_hz
    pos = min(max(age / h, 0.0), n_hist - 1.0)
    i0 = min(int(pos), n_hist - 2)
    w = pos - i0
    theta = (1.0 - w) * history_rad[i0] + w * history_rad[i0 + 1]
    angle = theta * (180.0 / np.pi) + noise_deg * noise
    return np.round(angle / step_deg) * step_deg


@compiled
def analog_input(value: float, pressure: bool, noise: float, noise_kpa: float) -> float:
    """AI volts of one channel as the board reports them: the angle reading `value` (deg) or,
    with `pressure`, a gauge pressure `value` (kPa) plus `noise_kpa` times the standard normal
    draw `noise`."""
    if pressure:
        return scaling.quantize_ai(scaling.pressure_kpa_to_volts(value + noise_kpa * noise))
    return scaling.quantize_ai(scaling.angle_deg_to_volts(value))
