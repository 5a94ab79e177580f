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

Arrays: P_d, S and the increments are exposed with shape `shape + (2,)`, the trailing axis
being (A, B) (kept side-first internally so the side sign broadcasts cheaply); per-step inputs
have the batch shape `shape` (or broadcast to it).
"""
import math
from dataclasses import dataclass
from typing import Self

import numpy as np
from numpy.typing import ArrayLike

from dualpam_control.core.checks import check_number
from dualpam_drivers import rig

__all__ = ['SIDE_SIGN', 'OuterGains', 'OuterLoop', 'PressureLimits']

#: Side signs in (A, B) order: A = +1, B = -1.
SIDE_SIGN = np.array([1.0, -1.0])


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


class OuterLoop:
    """Accumulating pressure references P_d for sides A and B over a batch of shape `shape`.

    Parameters
    ----------
    gains : OuterGains
        Side A's gains (B mirrored); K_P(0) is `gains.kp0_kpa_per_deg`, but `update` takes the
        current K_P(k) explicitly.
    limits : PressureLimits
        P_d bounds, kPa gauge.
    sample_period_s : float
        Nominal T used by the I and D terms, s.
    p_start_kpa : (float, float) or array broadcasting to `shape + (2,)`
        P_d at reset for (A, B), kPa gauge; clipped into the limits.
    shape : tuple of int
        Batch shape.

    Attributes
    ----------
    p_ref : numpy.ndarray
        P_d, kPa gauge (read-only copy, shape `shape + (2,)`, as the three below).
    error_sum : numpy.ndarray
        S, deg (per side, because conditional integration is).
    dp_fb, dp_ff : numpy.ndarray
        This sample's increments as computed (before P_d is clamped; zero where the sample
        was rejected), kPa.
    fault : numpy.ndarray of bool
        True where the last update was rejected (batch shape).
    any_fault : bool
        ``fault.any()`` as a Python bool.
    """

    def __init__(self, gains: OuterGains | None = None, limits: PressureLimits | None = None,
                 sample_period_s: float = rig.SAMPLE_PERIOD_S,
                 p_start_kpa: ArrayLike = (rig.P_START_A_KPA, rig.P_START_B_KPA),
                 shape: tuple[int, ...] = ()) -> None:
        self.shape = tuple(shape)
        self.sample_period_s = check_number('OuterLoop', 'sample_period_s', sample_period_s,
                                            's', above=0.0)
        self.gains = OuterGains() if gains is None else gains
        self.limits = PressureLimits() if limits is None else limits
        start = np.asarray(p_start_kpa, dtype=float)
        try:
            start = np.broadcast_to(start, self.shape + (2,))
        except ValueError:
            raise ValueError(f'OuterLoop.p_start_kpa [kPa] of shape {start.shape} does not '
                             f'broadcast to {self.shape + (2,)}') from None
        self._p_start = start.copy()
        if not np.all(np.isfinite(self._p_start)):
            raise ValueError(f'OuterLoop.p_start_kpa [kPa] must be finite, got {p_start_kpa!r}')
        # Internally the side axis comes first, so that the side signs broadcast cheaply.
        nd = len(self.shape)
        self._sign = SIDE_SIGN.reshape((2,) + (1,) * nd)
        self._to_public = tuple(range(1, nd + 1)) + (0,)
        self._to_internal = (nd,) + tuple(range(nd))
        self.reset()

    @property
    def gains(self) -> OuterGains:
        """Side A's `OuterGains`; assign a new object to swap them whole."""
        return self._gains

    @gains.setter
    def gains(self, value: OuterGains) -> None:
        if not isinstance(value, OuterGains):
            raise TypeError(f'OuterLoop.gains must be an OuterGains, got {type(value).__name__}')
        self._gains = value
        self._ki_t = value.ki_kpa_per_deg_s * self.sample_period_s
        self._kd_over_t = value.kd_kpa_s_per_deg / self.sample_period_s

    @property
    def p_ref(self) -> np.ndarray:
        """P_d, kPa gauge."""
        return self._p.transpose(self._to_public).copy()

    @property
    def error_sum(self) -> np.ndarray:
        """S, deg."""
        return self._s.transpose(self._to_public).copy()

    @property
    def dp_fb(self) -> np.ndarray:
        """This sample's feedback increment, kPa."""
        return self._dp_fb.transpose(self._to_public).copy()

    @property
    def dp_ff(self) -> np.ndarray:
        """This sample's feedforward increment, kPa."""
        return self._dp_ff.transpose(self._to_public).copy()

    def reset(self, p_start_kpa: ArrayLike | None = None) -> None:
        """P_d to the start pressures (the constructor's, or `p_start_kpa`), sums to zero."""
        start = self._p_start if p_start_kpa is None else np.asarray(p_start_kpa, dtype=float)
        if not np.all(np.isfinite(start)):
            raise ValueError(f'OuterLoop.reset: p_start_kpa [kPa] must be finite, got '
                             f'{p_start_kpa!r}')
        start = np.broadcast_to(start, self.shape + (2,)).transpose(self._to_internal)
        self._p = np.clip(start, self.limits.p_min_kpa, self.limits.p_max_kpa)
        self._s = np.zeros((2,) + self.shape)
        self._dp_fb = np.zeros((2,) + self.shape)
        self._dp_ff = np.zeros((2,) + self.shape)
        self._e_prev = np.zeros(self.shape)
        self._has_prev = np.zeros(self.shape, dtype=bool)
        self.fault = np.zeros(self.shape, dtype=bool)
        self.any_fault = False

    def update(self, e_deg: ArrayLike, kp_kpa_per_deg: ArrayLike, d1_deg_per_s: ArrayLike,
               feedforward: bool = True, valid: ArrayLike | None = None) -> np.ndarray:
        """One sample; returns P_d (new array, shape `shape + (2,)`, kPa).

        `e_deg`, `kp_kpa_per_deg` (current K_P(k), positive, side A's) and `d1_deg_per_s` have
        the batch shape.  `feedforward` False drops dP_ff.  Elements where `valid` is False
        (or e, K_P, d1 not finite) keep their state and get zero increments.
        """
        e = np.asarray(e_deg, dtype=float)
        kp = np.asarray(kp_kpa_per_deg, dtype=float)
        d1 = np.asarray(d1_deg_per_s, dtype=float)
        if valid is None and math.isfinite(e.sum() + kp.sum() + d1.sum()):
            ok = None
            if self.any_fault:
                self.fault.fill(False)
                self.any_fault = False
        else:
            with np.errstate(invalid='ignore'):
                ok = np.isfinite(e) & np.isfinite(kp) & np.isfinite(d1)
            if valid is not None:
                ok &= valid
            e, kp, d1 = np.where(ok, e, 0.0), np.where(ok, kp, 0.0), np.where(ok, d1, 0.0)
        self._step(e, kp, d1, feedforward, ok)
        if ok is not None:
            self.fault = np.broadcast_to(~ok, self.shape).copy()
            self.any_fault = bool(self.fault.any())
        return self.p_ref

    def _step(self, e, kp, d1, feedforward, ok):
        """The law on finite arrays; `ok` is None (all valid) or the batch mask of valid ones."""
        lim, sign = self.limits, self._sign
        s_new = self._s + e
        fb = kp * e
        if self._kd_over_t != 0.0:
            fb = fb + self._kd_over_t * (e - self._e_prev) * self._has_prev
        dp_fb = sign * (fb + self._ki_t * s_new)
        if feedforward:
            dp_ff = sign * (self._gains.kff_kpa_s_per_deg * d1)
            unclamped = self._p + dp_fb
            unclamped += dp_ff
        else:
            dp_ff = np.zeros(dp_fb.shape)
            unclamped = self._p + dp_fb
        p_new = np.maximum(unclamped, lim.p_min_kpa)
        np.minimum(p_new, lim.p_max_kpa, out=p_new)
        if self._ki_t != 0.0 and (p_new != unclamped).any():
            # At a limit somewhere: conditional integration.  Freeze S where this sample's
            # integral increment points the same way as the overshoot beyond the limit.
            push = sign * (self._ki_t * e)
            frozen = (unclamped - p_new) * push > 0
            held = np.where(frozen, push, 0.0)
            dp_fb -= held
            unclamped -= held
            s_new = np.where(frozen, self._s, s_new)
            p_new = np.maximum(unclamped, lim.p_min_kpa)
            np.minimum(p_new, lim.p_max_kpa, out=p_new)
        if p_new.shape != self._p.shape:
            raise ValueError(f'OuterLoop.update: inputs of shape {np.shape(e)} do not '
                             f'broadcast to the batch shape {self.shape}')
        if ok is None:
            self._p, self._s, self._dp_fb, self._dp_ff = p_new, s_new, dp_fb, dp_ff
            np.copyto(self._e_prev, e)
            self._has_prev.fill(True)
        else:
            self._p = np.where(ok, p_new, self._p)
            self._s = np.where(ok, s_new, self._s)
            self._dp_fb = np.where(ok, dp_fb, 0.0)
            self._dp_ff = np.where(ok, dp_ff, 0.0)
            np.copyto(self._e_prev, e, where=ok)
            np.copyto(self._has_prev, True, where=ok)
