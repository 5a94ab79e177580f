"""Inner pressure loop: valve command volts from the pressure error, around the valve centre.

    u = VALVE_CENTRE_V + PID(p_ref - p),  clamped to [VALVE_MIN_V, VALVE_MAX_V] = [0, 10] V

A positional PID (`dualpam_control.core.pid.Pid`, conditional-integration anti-windup) on the
pressure error in kPa, with gains in V/kPa, V/(kPa*s), V*s/kPa (paper Table I: equal for both
sides).  A command above the centre voltage connects the PAM to supply (pressurises), below it
to exhaust.  The I term is bounded to the valve's span around the centre.

Invalid samples (non-finite p_ref or p, dt non-finite or <= 0) leave that element's state
untouched, set `fault`, and command the centre voltage (spool centred, ports closed: the PAM
holds its air).  Venting on a dead sensor or a stale message is the driver's job, which owns the
hardware-facing safety; this core only refuses to act on bad numbers.

One source: `pressure_loop_step` is one loop's sample, compiled (`dualpam_drivers.compiled`);
the pressure-loop node and the closed loop of the experiments both run it.
"""
import math
from dataclasses import dataclass
from typing import Self

import numpy as np
from numpy.typing import ArrayLike

from dualpam_control.core.checks import batch_columns, check_number
from dualpam_control.core.pid import pid
from dualpam_drivers import rig
from dualpam_drivers.compiled import compiled

__all__ = ['CONFIG_SIZE', 'PressureLoop', 'PressureLoopGains', 'STATE_SIZE',
           'pressure_loop_batch', 'pressure_loop_step']

# One loop's state (`STATE_SIZE` floats) and settings (`CONFIG_SIZE`, `PressureLoop.vector`).
I_TERM, E_PREV, HAS_PREV, P_TERM, D_TERM, FAULT = range(6)
STATE_SIZE = 6
P, I, D, V_LOW, V_HIGH, CENTRE = range(6)
CONFIG_SIZE = 6


@dataclass(frozen=True)
class PressureLoopGains:
    """Inner-loop PID gains (paper Table I), the same on both sides.

    Units are in the field names: P V/kPa, I V/(kPa*s), D V*s/kPa.
    """

    p_v_per_kpa: float = 4.0e-2
    i_v_per_kpa_s: float = 2.0e-6
    d_v_s_per_kpa: float = 0.0

    def __post_init__(self) -> None:
        check_number('PressureLoopGains', 'p_v_per_kpa', self.p_v_per_kpa, 'V/kPa', minimum=0.0)
        check_number('PressureLoopGains', 'i_v_per_kpa_s', self.i_v_per_kpa_s, 'V/(kPa*s)',
                     minimum=0.0)
        check_number('PressureLoopGains', 'd_v_s_per_kpa', self.d_v_s_per_kpa, 'V*s/kPa',
                     minimum=0.0)

    @classmethod
    def paper(cls) -> Self:
        """The paper's values (paper Tables I-II); the same as the defaults."""
        return cls()


@compiled
def pressure_loop_step(state: np.ndarray, cfg: np.ndarray, p_ref_kpa: float, p_kpa: float,
                       dt_s: float) -> float:
    """One sample of one loop: valve volts from reference and pressure [kPa gauge] over `dt_s`
    [s]; the centre voltage, state untouched and FAULT set, when the sample is invalid.

    `state` (`STATE_SIZE`, in place) and `cfg` (`PressureLoop.vector`) are the loop's.  The
    PID's output and I term are bounded to the valve's span around the centre.
    """
    e = p_ref_kpa - p_kpa
    if not (math.isfinite(e) and math.isfinite(dt_s) and dt_s > 0.0):
        state[FAULT] = 1.0
        return cfg[CENTRE]
    low, high = cfg[V_LOW] - cfg[CENTRE], cfg[V_HIGH] - cfg[CENTRE]
    out, p_term, i_term, d_term = pid(e, dt_s, state[I_TERM], state[E_PREV],
                                      state[HAS_PREV] != 0.0, cfg[P], cfg[I], cfg[D],
                                      low, high, low, high)
    state[I_TERM], state[P_TERM], state[D_TERM] = i_term, p_term, d_term
    state[E_PREV], state[HAS_PREV], state[FAULT] = e, 1.0, 0.0
    return out + cfg[CENTRE]


@compiled
def pressure_loop_batch(states: np.ndarray, cfg: np.ndarray, p_ref_kpa: np.ndarray,
                        p_kpa: np.ndarray, dt_s: np.ndarray, volts: np.ndarray) -> None:
    """`pressure_loop_step` for every loop i: row i of `states`, element i of the rest."""
    for i in range(states.shape[0]):
        volts[i] = pressure_loop_step(states[i], cfg, p_ref_kpa[i], p_kpa[i], dt_s[i])


class PressureLoop:
    """Valve volts for a batch of shape `shape` (e.g. `(2,)` for A, B or `(n_runs, 2)`).

    Parameters
    ----------
    gains : PressureLoopGains, optional
        PID gains (paper defaults).
    centre_v, v_min, v_max : float
        Valve centre (ports closed) and command range, V (defaults from `dualpam_drivers.rig`).
    shape : tuple of int
        Batch shape.

    Attributes
    ----------
    volts : numpy.ndarray
        Last command, V, shape `shape`.
    """

    def __init__(self, gains: PressureLoopGains | None = None,
                 centre_v: float = rig.VALVE_CENTRE_V, v_min: float = rig.VALVE_MIN_V,
                 v_max: float = rig.VALVE_MAX_V, shape: tuple[int, ...] = ()) -> None:
        self.shape = tuple(shape)
        self._n = int(np.prod(self.shape, dtype=int))
        self.v_min = check_number('PressureLoop', 'v_min', v_min, 'V')
        self.v_max = check_number('PressureLoop', 'v_max', v_max, 'V')
        self.centre_v = check_number('PressureLoop', 'centre_v', centre_v, 'V')
        if not self.v_min < self.centre_v < self.v_max:
            raise ValueError(f'PressureLoop: need v_min < centre_v < v_max, got '
                             f'{self.v_min} V, {self.centre_v} V, {self.v_max} V')
        self.gains = PressureLoopGains() if gains is None else gains
        self.reset()

    @property
    def gains(self) -> PressureLoopGains:
        """The `PressureLoopGains`; assign a new object to swap them whole."""
        return self._gains

    @gains.setter
    def gains(self, value: PressureLoopGains) -> None:
        if not isinstance(value, PressureLoopGains):
            raise TypeError(f'gains must be a PressureLoopGains, got {type(value).__name__}')
        self._gains = value
        self._cfg = self.vector()

    def vector(self) -> np.ndarray:
        """The settings as `pressure_loop_step` reads them (`CONFIG_SIZE` floats)."""
        g = self._gains
        return np.array([g.p_v_per_kpa, g.i_v_per_kpa_s, g.d_v_s_per_kpa, self.v_min,
                         self.v_max, self.centre_v])

    def _column(self, column: int) -> np.ndarray:
        return self._state[:, column].reshape(self.shape).copy()

    @property
    def p_term_v(self) -> np.ndarray:
        """Last valid P term, V (relative to the centre)."""
        return self._column(P_TERM)

    @property
    def i_term_v(self) -> np.ndarray:
        """Last valid I term, V (relative to the centre)."""
        return self._column(I_TERM)

    @property
    def d_term_v(self) -> np.ndarray:
        """Last valid D term, V."""
        return self._column(D_TERM)

    @property
    def fault(self) -> np.ndarray:
        """True where the last sample was rejected (centre voltage commanded)."""
        return self._column(FAULT) != 0.0

    def reset(self) -> None:
        """Clear the integral and history; command the centre voltage."""
        self._state = np.zeros((self._n, STATE_SIZE))
        self._first = self._state[0]
        self.volts = np.full(self.shape, self.centre_v)

    @staticmethod
    def compile_now() -> None:
        """Compile (or load from the cache) the node's path now, on scratch state, so that the
        first real sample does not wait for numba."""
        PressureLoop().update_one(0.0, 0.0, rig.SAMPLE_PERIOD_S)

    def update_one(self, p_ref_kpa: float, p_kpa: float, dt_s: float) -> float:
        """`update` of the first element on floats (the pressure-loop node's path): the valve
        command, V (`volts` is not updated)."""
        return pressure_loop_step(self._first, self._cfg, p_ref_kpa, p_kpa, dt_s)

    def update(self, p_ref_kpa: ArrayLike, p_kpa: ArrayLike, dt_s: ArrayLike) -> np.ndarray:
        """One sample: reference and measured pressure [kPa gauge] over `dt_s` [s] -> volts.

        Returns
        -------
        numpy.ndarray
            Valve commands, V, shape `shape` (the centre voltage where the sample is rejected).
        """
        p_ref, p, dt = batch_columns('PressureLoop.update', self.shape, p_ref_kpa, p_kpa, dt_s)
        volts = np.empty(self._n)
        pressure_loop_batch(self._state, self._cfg, p_ref, p, dt, volts)
        self.volts = volts.reshape(self.shape)
        return self.volts.copy()
