"""Pseudo-differentials d1, d2 of a sampled reference, from its real time stamps.

Each pseudo-differential is the filtered derivative  s / (tau*s + 1)  (unit DC slope gain,
first-order roll-off at 1/tau): d1 of the input x, d2 of d1.  Discretised with backward Euler
over the real stamp interval dt_k = t_k - t_{k-1}:

    d1_k = (tau * d1_{k-1} + (x_k - x_{k-1})) / (tau + dt_k)
    d2_k = (tau * d2_{k-1} + (d1_k - d1_{k-1})) / (tau + dt_k)

A ramp gives d1 = its slope exactly once the transient (time constant ~tau) has passed, for any
intervals; a parabola x = c t^2 / 2 with even intervals gives d1 = c (t - tau - dt/2) and
d2 = c exactly.  A sinusoid of angular frequency w lags by ~atan(w*tau) per stage and is scaled
by 1/sqrt(1 + (w*tau)^2): with the default tau = 0.02 s and the paper's fastest reference
(2 s period) that is 3.6 deg of lag and -0.2 % per stage; slower references lose less.
A larger tau smooths stamp jitter (uneven dt changes the backward-Euler weights from sample to
sample, which shows up mostly in d2) at the price of more lag.

Stamps (the caller's part, `dualpam_control.core.compensator`): the first valid sample only
stores (t, x) and outputs d1 = d2 = 0.  A sample whose stamp does not advance (dt <= 0:
repeated or out of order), or whose t or x is not finite, changes nothing: d1, d2 hold,
(t_prev, x_prev) stay those of the last valid sample.  The next valid sample then
differentiates over the whole gap, so no inf or NaN can arise.
"""
from dualpam_drivers.compiled import compiled

__all__ = ['DEFAULT_TAU_S', 'pseudo_diff']

#: Default filter time constant, s (see module docstring for its effect).
DEFAULT_TAU_S = 0.02


@compiled
def pseudo_diff(tau_s: float, dt_s: float, dx: float, d1: float,
                d2: float) -> tuple[float, float]:
    """One backward-Euler step: (d1_k, d2_k) from (d1_{k-1}, d2_{k-1}).

    Parameters
    ----------
    tau_s : float
        Filter time constant tau, s (>= 0; 0 gives plain backward differences).
    dt_s : float
        Stamp interval t_k - t_{k-1}, s (> 0).
    dx : float
        x_k - x_{k-1}, input units.
    d1, d2 : float
        The previous sample's pseudo-differentials, input units / s and / s^2.
    """
    denom = tau_s + dt_s
    a, b = tau_s / denom, 1.0 / denom
    d1_k = a * d1 + b * dx
    d2_k = a * d2 + b * (d1_k - d1)
    return d1_k, d2_k
