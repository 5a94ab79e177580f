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

One source: `compensator_step` is the whole cascade's outer part for one run and one sample,
compiled (`dualpam_drivers.compiled`); the position-loop node, the experiments, calibration and
tuning all run it, through `Compensator` or called by the experiments' compiled loop.
Its state and settings are plain float vectors, laid out by the index constants below.
"""
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from enum import StrEnum
from typing import NamedTuple, Self

import numpy as np
from numpy.typing import ArrayLike

from dualpam_control.core.adaptive_gain import LAW_SIZE, AdaptiveGainParams, adaptive_gain
from dualpam_control.core.checks import batch_columns, check_number
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.core.outer_loop import OuterGains, PressureLimits, outer_loop
from dualpam_control.core.pseudo_diff import DEFAULT_TAU_S, pseudo_diff
from dualpam_drivers import rig
from dualpam_drivers.compiled import compiled

__all__ = ['AdaptiveGainParams', 'CONFIG_SIZE', 'Compensator', 'CompensatorConfig',
           'CompensatorStep', 'Method', 'OUT_SIZE', 'OuterGains', 'PressureLimits', 'STATE_SIZE',
           'compensator_batch', 'compensator_step', 'initial_state']

# The state of one run (`STATE_SIZE` floats): the pseudo-differentiator's last sample, d1, d2,
# K_P, the outer loop's last error and both sides' P_d and S.
T_PREV, X_PREV, HAS_PREV, D1, D2, KP, E_PREV, HAS_E, P_A, P_B, S_A, S_B = range(12)
STATE_SIZE = 12
# The settings of one run (`CONFIG_SIZE` floats, `CompensatorConfig.vector`).
METHOD, TAU, KP0, KI_T, KD_OVER_T, KFF, P_MIN, P_MAX, LAW = range(9)
CONFIG_SIZE = LAW + LAW_SIZE
# One sample's result (`OUT_SIZE` floats), as `CompensatorStep` gives it.
OUT_P_A, OUT_P_B, OUT_KP, OUT_D1, OUT_D2, OUT_FB_A, OUT_FB_B, OUT_FF_A, OUT_FF_B, FAULT = range(10)
OUT_SIZE = 10


class Method(StrEnum):
    """Compensation method; the values are the names used in parameters and files."""

    PID = 'pid'
    PID_FF = 'pid_ff'
    PID_AF = 'pid_af'

    @property
    def code(self) -> float:
        """The method's number in `CompensatorConfig.vector` (0, 1, 2)."""
        return float(list(Method).index(self))


_PID, _PID_AF = Method.PID.code, Method.PID_AF.code    # what compiled code compares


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

    def vector(self, limits: PressureLimits, sample_period_s: float) -> np.ndarray:
        """The settings as `compensator_step` reads them (`CONFIG_SIZE` floats), with the P_d
        bounds `limits` and the nominal sample period `sample_period_s` [s]."""
        o = self.outer
        head = [self.method.code, self.pseudo_diff_tau_s, o.kp0_kpa_per_deg,
                o.ki_kpa_per_deg_s * sample_period_s, o.kd_kpa_s_per_deg / sample_period_s,
                o.kff_kpa_s_per_deg, limits.p_min_kpa, limits.p_max_kpa]
        return np.concatenate([head, self.adaptive.vector(sample_period_s)])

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


@compiled
def _reject(state: np.ndarray, out: np.ndarray) -> None:
    """A rejected sample: state untouched, P_d and K_P held, zero increments, fault."""
    out[OUT_P_A], out[OUT_P_B], out[OUT_KP] = state[P_A], state[P_B], state[KP]
    out[OUT_D1], out[OUT_D2] = state[D1], state[D2]
    out[OUT_FB_A] = out[OUT_FB_B] = out[OUT_FF_A] = out[OUT_FF_B] = 0.0
    out[FAULT] = 1.0


@compiled
def compensator_step(state: np.ndarray, cfg: np.ndarray, t_s: float, theta_d: float,
                     theta: float, out: np.ndarray) -> None:
    """One sample of one run: the pseudo-differentiator, the adaptive law, A's and B's outer
    loops (paper Sec. III).

    `state` (`STATE_SIZE`, updated in place) and `cfg` (`CompensatorConfig.vector`) are one
    run's; `t_s` is the sample's stamp [s], `theta_d` and `theta` the reference and measured
    angle [deg]; `out` (`OUT_SIZE`) receives the result.
    """
    if not (math.isfinite(t_s) and math.isfinite(theta_d) and math.isfinite(theta)):
        _reject(state, out)
        return
    if state[HAS_PREV] == 0.0:                   # the first sample: stored, d1 = d2 = 0
        d1 = d2 = 0.0
    else:
        dt = t_s - state[T_PREV]
        if not (dt > 0.0 and math.isfinite(dt)):
            _reject(state, out)
            return
        d1, d2 = pseudo_diff(cfg[TAU], dt, theta_d - state[X_PREV], state[D1], state[D2])
    state[T_PREV], state[X_PREV], state[HAS_PREV], state[D1], state[D2] = t_s, theta_d, 1.0, d1, d2
    kp = state[KP]
    method = cfg[METHOD]
    if method == _PID_AF:
        kp = adaptive_gain(kp, cfg[KP0], theta_d, d1, d2, cfg[LAW:])
        if not math.isfinite(kp):                # K_P held (the differentiator took the sample)
            _reject(state, out)
            return
        state[KP] = kp
    e = theta_d - theta
    if not (math.isfinite(e) and math.isfinite(d1)):   # an overflow: the outer loop holds
        _reject(state, out)
        return
    feedforward = method != _PID
    for side in range(2):
        sign = 1.0 if side == 0 else -1.0        # B mirrors A
        p, s, dp_fb, dp_ff = outer_loop(state[P_A + side], state[S_A + side], e, state[E_PREV],
                                        state[HAS_E] != 0.0, kp, d1, sign, feedforward,
                                        cfg[KI_T], cfg[KD_OVER_T], cfg[KFF], cfg[P_MIN],
                                        cfg[P_MAX])
        state[P_A + side], state[S_A + side] = p, s
        out[OUT_P_A + side], out[OUT_FB_A + side], out[OUT_FF_A + side] = p, dp_fb, dp_ff
    state[E_PREV], state[HAS_E] = e, 1.0
    out[OUT_KP], out[OUT_D1], out[OUT_D2], out[FAULT] = kp, d1, d2, 0.0


@compiled
def compensator_batch(states: np.ndarray, cfgs: np.ndarray, t_s: np.ndarray,
                      theta_d: np.ndarray, theta: np.ndarray, outs: np.ndarray) -> None:
    """`compensator_step` for every run i of a batch: row i of `states`, `cfgs`, `outs` and
    element i of `t_s`, `theta_d`, `theta`."""
    for i in range(states.shape[0]):
        compensator_step(states[i], cfgs[i], t_s[i], theta_d[i], theta[i], outs[i])


def initial_state(kp0_kpa_per_deg: float, p_start_kpa: np.ndarray) -> np.ndarray:
    """States at reset (one row per run): P_d at `p_start_kpa` (rows of (A, B), kPa gauge,
    already within the limits), K_P = K_P(0) [kPa/deg], nothing else yet."""
    start = np.asarray(p_start_kpa, dtype=float).reshape(-1, 2)
    state = np.zeros((start.shape[0], STATE_SIZE))
    state[:, KP] = kp0_kpa_per_deg
    state[:, P_A:P_B + 1] = start
    return state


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
        P_d at reset for (A, B), kPa gauge (clipped into the limits).
    sample_period_s : float
        Nominal T of the outer loop's I and D terms and of the law's leak, s.
    shape : tuple of int
        Batch shape.
    """

    def __init__(self, config: CompensatorConfig | None = None,
                 limits: PressureLimits | None = None,
                 p_start_kpa: ArrayLike = (rig.P_START_A_KPA, rig.P_START_B_KPA),
                 sample_period_s: float = rig.SAMPLE_PERIOD_S,
                 shape: tuple[int, ...] = ()) -> None:
        self.shape = tuple(shape)
        self._n = int(np.prod(self.shape, dtype=int))
        self._config = CompensatorConfig() if config is None else config
        if not isinstance(self._config, CompensatorConfig):
            raise TypeError(f'config must be a CompensatorConfig, got {type(config).__name__}')
        self._limits = PressureLimits() if limits is None else limits
        if not isinstance(self._limits, PressureLimits):
            raise TypeError(f'limits must be a PressureLimits, got {type(limits).__name__}')
        self._period = check_number('Compensator', 'sample_period_s', sample_period_s, 's',
                                    above=0.0)
        self._p_start = self._start(p_start_kpa)
        self._cfgs = np.empty((self._n, CONFIG_SIZE))
        self._cfgs[:] = self._config.vector(self._limits, self._period)
        self._outs = np.zeros((self._n, OUT_SIZE))
        self.reset()

    def _start(self, p_start_kpa: ArrayLike) -> np.ndarray:
        """P_d at reset, (n, 2) kPa gauge within the limits."""
        start = np.asarray(p_start_kpa, dtype=float)
        try:
            start = np.broadcast_to(start, self.shape + (2,)).reshape(self._n, 2)
        except ValueError:
            raise ValueError(f'Compensator.p_start_kpa [kPa] of shape {start.shape} does not '
                             f'broadcast to {self.shape + (2,)}') from None
        if not np.all(np.isfinite(start)):
            raise ValueError(f'Compensator.p_start_kpa [kPa] must be finite, got '
                             f'{p_start_kpa!r}')
        return np.clip(start, self._limits.p_min_kpa, self._limits.p_max_kpa)

    @property
    def config(self) -> CompensatorConfig:
        """The `CompensatorConfig` in use."""
        return self._config

    @property
    def limits(self) -> PressureLimits:
        """The `PressureLimits` (read-only)."""
        return self._limits

    @property
    def p_ref_kpa(self) -> np.ndarray:
        """Current P_d, shape `shape + (2,)`, kPa gauge (a copy)."""
        return self._state[:, P_A:P_B + 1].reshape(self.shape + (2,)).copy()

    @property
    def kp_kpa_per_deg(self) -> np.ndarray:
        """Current K_P, batch shape, kPa/deg (a copy)."""
        return self._state[:, KP].reshape(self.shape).copy()

    @property
    def error_sum_deg(self) -> np.ndarray:
        """The outer loops' error sums S, shape `shape + (2,)`, deg (a copy)."""
        return self._state[:, S_A:S_B + 1].reshape(self.shape + (2,)).copy()

    def set_config(self, config: CompensatorConfig) -> None:
        """Swap method and gains whole, bumplessly (see module docstring)."""
        if not isinstance(config, CompensatorConfig):
            raise TypeError(f'config must be a CompensatorConfig, got {type(config).__name__}')
        old, self._config = self._config, config
        self._cfgs[:] = config.vector(self._limits, self._period)
        kp0 = config.outer.kp0_kpa_per_deg
        if config.method is Method.PID_AF and old.method is Method.PID_AF:
            np.maximum(self._state[:, KP], kp0, out=self._state[:, KP])
        else:
            self._state[:, KP] = kp0

    def set_method(self, method: Method | str) -> None:
        """Switch to `method` (a `Method` or its string value), bumplessly."""
        self.set_config(replace(self._config, method=method))

    def reset(self, p_start_kpa: ArrayLike | None = None) -> None:
        """Start over: P_d to the start pressures (or `p_start_kpa`, (A, B) kPa), K_P to K_P(0),
        pseudo-differentiator and error sums cleared."""
        start = self._p_start if p_start_kpa is None else self._start(p_start_kpa)
        self._state = initial_state(self._config.outer.kp0_kpa_per_deg, start)
        self._one = (self._state[0], self._cfgs[0], self._outs[0])

    @staticmethod
    def compile_now() -> None:
        """Compile (or load from the cache) the node's path now, on scratch state, so that the
        first real sample does not wait for numba."""
        Compensator().update_one(0.0, 0.0, 0.0)

    def update_one(self, t_s: float, theta_d_deg: float, theta_deg: float) -> np.ndarray:
        """`update` of the first element on floats (the position-loop node's path): returns
        the `OUT_SIZE` result row (P_d of A and B at `OUT_P_A`, `OUT_P_B`, K_P at `OUT_KP`,
        `FAULT`), reused by the next call."""
        state, cfg, out = self._one
        compensator_step(state, cfg, t_s, theta_d_deg, theta_deg, out)
        return out

    def update(self, t_s: ArrayLike, theta_d_deg: ArrayLike,
               theta_deg: ArrayLike) -> CompensatorStep:
        """One sample at stamp `t_s` [s] of reference and measured angle [deg].

        Returns a `CompensatorStep` of fresh arrays (batch shape; `shape + (2,)` for the
        pressures).  `t_s` may be a scalar (one clock for the batch) or per element.
        """
        t, theta_d, theta = batch_columns('Compensator.update', self.shape, t_s, theta_d_deg,
                                          theta_deg)
        out = self._outs
        compensator_batch(self._state, self._cfgs, t, theta_d, theta, out)
        pair, one = self.shape + (2,), self.shape
        return CompensatorStep(
            out[:, OUT_P_A:OUT_P_B + 1].reshape(pair).copy(), out[:, OUT_KP].reshape(one).copy(),
            out[:, OUT_D1].reshape(one).copy(), out[:, OUT_D2].reshape(one).copy(),
            out[:, OUT_FB_A:OUT_FB_B + 1].reshape(pair).copy(),
            out[:, OUT_FF_A:OUT_FF_B + 1].reshape(pair).copy(),
            out[:, FAULT].reshape(one) != 0.0)
