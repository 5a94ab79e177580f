"""Errors against the reference's speed: a straight line through one sweep's rows.

For a sinusoid of amplitude A deg and period T s the peak speed is v = 2 pi A / T, deg/s. A
least-squares line e = floor + slope * v through a sweep's errors separates the part that
grows with the speed (slope, s) from the part that does not (floor, deg): a lag leaves an
error in proportion to v, a dead-zone that holds the plate at each turn about the same error
at every speed.
"""
import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

__all__ = ['SpeedLine', 'peak_speed_deg_per_s', 'speed_line']


def peak_speed_deg_per_s(amplitude_deg: float, period_s: float) -> float:
    """Peak speed 2 pi A / T of a sinusoid of amplitude `amplitude_deg` and period `period_s`,
    deg/s."""
    return 2.0 * math.pi * float(amplitude_deg) / float(period_s)


@dataclass(frozen=True)
class SpeedLine:
    """e = floor_deg + slope_s * v, v the reference's peak speed in deg/s."""

    floor_deg: float  #: error the line gives at zero speed, deg
    slope_s: float    #: error per deg/s of peak speed, s

    def __str__(self) -> str:
        # + 0.0 turns a rounded -0.0 into 0.0
        return f'{round(self.floor_deg, 2) + 0.0:.2f} + {round(self.slope_s, 3) + 0.0:.3f} v'


def speed_line(points: Iterable[tuple[float, float, float]]) -> SpeedLine:
    """The least-squares line through ``(amplitude_deg, period_s, error_deg)`` points.

    Raises ValueError unless the points have at least two different peak speeds and finite
    errors.
    """
    rows = [(peak_speed_deg_per_s(a, t), float(e)) for a, t, e in points]
    v = np.array([r[0] for r in rows])
    e = np.array([r[1] for r in rows])
    if v.size < 2 or np.ptp(v) == 0.0 or not np.all(np.isfinite(e)):
        raise ValueError('a speed line needs finite errors at two or more peak speeds')
    slope, floor = np.polyfit(v, e, 1)
    return SpeedLine(float(floor), float(slope))
