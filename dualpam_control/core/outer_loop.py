"""The accumulating outer (position) loop of paper Sec. III, both sides at once.

Reading of the paper's gains implemented here (per sample k, sample period T, default 2 ms):

    P_d(k)   = clip(P_d(k-1) + dP_fb(k) + dP_ff(k), p_min, p_max)          [kPa]
    dP_fb(k) = s * (K_P(k) e(k) + K_I T S(k) + K_D (e(k) - e(k-1)) / T)  [kPa per sample]
    S(k)     = S(k-1) + e(k)   (conditional integration, below)            [deg]
    dP_ff(k) = s * K_ff d1(k)                                              [kPa per sample]

with e = theta_d - theta [deg], K_P kPa/deg, K_I kPa/(deg*s), K_D kPa*s/deg, K_ff kPa*s/deg,
d1 the first pseudo-differential of theta_d [deg/s], and the side sign s = +1 for A, -1 for B
(B mirrors A: its outer gains and K_ff are A's negated, so its pressure reference moves
inversely).  Each term is added to P_d once per sample, so at 500 Hz K_P = 0.08 kPa/deg turns a
1 deg error into 40 kPa/s, and K_ff = 0.01 kPa*s/deg at 15.7 deg/s into ~78 kPa/s.  T is the
nominal sample period (the law is per sample, like the paper's), not the measured interval.
The D term is 0 on the first sample after a reset (no previous error).

Anti-windup.  The accumulator itself is clamped every sample, so P_d never runs past a limit and
leaves it as soon as the increment turns.  The error sum S uses conditional integration: when
the unclamped P_d would be beyond a limit and this sample's e would push the integral
contribution further out (sign(s * K_I * e) pointing out of the range), e is not added to S.

`outer_loop` is one side's step for one sample (compiled, `dualpam_drivers.compiled`); the
compensator (`dualpam_control.core.compensator`) runs it for A and B.
"""
from dataclasses import dataclass
from typing import Self

from dualpam_control.core.checks import check_number
from dualpam_drivers import rig
from dualpam_drivers.compiled import compiled

__all__ = ['OuterGains', 'PressureLimits', 'outer_loop']


@dataclass(frozen=True)
class OuterGains:
    """Side A's outer-loop gains (paper Table I); side B uses their negatives.

    Units are in the field names: K_P(0) kPa/deg, K_I kPa/(deg*s), K_D and K_ff kPa*s/deg.
    """

    kp0_kpa_per_deg: float = 8.0e-2
    ki_kpa_per_deg_s: float = 2.0e-5
    kd_kpa_s_per_deg: float = 0.0
    kff_kpa_s_per_deg: float = 1.0e-2

    def __post_init__(self) -> None:
        name = 'OuterGains'
        check_number(name, 'kp0_kpa_per_deg', self.kp0_kpa_per_deg, 'kPa/deg', above=0.0)
        check_number(name, 'ki_kpa_per_deg_s', self.ki_kpa_per_deg_s, 'kPa/(deg*s)', minimum=0.0)
        check_number(name, 'kd_kpa_s_per_deg', self.kd_kpa_s_per_deg, 'kPa*s/deg', minimum=0.0)
        check_number(name, 'kff_kpa_s_per_deg', self.kff_kpa_s_per_deg, 'kPa*s/deg',
                     minimum=0.0)

    @classmethod
    def paper(cls) -> Self:
        """The paper's values (paper Tables I-II); the same as the defaults."""
        return cls()


@dataclass(frozen=True)
class PressureLimits:
    """Bounds of the pressure reference P_d, kPa gauge (hardware protection)."""

    p_min_kpa: float = rig.P_MIN_KPA
    p_max_kpa: float = rig.P_MAX_KPA

    def __post_init__(self) -> None:
        check_number('PressureLimits', 'p_min_kpa', self.p_min_kpa, 'kPa')
        check_number('PressureLimits', 'p_max_kpa', self.p_max_kpa, 'kPa')
        if not self.p_min_kpa < self.p_max_kpa:
            raise ValueError(f'PressureLimits: p_min_kpa ({self.p_min_kpa} kPa) must be < '
                             f'p_max_kpa ({self.p_max_kpa} kPa)')


@compiled
def outer_loop(p: float, s: float, e: float, e_prev: float, has_prev: bool, kp: float,
               d1: float, sign: float, feedforward: bool, ki_t: float, kd_over_t: float,
               kff: float, p_min: float, p_max: float) -> tuple[float, float, float, float]:
    """One side's sample: (P_d(k), S(k), dP_fb(k), dP_ff(k)) in kPa, kPa, deg, kPa.

    Parameters
    ----------
    p, s : float
        P_d(k-1) [kPa gauge] and S(k-1) [deg] of this side.
    e, e_prev : float
        e(k) and e(k-1) = theta_d - theta, deg; `has_prev` False on the first sample after a
        reset (no D term).
    kp : float
        K_P(k), kPa/deg (side A's sign); `sign` +1 for A, -1 for B.
    d1 : float
        First pseudo-differential of theta_d, deg/s; `feedforward` False drops dP_ff.
    ki_t, kd_over_t, kff : float
        K_I T [kPa/deg], K_D / T [kPa/deg] and K_ff [kPa*s/deg], side A's.
    p_min, p_max : float
        P_d bounds, kPa gauge.
    """
    s_new = s + e
    fb = kp * e
    if kd_over_t != 0.0 and has_prev:
        fb = fb + kd_over_t * (e - e_prev)
    dp_fb = sign * (fb + ki_t * s_new)
    dp_ff = sign * (kff * d1) if feedforward else 0.0
    unclamped = p + dp_fb
    if feedforward:
        unclamped += dp_ff
    p_new = min(max(unclamped, p_min), p_max)
    if ki_t != 0.0 and p_new != unclamped:
        push = sign * (ki_t * e)
        if (unclamped - p_new) * push > 0.0:       # conditional integration: S frozen
            dp_fb -= push
            unclamped -= push
            s_new = s
            p_new = min(max(unclamped, p_min), p_max)
    return p_new, s_new, dp_fb, dp_ff
