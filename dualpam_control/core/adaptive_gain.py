"""The adaptive gain law of the paper's Sec. III, per sample.

    h(k)  = sgn(d1(k) * d2(k))
    D(k)  = -(1 + mu * (1 + h(k)) / 2) * h(k)    # +1 slowing toward a turn, -(1+mu) speeding away
    d2 < 0:  dK_P(k) = M1 * theta_d(k)           * |d2| / ((b1 + |d1|) * (c1 + |d2|)) * D(k)
    d2 > 0:  dK_P(k) = M2 * (Theta - theta_d(k)) * |d2| / ((b2 + |d1|) * (c2 + |d2|)) * D(k)
    d2 = 0:  dK_P(k) = 0
    K_P(k)  = max(K_P(0), K_P(k-1) + dK_P(k))

Beyond the paper, `AdaptiveGainParams.bounds` (`dualpam_control.core.gain_bounds`) guards the
d1, d2 the law sees against steps, leaks K_P back toward K_P(0) while the reference is quiet
and caps K_P(k)/K_P(0); `GainBounds.paper()` turns them off and leaves the paper's law exactly.

`adaptive_gain` is the law as the compensator runs it, one sample of one run, compiled
(`dualpam_drivers.compiled`); change the law here and every node, experiment and fit runs
the change.

Units: theta_d, Theta deg; d1 deg/s; d2 deg/s^2; M1, M2 kPa/(deg*s), b deg/s, c deg/s^2, so
dK_P is kPa/deg per sample.  The law accumulates once per sample: its effect scales with the
sample rate (500 Hz in the paper and by default).  Side B uses the same law and parameters; its
sign is applied by the outer loop.
"""
from dataclasses import dataclass, field
from typing import Self

import numpy as np

from dualpam_control.core.checks import check_number
from dualpam_control.core.gain_bounds import GainBounds, leak_and_ceiling, step_guard
from dualpam_drivers.compiled import compiled

__all__ = ['AdaptiveGainParams', 'LAW_SIZE', 'adaptive_gain', 'gain_increment']

# Where `AdaptiveGainParams.vector` puts each number.
M1, B1, C1, M2, B2, C2, THETA_RANGE, MU = range(8)
PAPER_EXACT, GUARD_D1, GUARD_D2, LEAK_D1, LEAK_D2, LEAK_FACTOR, KP_MAX_RATIO = range(8, 15)
#: Length of `AdaptiveGainParams.vector`.
LAW_SIZE = 15


@dataclass(frozen=True)
class AdaptiveGainParams:
    """Parameters of the adaptive law (paper Table II, subsystem A; M1, M2 are M1*, M2*).

    Units are in the field names: M1, M2 kPa/(deg*s), b1, b2 deg/s, c1, c2 deg/s^2, the
    angle range Theta deg, mu dimensionless.  `bounds` are ours, beyond the paper (bounded
    by default; `paper` gives the paper's law without them).
    """

    m1_kpa_per_deg_s: float = 6.0e-2
    b1_deg_per_s: float = 6.0
    c1_deg_per_s2: float = 3.2e4
    m2_kpa_per_deg_s: float = 9.6e-2
    b2_deg_per_s: float = 6.0
    c2_deg_per_s2: float = 5.0e4
    theta_range_deg: float = 60.0
    mu: float = 0.6
    bounds: GainBounds = field(default_factory=GainBounds)

    def __post_init__(self) -> None:
        name = 'AdaptiveGainParams'
        check_number(name, 'm1_kpa_per_deg_s', self.m1_kpa_per_deg_s, 'kPa/(deg*s)', minimum=0.0)
        check_number(name, 'm2_kpa_per_deg_s', self.m2_kpa_per_deg_s, 'kPa/(deg*s)', minimum=0.0)
        check_number(name, 'b1_deg_per_s', self.b1_deg_per_s, 'deg/s', above=0.0)
        check_number(name, 'b2_deg_per_s', self.b2_deg_per_s, 'deg/s', above=0.0)
        check_number(name, 'c1_deg_per_s2', self.c1_deg_per_s2, 'deg/s^2', above=0.0)
        check_number(name, 'c2_deg_per_s2', self.c2_deg_per_s2, 'deg/s^2', above=0.0)
        check_number(name, 'theta_range_deg', self.theta_range_deg, 'deg', above=0.0)
        check_number(name, 'mu', self.mu, '1', minimum=0.0)
        if not isinstance(self.bounds, GainBounds):
            raise ValueError(f'{name}.bounds must be a GainBounds, got {self.bounds!r}')

    @classmethod
    def paper(cls) -> Self:
        """The paper's law: its values (paper Tables I-II, the defaults) without bounds."""
        return cls(bounds=GainBounds.paper())

    def vector(self, sample_period_s: float) -> np.ndarray:
        """The law's numbers as `adaptive_gain` reads them (index constants of this module),
        for the nominal sample period `sample_period_s` [s] (the leak's)."""
        b = self.bounds
        return np.array([self.m1_kpa_per_deg_s, self.b1_deg_per_s, self.c1_deg_per_s2,
                         self.m2_kpa_per_deg_s, self.b2_deg_per_s, self.c2_deg_per_s2,
                         self.theta_range_deg, self.mu, float(b.paper_exact),
                         b.guard_d1_deg_per_s, b.guard_d2_deg_per_s2, b.leak_d1_deg_per_s,
                         b.leak_d2_deg_per_s2, b.leak_factor(sample_period_s), b.kp_max_ratio])


@compiled
def gain_increment(theta_d: float, d1: float, d2: float, p: np.ndarray) -> float:
    """dK_P(k), kPa/deg: the module docstring's law for reference angle `theta_d` [deg],
    d1 [deg/s] and d2 [deg/s^2], with the law's numbers `p` (`AdaptiveGainParams.vector`)."""
    x = d1 * d2
    h = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)       # sgn(d1 d2)
    big_d = (-1.0 - 0.5 * p[MU] * (1.0 + h)) * h             # = -(1 + mu (1 + h) / 2) h
    abs_d1, abs_d2 = abs(d1), abs(d2)
    if d2 < 0.0:
        return p[M1] * theta_d / ((p[B1] + abs_d1) * (p[C1] + abs_d2)) * (abs_d2 * big_d)
    # d2 = 0 gives exactly 0 here (|d2| = 0 and h = D = 0)
    return (p[M2] * (p[THETA_RANGE] - theta_d) / ((p[B2] + abs_d1) * (p[C2] + abs_d2))
            * (abs_d2 * big_d))


@compiled
def adaptive_gain(kp_prev: float, kp0: float, theta_d: float, d1: float, d2: float,
                  p: np.ndarray) -> float:
    """K_P(k), kPa/deg, from K_P(k-1) `kp_prev` and K_P(0) `kp0` [kPa/deg]: the law between
    the bounds of `dualpam_control.core.gain_bounds` (step guard, leak, ceiling; none of them
    when paper-exact).  `theta_d` deg, `d1` deg/s, `d2` deg/s^2, `p` the law's numbers."""
    exact = p[PAPER_EXACT] != 0.0
    if not exact:
        d1, d2 = step_guard(d1, d2, p[GUARD_D1], p[GUARD_D2])
    kp = max(kp_prev + gain_increment(theta_d, d1, d2, p), kp0)
    if exact:
        return kp
    return leak_and_ceiling(kp, kp0, d1, d2, p[LEAK_D1], p[LEAK_D2], p[LEAK_FACTOR],
                            p[KP_MAX_RATIO])
