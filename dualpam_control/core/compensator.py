"""The hysteresis compensator: pseudo-differentiator + adaptive law + outer loop, per sample.

Methods (paper Sec. III):

- ``pid``:    K_P fixed at K_P(0), no feedforward.
- ``pid_ff``: as ``pid`` plus the feedforward dP_ff = +-K_ff * d1.
- ``pid_af``: as ``pid_ff`` with K_P(k) from the adaptive law (``adaptforward``), bounded by
  `AdaptiveGainParams.bounds` (`GainBounds`; ``paper`` configs use the paper's law unbounded).

One `Compensator` drives both sides: it takes the reference and measured angle (batch shape)
and returns pressure references with a trailing (A, B) axis, B mirrored.

Switching method at run time (`set_method` / `set_config`) is bumpless: the accumulator P_d and
the error sums continue from their values, because every term only adds an increment to P_d.
Leaving ``pid_af`` drops K_P back to K_P(0) at once (the rate of change of P_d changes, P_d
itself does not jump); entering ``pid_af`` starts the law from K_P(0).  A new config with a
different K_P(0) while in ``pid_af`` keeps K_P(k) = max(new K_P(0), K_P(k-1)); new bounds of the
law (`GainBounds`) act from the next sample on (a lower ceiling caps K_P there).

A sample is rejected for an element (its whole state untouched, P_d and K_P held, zero
increments, `fault` True) when its stamp does not advance, or when t, theta_d or theta is not
finite (or the law or the outer loop overflows).  A repeated message therefore never adds its
increment twice.
"""
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from enum import StrEnum
from typing import NamedTuple, Self

import numpy as np
from numpy.typing import ArrayLike

from dualpam_control.core.adaptive_gain import AdaptiveGain, AdaptiveGainParams
from dualpam_control.core.checks import check_number
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.core.outer_loop import OuterGains, OuterLoop, PressureLimits
from dualpam_control.core.pseudo_diff import DEFAULT_TAU_S, PseudoDifferentiator
from dualpam_drivers import rig

__all__ = ['AdaptiveGainParams', 'Compensator', 'CompensatorConfig', 'CompensatorStep', 'Method',
           'OuterGains', 'PressureLimits']


class Method(StrEnum):
    """Compensation method; the values are the names used in parameters and files."""

    PID = 'pid'
    PID_FF = 'pid_ff'
    PID_AF = 'pid_af'


@dataclass(frozen=True)
class CompensatorConfig:
    """Everything that may change at run time, swapped whole with `Compensator.set_config`.

    `method` accepts a `Method` or its string value.  `pseudo_diff_tau_s` is the
    pseudo-differentiator's filter constant, s.
    """

    method: Method = Method.PID_AF
    outer: OuterGains = OuterGains()
    adaptive: AdaptiveGainParams = AdaptiveGainParams()
    pseudo_diff_tau_s: float = DEFAULT_TAU_S

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, 'method', Method(self.method))
        except ValueError:
            raise ValueError(f'CompensatorConfig.method must be one of '
                             f'{[m.value for m in Method]}, got {self.method!r}') from None
        if not isinstance(self.outer, OuterGains):
            raise ValueError(f'CompensatorConfig.outer must be an OuterGains, got {self.outer!r}')
        if not isinstance(self.adaptive, AdaptiveGainParams):
            raise ValueError(f'CompensatorConfig.adaptive must be an AdaptiveGainParams, '
                             f'got {self.adaptive!r}')
        check_number('CompensatorConfig', 'pseudo_diff_tau_s', self.pseudo_diff_tau_s, 's',
                     minimum=0.0)

    @classmethod
    def paper(cls, method: Method | str = Method.PID_AF) -> Self:
        """The paper's parameters (paper Tables I-II) and law (no bounds), the given method."""
        return cls(method=method, adaptive=AdaptiveGainParams.paper())

    def flat(self) -> dict[str, str | float | bool]:
        """All fields as one flat dict (unit-carrying names are unique across the parts):
        ``method`` (str), the `OuterGains`, `AdaptiveGainParams` and `GainBounds` fields,
        ``pseudo_diff_tau_s``.
        """
        adaptive = {f.name: getattr(self.adaptive, f.name) for f in fields(AdaptiveGainParams)
                    if f.name != 'bounds'}
        return {'method': self.method.value, **asdict(self.outer), **adaptive,
                **asdict(self.adaptive.bounds), 'pseudo_diff_tau_s': self.pseudo_diff_tau_s}

    @classmethod
    def from_flat(cls, values: Mapping[str, str | float], base: Self | None = None) -> Self:
        """A config from a flat mapping as `flat` gives (missing keys taken from `base`, the
        paper's by default); an unknown key raises ValueError naming it."""
        base = cls() if base is None else base
        outer_keys = {f.name for f in fields(OuterGains)}
        adaptive_keys = {f.name for f in fields(AdaptiveGainParams)} - {'bounds'}
        bounds_keys = {f.name for f in fields(GainBounds)}
        unknown = (set(values) - outer_keys - adaptive_keys - bounds_keys
                   - {'method', 'pseudo_diff_tau_s'})
        if unknown:
            raise ValueError(f'CompensatorConfig: unknown parameter(s) {sorted(unknown)}')
        bounds = replace(base.adaptive.bounds,
                         **{k: v for k, v in values.items() if k in bounds_keys})
        return cls(
            method=values.get('method', base.method),
            outer=replace(base.outer, **{k: v for k, v in values.items() if k in outer_keys}),
            adaptive=replace(base.adaptive, bounds=bounds,
                             **{k: v for k, v in values.items() if k in adaptive_keys}),
            pseudo_diff_tau_s=values.get('pseudo_diff_tau_s', base.pseudo_diff_tau_s))


class CompensatorStep(NamedTuple):
    """One sample's result.  `p_ref_kpa`, `dp_*` have shape `shape + (2,)` (A, B)."""

    p_ref_kpa: np.ndarray       #: pressure references P_d, kPa gauge
    kp_kpa_per_deg: np.ndarray  #: K_P(k) in use (side A's sign), kPa/deg
    d1_deg_per_s: np.ndarray    #: first pseudo-differential of theta_d, deg/s
    d2_deg_per_s2: np.ndarray   #: second pseudo-differential of theta_d, deg/s^2
    dp_fb_kpa: np.ndarray       #: feedback increment added this sample (before clamping), kPa
    dp_ff_kpa: np.ndarray       #: feedforward increment added this sample, kPa
    fault: np.ndarray           #: True where the sample was rejected (state untouched)


class Compensator:
    """Cascade outer part for both PAMs over a batch of shape `shape`.

    Parameters
    ----------
    config : CompensatorConfig, optional
        Method and gains (paper defaults, ``pid_af``).
    limits : PressureLimits, optional
        P_d bounds, kPa gauge; fixed for the object's life (hardware protection).
    p_start_kpa : pair or array broadcasting to `shape + (2,)`
        P_d at reset for (A, B), kPa gauge.
    sample_period_s : float
        Nominal T of the outer loop's I and D terms, s (the law itself is per sample).
    shape : tuple of int
        Batch shape.
    """

    def __init__(self, config: CompensatorConfig | None = None,
                 limits: PressureLimits | None = None,
                 p_start_kpa: ArrayLike = (rig.P_START_A_KPA, rig.P_START_B_KPA),
                 sample_period_s: float = rig.SAMPLE_PERIOD_S,
                 shape: tuple[int, ...] = ()) -> None:
        self.shape = tuple(shape)
        self._config = CompensatorConfig() if config is None else config
        if not isinstance(self._config, CompensatorConfig):
            raise TypeError(f'config must be a CompensatorConfig, got {type(config).__name__}')
        cfg = self._config
        self._diff = PseudoDifferentiator(cfg.pseudo_diff_tau_s, self.shape)
        self._gain = AdaptiveGain(cfg.outer.kp0_kpa_per_deg, cfg.adaptive, self.shape,
                                  sample_period_s)
        self._outer = OuterLoop(cfg.outer, limits, sample_period_s, p_start_kpa, self.shape)

    @property
    def config(self) -> CompensatorConfig:
        """The `CompensatorConfig` in use."""
        return self._config

    @property
    def limits(self) -> PressureLimits:
        """The `PressureLimits` (read-only)."""
        return self._outer.limits

    @property
    def p_ref_kpa(self) -> np.ndarray:
        """Current P_d, shape `shape + (2,)`, kPa gauge (a copy)."""
        return self._outer.p_ref

    @property
    def kp_kpa_per_deg(self) -> np.ndarray:
        """Current K_P, batch shape, kPa/deg (a copy)."""
        return self._gain.kp.copy()

    def set_config(self, config: CompensatorConfig) -> None:
        """Swap method and gains whole, bumplessly (see module docstring)."""
        if not isinstance(config, CompensatorConfig):
            raise TypeError(f'config must be a CompensatorConfig, got {type(config).__name__}')
        old = self._config
        self._config = config
        self._diff.tau_s = config.pseudo_diff_tau_s
        self._outer.gains = config.outer
        self._gain.params = config.adaptive
        kp0 = config.outer.kp0_kpa_per_deg
        if config.method is Method.PID_AF and old.method is Method.PID_AF:
            self._gain.kp0 = kp0
            np.maximum(self._gain.kp, kp0, out=self._gain.kp)
        else:
            self._gain.reset(kp0)

    def set_method(self, method: Method | str) -> None:
        """Switch to `method` (a `Method` or its string value), bumplessly."""
        self.set_config(replace(self._config, method=method))

    def reset(self, p_start_kpa: ArrayLike | None = None) -> None:
        """Start over: P_d to the start pressures (or `p_start_kpa`, (A, B) kPa), K_P to K_P(0),
        pseudo-differentiator and error sums cleared."""
        self._diff.reset()
        self._gain.reset()
        self._outer.reset(p_start_kpa)

    def update(self, t_s: ArrayLike, theta_d_deg: ArrayLike,
               theta_deg: ArrayLike) -> CompensatorStep:
        """One sample at stamp `t_s` [s] of reference and measured angle [deg].

        Returns a `CompensatorStep` of fresh arrays (batch shape; `shape + (2,)` for the
        pressures).  `t_s` may be a scalar (one clock for the batch) or per element.
        """
        method = self._config.method
        theta_d = np.asarray(theta_d_deg, dtype=float)
        theta = np.asarray(theta_deg, dtype=float)
        valid = None if math.isfinite(theta.sum()) else np.isfinite(theta)
        d1, d2 = self._diff.update(t_s, theta_d, valid=valid)
        ok = ~self._diff.fault if self._diff.any_fault else None
        if method is Method.PID_AF:
            kp = self._gain.update(theta_d, d1, d2, valid=ok)
            if ok is not None or self._gain.any_fault:
                ok = ~self._gain.fault
        else:
            kp = self._gain.kp.copy()
        feedforward = method is not Method.PID
        with np.errstate(invalid='ignore'):
            e = theta_d - theta
        self._outer.update(e, kp, d1, feedforward, valid=ok)
        outer = self._outer
        fault = np.zeros(self.shape, dtype=bool) if ok is None else ~ok
        if outer.any_fault:
            fault |= outer.fault
        return CompensatorStep(outer.p_ref, kp, d1, d2, outer.dp_fb, outer.dp_ff, fault)
