"""Linear sensor calibration: ``value = (raw - offset) * gain``, from an offset/gain or two points.

The pressure sensors are calibrated by offset and gain (an SMC PSE540A-R06 nominally reads
1 V at 0 kPa gauge and 250 kPa/V); the angle sensor by two points, a raw reading taken at two
known angles (doc/rig.md, "Angle calibration").
"""
import math
from dataclasses import dataclass

__all__ = ['LinearCalibration']


@dataclass(frozen=True)
class LinearCalibration:
    """``value = (raw - offset) * gain``.

    Parameters
    ----------
    offset : float
        Raw reading at value 0 (raw units, e.g. V).
    gain : float
        Value per raw unit (e.g. kPa/V); not 0.
    """

    offset: float
    gain: float

    def __post_init__(self):
        if not (math.isfinite(self.offset) and math.isfinite(self.gain)):
            raise ValueError(f'calibration must be finite, got offset {self.offset!r}, '
                             f'gain {self.gain!r}')
        if self.gain == 0:
            raise ValueError('calibration gain must not be 0')

    @classmethod
    def two_point(cls, raw_1: float, value_1: float, raw_2: float,
                  value_2: float) -> 'LinearCalibration':
        """The line through ``(raw_1, value_1)`` and ``(raw_2, value_2)`` (distinct raws)."""
        if raw_1 == raw_2:
            raise ValueError(f'two-point calibration needs two different raw readings, '
                             f'got {raw_1!r} twice')
        if value_1 == value_2:
            raise ValueError(f'two-point calibration needs two different values, '
                             f'got {value_1!r} twice')
        gain = (value_2 - value_1) / (raw_2 - raw_1)
        return cls(raw_1 - value_1 / gain, gain)

    def value(self, raw: float) -> float:
        """Calibrated value of a raw reading."""
        return (raw - self.offset) * self.gain

    def raw(self, value: float) -> float:
        """The raw reading that gives `value` (the inverse of `value`)."""
        return self.offset + value / self.gain
