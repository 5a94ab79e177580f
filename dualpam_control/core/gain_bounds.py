"""Bounds on the adaptive law (beyond the paper): a step guard, a leak on holds and a ceiling.

The paper's law (Sec. III, `dualpam_control.core.adaptive_gain`) adds gain at every deceleration
of the reference and never takes it back while d2 = 0, so on ramps and holds K_P(k) ratchets up,
and a step in the reference (d1, d2 huge for a few tau) throws it up at once.  Three bounds,
applied by the law every sample in this order:

    guard:   d1' = clip(d1, -G1, G1),  d2' = clip(d2, -G2, G2)     the law sees d1', d2'
    law:     K = max(K_P(0), K_P(k-1) + dK_P(theta_d, d1', d2'))   (the paper's)
    leak:    K = K_P(0) + (K - K_P(0)) exp(-T / tau_leak)   where |d1'| < L1 and |d2'| < L2
    ceiling: K_P(k) = min(K, r_max K_P(0))

with G1 deg/s, G2 deg/s^2 (above any velocity and acceleration of the protocol's references),
L1 deg/s, L2 deg/s^2 (below them: no sinusoid of the protocol is ever that quiet), tau_leak s,
T the nominal sample period s and r_max the ceiling on K_P(k)/K_P(0).  `paper_exact` turns all
three off: the law is then the paper's, bit for bit.
"""
import math
from dataclasses import dataclass
from typing import Self

from dualpam_control.core.checks import check_number
from dualpam_drivers.compiled import compiled

__all__ = ['GainBounds', 'leak_and_ceiling', 'step_guard']


@dataclass(frozen=True)
class GainBounds:
    """The bounds of the adaptive law; units are in the field names.

    Attributes
    ----------
    paper_exact : bool
        True: no bounds at all (the paper's law).
    kp_max_ratio : float
        Ceiling r_max on K_P(k)/K_P(0), 1 (>= 1).
    leak_tau_s : float
        Time constant of the leak toward K_P(0) while the reference is quiet, s (> 0).
    leak_d1_deg_per_s, leak_d2_deg_per_s2 : float
        The reference is quiet where |d1| < L1 [deg/s] and |d2| < L2 [deg/s^2] (both > 0, and
        below the guard's limits, else the leak would act everywhere).
    guard_d1_deg_per_s, guard_d2_deg_per_s2 : float
        Limits G1 [deg/s], G2 [deg/s^2] on the |d1|, |d2| the law sees.
    """

    paper_exact: bool = False
    kp_max_ratio: float = 3.0
    leak_tau_s: float = 1.0
    leak_d1_deg_per_s: float = 1.0
    leak_d2_deg_per_s2: float = 2.0
    guard_d1_deg_per_s: float = 100.0
    guard_d2_deg_per_s2: float = 500.0

    def __post_init__(self) -> None:
        name = 'GainBounds'
        if not isinstance(self.paper_exact, bool):
            raise ValueError(f'{name}.paper_exact must be a bool, got {self.paper_exact!r}')
        check_number(name, 'kp_max_ratio', self.kp_max_ratio, '1', minimum=1.0)
        check_number(name, 'leak_tau_s', self.leak_tau_s, 's', above=0.0)
        for leak, guard, unit in (('leak_d1_deg_per_s', 'guard_d1_deg_per_s', 'deg/s'),
                                  ('leak_d2_deg_per_s2', 'guard_d2_deg_per_s2', 'deg/s^2')):
            low = check_number(name, leak, getattr(self, leak), unit, above=0.0)
            high = check_number(name, guard, getattr(self, guard), unit, above=0.0)
            if not low < high:
                raise ValueError(f'{name}.{leak} ({low:g} {unit}) must be < {guard} '
                                 f'({high:g} {unit})')

    @classmethod
    def paper(cls) -> Self:
        """No bounds: the paper's law (the other fields keep their defaults, unused)."""
        return cls(paper_exact=True)

    def leak_factor(self, sample_period_s: float) -> float:
        """exp(-T / tau_leak) for the nominal sample period T [s]: one quiet sample's decay."""
        return math.exp(-sample_period_s / self.leak_tau_s)


@compiled
def step_guard(d1: float, d2: float, g1: float, g2: float) -> tuple[float, float]:
    """The guard: (d1', d2') = (clip(d1, -G1, G1), clip(d2, -G2, G2)), deg/s and deg/s^2."""
    return min(max(d1, -g1), g1), min(max(d2, -g2), g2)


@compiled
def leak_and_ceiling(kp: float, kp0: float, d1: float, d2: float, l1: float, l2: float,
                     leak_factor: float, r_max: float) -> float:
    """The leak and the ceiling on the law's K [kPa/deg] (>= K_P(0) `kp0`): K_P(k), kPa/deg.

    `d1` [deg/s], `d2` [deg/s^2] are what the law saw (after `step_guard`), `l1`, `l2` the
    quiet thresholds, `leak_factor` is `GainBounds.leak_factor` and `r_max` the ceiling ratio.
    """
    if abs(d1) < l1 and abs(d2) < l2:
        kp = kp0 + (kp - kp0) * leak_factor
    return min(kp, r_max * kp0)
