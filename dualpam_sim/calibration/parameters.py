"""The plant parameters a calibration may fit: each with its unit, bounds and kind, in one table.

Each row names a `PlantParams` field. A tuple field (the friction elements) is fitted as one
number, its first element; the other elements keep their ratios to it. Bounds are physical
ranges (sources in doc/plant.md), narrowed for the braid friction and the exhaust path to where
the twin keeps the hysteresis trends of paper Sec. II-B (`test/sim/test_characterize.py`: wider
zones with bending, asymmetric loops, rate independence). ``smooth`` parameters change the
metrics smoothly and are fitted by bounded least squares; the others (friction and the valve's
low-flow band, which move stick-slip events and so change the metrics in steps) by CMA-ES.
"""
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from dualpam_drivers.errors import CommandError
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import with_values

__all__ = ['FitParameter', 'TABLE', 'DEFAULT_NAMES', 'lookup', 'parse_names', 'values_of',
           'apply', 'to_unit', 'from_unit', 'check_start']


@dataclass(frozen=True)
class FitParameter:
    """A fitted `PlantParams` field: unit, inclusive bounds, smooth or not, what it is."""

    name: str
    unit: str
    lower: float
    upper: float
    smooth: bool
    description: str


#: Every parameter a calibration may fit.
TABLE = (
    FitParameter('plate_stiffness_nm_per_rad', 'N m/rad', 1.0, 4.0, True,
                 'bending stiffness of plate, sheath and bladders: the angle per kPa'),
    FitParameter('exhaust_conductance_ratio', '-', 0.3, 1.0, True,
                 'exhaust path conductance over the supply path: how fast a muscle vents'),
    FitParameter('sonic_conductance_m3_per_s_pa', 'm^3/(s Pa)', 1.5e-9, 4.5e-9, True,
                 'valve sonic conductance at full stroke (catalogue: about 4e-9)'),
    FitParameter('threshold_pressure_pa', 'Pa', 30e3, 60e3, True,
                 'pressure the bladder takes before the braid pulls'),
    FitParameter('friction_pressure_exponent', '-', 1.0, 2.0, True,
                 'growth of the braid friction with pressure'),
    FitParameter('bending_mode_hz', 'Hz', 5.0, 15.0, True,
                 'natural frequency of the vented bending mode'),
    FitParameter('bending_damping_ratio', '-', 0.05, 0.2, True,
                 'damping ratio of the bending mode'),
    FitParameter('line_length_m', 'm', 1.0, 2.0, True,
                 'tube length from valve to muscle (delay 3.3 ms/m, volume)'),
    FitParameter('creep_stiffness_nm_per_rad', 'N m/rad', 0.0, 4.0, True,
                 "stiffness of the bladders' and sheath's viscoelastic branch"),
    FitParameter('creep_time_s', 's', 0.05, 1.0, True,
                 'relaxation time of the viscoelastic branch'),
    FitParameter('friction_rate_n_s_per_pa_m', 'N s/(Pa m)', 0.0, 0.05, True,
                 "rate dependence of the braid friction (rubber's velocity strengthening)"),
    FitParameter('friction_slip_n_per_pa', 'N/Pa', 3e-6, 2.2e-5, False,
                 'slip force per Pa of each braid-friction element (first element)'),
    FitParameter('friction_stiffness_n_per_m', 'N/m', 5e5, 3e6, False,
                 'pre-sliding stiffness of the first braid-friction element'),
    FitParameter('flow_band_half_width_v', 'V', 0.3, 0.6, False,
                 "half width of the valve's low-flow band about its null"),
    FitParameter('leakage_l_per_min', 'l/min', 0.0, 7.0, False,
                 'mid-position leakage of each valve path (catalogue: up to 7 l/min)'),
)
#: The parameters ``dualpam calibrate`` fits unless told otherwise.
DEFAULT_NAMES = ('plate_stiffness_nm_per_rad', 'exhaust_conductance_ratio',
                 'friction_slip_n_per_pa', 'friction_stiffness_n_per_m')
_BY_NAME = {p.name: p for p in TABLE}


def lookup(name: str) -> FitParameter:
    """The table row of `name`; `CommandError` if there is none."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise CommandError(f"no fit parameter '{name}' (choose from "
                           f"{', '.join(p.name for p in TABLE)})") from None


def parse_names(names: Sequence[str]) -> tuple[FitParameter, ...]:
    """The rows of `names`, in order; `CommandError` for an unknown or repeated name."""
    rows = tuple(lookup(n) for n in names)
    if len({r.name for r in rows}) != len(rows):
        raise CommandError(f'a fit parameter is named twice: {", ".join(names)}')
    if not rows:
        raise CommandError('no parameter to fit')
    return rows


def values_of(params: PlantParams, rows: Sequence[FitParameter]) -> np.ndarray:
    """The current values of `rows` in `params` (a tuple field: its first element)."""
    out = []
    for row in rows:
        value = getattr(params, row.name)
        out.append(float(value[0] if isinstance(value, tuple) else value))
    return np.array(out)


def apply(params: PlantParams, rows: Sequence[FitParameter],
          values: Sequence[float]) -> PlantParams:
    """`params` with `rows` set to `values` (a tuple field scaled to its new first element)."""
    changes = {}
    for row, value in zip(rows, values):
        old = getattr(params, row.name)
        if isinstance(old, tuple):
            changes[row.name] = tuple(float(value) * v / old[0] for v in old)
        else:
            changes[row.name] = float(value)
    return with_values(changes, params, source='fit')


def to_unit(rows: Sequence[FitParameter], values: np.ndarray) -> np.ndarray:
    """Values scaled to [0, 1] between each row's bounds."""
    lo = np.array([r.lower for r in rows])
    hi = np.array([r.upper for r in rows])
    return (np.asarray(values, dtype=float) - lo) / (hi - lo)


def from_unit(rows: Sequence[FitParameter], x: np.ndarray) -> np.ndarray:
    """Inverse of `to_unit` (x clipped to [0, 1])."""
    lo = np.array([r.lower for r in rows])
    hi = np.array([r.upper for r in rows])
    return lo + np.clip(np.asarray(x, dtype=float), 0.0, 1.0) * (hi - lo)


def check_start(params: PlantParams, rows: Sequence[FitParameter],
                bounds: Mapping[str, tuple[float, float]]) -> tuple[FitParameter, ...]:
    """The rows with `bounds` overrides applied; `CommandError` unless each start lies inside.

    `bounds` maps names to (lower, upper) in the parameter's unit; they must lie inside the
    table's physical range.
    """
    out = []
    for row in rows:
        lo, hi = bounds.get(row.name, (row.lower, row.upper))
        if not (row.lower <= lo < hi <= row.upper):
            raise CommandError(f'bounds of {row.name} must satisfy {row.lower:g} <= lower < '
                               f'upper <= {row.upper:g} {row.unit}, got {lo:g}, {hi:g}')
        out.append(FitParameter(row.name, row.unit, lo, hi, row.smooth, row.description))
    start = values_of(params, out)
    for row, value in zip(out, start):
        if not row.lower <= value <= row.upper:
            raise CommandError(f'the start value of {row.name}, {value:g} {row.unit}, lies '
                               f'outside its bounds [{row.lower:g}, {row.upper:g}]')
    return tuple(out)
