"""Positional PID, one sample of one loop, with conditional-integration anti-windup.

    u(k) = p_term + i_term + d_term,  clamped to [output_min, output_max]
    p_term = p * e(k)
    i_term = clip(i_term(k-1) + i * e(k) * dt, integral_min, integral_max)   (see anti-windup)
    d_term = d * (e(k) - e(k-1)) / dt                (0 on the first valid sample)

The integral is stored as the I *term* (output units), so swapping gains never bumps the output
through the integral, and its bounds integral_min/max are in output units too.

Anti-windup is **conditional integration** (also called clamping): the integral takes this
step's increment unless the unclamped output is beyond a limit *and* the increment pushes it
further out; then the I term is frozen.  The integral limits bound it in every case.

`pid` is that step on floats, compiled (`dualpam_drivers.compiled`); its caller
(`dualpam_control.core.pressure_loop`) keeps the state and refuses invalid samples (a
non-finite error or dt, or dt <= 0) before they reach it.
"""
from dualpam_drivers.compiled import compiled

__all__ = ['pid']


@compiled
def pid(e: float, dt: float, i_term: float, e_prev: float, has_prev: bool, p: float, i: float,
        d: float, out_min: float, out_max: float, int_min: float,
        int_max: float) -> tuple[float, float, float, float]:
    """One valid sample: (u, p_term, i_term, d_term), output units.

    `e` is the error and `e_prev` the last one (error units; `has_prev` False on the first
    sample: no D term), `dt` > 0 the interval [s], `i_term` the last I term; `p`, `i`, `d`
    the gains [output/error, output/(error*s), output*s/error], `out_min`, `out_max` the
    output's bounds and `int_min`, `int_max` the I term's, output units (+-inf: unbounded).
    """
    p_term = p * e
    increment = (i * dt) * e
    i_cand = min(max(i_term + increment, int_min), int_max)
    unclamped = p_term + i_cand
    d_term = 0.0
    if d != 0.0:
        d_term = d * (e - e_prev) / dt
        d_term *= has_prev
        unclamped += d_term
    out = min(max(unclamped, out_min), out_max)
    if out != unclamped and (unclamped - out) * increment > 0.0:
        # saturated and the increment pushes further out: the I term is frozen
        i_cand = i_term
        out = min(max(p_term + i_cand + d_term, out_min), out_max)
    return out, p_term, i_cand, d_term
