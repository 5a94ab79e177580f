"""One side's hysteresis compensator on Python floats: the position-loop node's fast path.

`SingleCompensator` is `dualpam_control.core.compensator.Compensator` for one element and one
side (A or B): the same pseudo-differentiator, adaptive law with its bounds, and accumulating
outer loop (paper Sec. III), the same operations in the same order, so the same pressure
reference to the last bit; but without numpy, whose per-call overhead is most of the cost of
one element.  The vectorised classes stay the reference (experiments run batches of them,
and they validate the arguments here); `test/test_compensator_single.py` runs both on the same
inputs and compares every output exactly.

Behaviour is `Compensator`'s (see its module docstring): bumpless `set_config` and
`set_method`; a sample whose stamp does not advance, or whose t, theta_d or theta is not finite,
is rejected (state untouched, zero increments, `fault` True).
"""
import math
from dataclasses import replace
from typing import NamedTuple

from numpy.typing import ArrayLike

from dualpam_control.core.compensator import Compensator, CompensatorConfig, Method
from dualpam_control.core.outer_loop import SIDE_SIGN, PressureLimits
from dualpam_drivers import rig

__all__ = ['SingleCompensator', 'SingleCompensatorStep']


class SingleCompensatorStep(NamedTuple):
    """One sample's result for one side, as `CompensatorStep` gives it per element."""

    p_ref_kpa: float       #: this side's pressure reference P_d, kPa gauge
    kp_kpa_per_deg: float  #: K_P(k) in use (side A's sign), kPa/deg
    d1_deg_per_s: float    #: first pseudo-differential of theta_d, deg/s
    d2_deg_per_s2: float   #: second pseudo-differential of theta_d, deg/s^2
    dp_fb_kpa: float       #: feedback increment added this sample (before clamping), kPa
    dp_ff_kpa: float       #: feedforward increment added this sample, kPa
    fault: bool            #: True if the sample was rejected (state untouched)


class SingleCompensator:
    """The outer part of the cascade for one PAM.

    Parameters
    ----------
    config : CompensatorConfig, optional
        Method and gains (paper defaults, ``pid_af``).
    limits : PressureLimits, optional
        P_d bounds, kPa gauge; fixed for the object's life (hardware protection).
    p_start_kpa : pair of float
        P_d at reset for (A, B), kPa gauge (this side's is used).
    sample_period_s : float
        Nominal T of the outer loop's I and D terms and of the law's leak, s.
    side : int
        0 for side A, 1 for side B (B's gains are A's mirrored).
    """

    def __init__(self, config: CompensatorConfig | None = None,
                 limits: PressureLimits | None = None,
                 p_start_kpa: ArrayLike = (rig.P_START_A_KPA, rig.P_START_B_KPA),
                 sample_period_s: float = rig.SAMPLE_PERIOD_S, side: int = 0) -> None:
        if side not in (0, 1):
            raise ValueError(f'SingleCompensator.side must be 0 (A) or 1 (B), got {side!r}')
        # the vectorised compensator validates the arguments and clips the start, one place
        ref = Compensator(config, limits, p_start_kpa, sample_period_s)
        self._side, self._sign = side, float(SIDE_SIGN[side])
        self._limits = ref.limits
        self._p_start = float(ref.p_ref_kpa[side])
        self._period = sample_period_s
        self._config = ref.config
        self._apply(self._config)
        self.reset()

    @property
    def config(self) -> CompensatorConfig:
        """The `CompensatorConfig` in use."""
        return self._config

    @property
    def limits(self) -> PressureLimits:
        """The `PressureLimits` (read-only)."""
        return self._limits

    @property
    def p_ref_kpa(self) -> float:
        """Current P_d of this side, kPa gauge."""
        return self._p

    @property
    def kp_kpa_per_deg(self) -> float:
        """Current K_P, kPa/deg."""
        return self._kp

    def _apply(self, cfg: CompensatorConfig) -> None:
        """Cache the config's numbers as floats (what the per-sample path reads)."""
        outer, law = cfg.outer, cfg.adaptive
        self._tau = cfg.pseudo_diff_tau_s
        self._kp0 = outer.kp0_kpa_per_deg
        self._ki_t = outer.ki_kpa_per_deg_s * self._period
        self._kd_over_t = outer.kd_kpa_s_per_deg / self._period
        self._kff = outer.kff_kpa_s_per_deg
        self._law = law
        self._leak = law.bounds.leak_factor(self._period)

    def set_config(self, config: CompensatorConfig) -> None:
        """Swap method and gains whole, bumplessly (as `Compensator.set_config`)."""
        if not isinstance(config, CompensatorConfig):
            raise TypeError(f'config must be a CompensatorConfig, got {type(config).__name__}')
        old, self._config = self._config, config
        self._apply(config)
        if config.method is Method.PID_AF and old.method is Method.PID_AF:
            self._kp = max(self._kp, self._kp0)
        else:
            self._kp = self._kp0

    def set_method(self, method: Method | str) -> None:
        """Switch to `method` (a `Method` or its string value), bumplessly."""
        self.set_config(replace(self._config, method=method))

    def reset(self, p_start_kpa: float | None = None) -> None:
        """Start over: P_d to the start pressure (or `p_start_kpa`, kPa gauge), K_P to K_P(0),
        pseudo-differentiator and error sum cleared."""
        start = self._p_start if p_start_kpa is None else float(p_start_kpa)
        if not math.isfinite(start):
            raise ValueError(f'SingleCompensator.reset: p_start_kpa [kPa] must be finite, got '
                             f'{p_start_kpa!r}')
        self._p = min(max(start, self._limits.p_min_kpa), self._limits.p_max_kpa)
        self._kp = self._kp0
        self._d1 = self._d2 = 0.0
        self._t_prev = self._x_prev = None    # no sample yet
        self._s = 0.0
        self._e_prev = 0.0
        self._has_prev = False

    def update(self, t_s: float, theta_d_deg: float, theta_deg: float) -> SingleCompensatorStep:
        """One sample at stamp `t_s` [s] of reference and measured angle [deg]."""
        if not (math.isfinite(t_s) and math.isfinite(theta_d_deg) and math.isfinite(theta_deg)):
            return self._rejected()
        if self._t_prev is None:             # the first sample: stored, d1 = d2 = 0
            d1 = d2 = 0.0
        else:
            dt = t_s - self._t_prev
            if not (dt > 0 and math.isfinite(dt)):
                return self._rejected()
            denom = self._tau + dt
            a, b = self._tau / denom, 1.0 / denom
            d1 = a * self._d1 + b * (theta_d_deg - self._x_prev)
            d2 = a * self._d2 + b * (d1 - self._d1)
        self._t_prev, self._x_prev, self._d1, self._d2 = t_s, theta_d_deg, d1, d2
        kp = self._kp
        method = self._config.method
        if method is Method.PID_AF:
            kp = self._gain(theta_d_deg, d1, d2)
            if not math.isfinite(kp):        # K_P held (the differentiator took the sample)
                return self._rejected()
            self._kp = kp
        e = theta_d_deg - theta_deg
        if not (math.isfinite(e) and math.isfinite(d1)):  # an overflow: the outer loop holds
            return self._rejected()
        dp_fb, dp_ff = self._outer(e, kp, d1, method is not Method.PID)
        return SingleCompensatorStep(self._p, kp, d1, d2, dp_fb, dp_ff, False)

    def _rejected(self) -> SingleCompensatorStep:
        return SingleCompensatorStep(self._p, self._kp, self._d1, self._d2, 0.0, 0.0, True)

    def _gain(self, theta_d, d1, d2):
        """K_P(k) from this sample: `adaptive_gain`'s law between `gain_bounds`' bounds."""
        p, bounds, kp0 = self._law, self._law.bounds, self._kp0
        exact = bounds.paper_exact
        if not exact:                        # the step guard
            g1, g2 = bounds.guard_d1_deg_per_s, bounds.guard_d2_deg_per_s2
            d1, d2 = min(max(d1, -g1), g1), min(max(d2, -g2), g2)
        x = d1 * d2
        h = float((x > 0) - (x < 0))
        big_d = (-1.0 - 0.5 * p.mu * (1.0 + h)) * h
        abs_d1, abs_d2 = abs(d1), abs(d2)
        d2_d = abs_d2 * big_d
        if d2 < 0:
            inc = p.m1_kpa_per_deg_s * theta_d / (
                (p.b1_deg_per_s + abs_d1) * (p.c1_deg_per_s2 + abs_d2)) * d2_d
        else:
            inc = p.m2_kpa_per_deg_s * (p.theta_range_deg - theta_d) / (
                (p.b2_deg_per_s + abs_d1) * (p.c2_deg_per_s2 + abs_d2)) * d2_d
        kp = max(self._kp + inc, kp0)
        if exact:
            return kp
        if abs_d1 < bounds.leak_d1_deg_per_s and abs_d2 < bounds.leak_d2_deg_per_s2:
            kp = kp0 + (kp - kp0) * self._leak
        return min(kp, bounds.kp_max_ratio * kp0)

    def _outer(self, e, kp, d1, feedforward):
        """`outer_loop.OuterLoop`'s step for this side; returns (dP_fb, dP_ff), kPa."""
        lo, hi, sign = self._limits.p_min_kpa, self._limits.p_max_kpa, self._sign
        s_new = self._s + e
        fb = kp * e
        if self._kd_over_t != 0.0:
            fb = fb + self._kd_over_t * (e - self._e_prev) * self._has_prev
        dp_fb = sign * (fb + self._ki_t * s_new)
        dp_ff = sign * (self._kff * d1) if feedforward else 0.0
        unclamped = self._p + dp_fb
        if feedforward:
            unclamped += dp_ff
        p_new = min(max(unclamped, lo), hi)
        if self._ki_t != 0.0 and p_new != unclamped:
            push = sign * (self._ki_t * e)
            if (unclamped - p_new) * push > 0:   # conditional integration: S frozen
                dp_fb -= push
                unclamped -= push
                s_new = self._s
                p_new = min(max(unclamped, lo), hi)
        self._p, self._s, self._e_prev, self._has_prev = p_new, s_new, e, True
        return dp_fb, dp_ff
