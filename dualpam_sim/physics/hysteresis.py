"""Braid friction as Maxwell-slip elements whose slip force grows with pressure.

Each muscle carries ``M`` elements in parallel, element ``i`` a spring of stiffness ``k_i``
(N/m) in series with a Coulomb slider of slip force (N)

    F_i = mu_i * p_ref * (p_gauge / p_ref)^gamma * S / S0

the fibres pressing on the bladder with the gauge pressure over the lateral contact area
``S``, which grows as the muscle contracts and shrinks as it is stretched (Tondu and Lopez
2000); ``gamma > 1`` as the bladder is pressed ever deeper into the braid's openings. Between
slips the spring deflects with the muscle's contraction displacement; once its force would
exceed ``F_i`` it slides and holds ``F_i``. The element force opposes the motion, so the
muscle's net pull is ``F_tondu - sum_i k_i z_i``.

The operator depends only on the path of displacement and pressure, never on its speed:
rate-independent hysteresis. Because ``F_i`` grows with pressure and contraction, the reversal
band (the pressure change needed before the muscle moves again, the dead-zone) widens with
bending, and differs between the two ends of a loop (asymmetry).

Rate dependence (``friction_rate_n_s_per_pa_m`` = eta, N s/(Pa m); 0 by default): the
sliding bladder adds ``eta * N * v`` against the contraction speed v (m/s), N the slip force's
normal load (``p_ref (p/p_ref)^gamma S/S0``, Pa): rubber friction grows with the sliding speed
(Grosch 1963; the rate-dependent slip of generalized Maxwell-slip, Al-Bender, Lampaert and
Swevers 2005).  It vanishes at a reversal, where the speed does, so it leaves the dead-zones of
slow loops as they are and adds an error that grows with the speed.  Both muscles slide with
the bending (v = +-r theta'), so it is a bending damping ``r^2 eta N`` per muscle (N m s/rad,
`rate_damping`), taken implicitly by the mechanics.
"""
import numpy as np

from dualpam_drivers.compiled import compiled
from dualpam_sim.physics import mckibben

__all__ = ['friction_force', 'normal_load_pa', 'rate_damping', 'slip_update']


@compiled
def normal_load_pa(p_gauge_pa: float, p_ref_pa: float, gamma: float) -> float:
    """Pressure-equivalent normal load on the braid, Pa: ``p_ref (p / p_ref)^gamma`` (0 below 0)."""
    ratio = max(p_gauge_pa, 0.0) / p_ref_pa
    if gamma == 1.0:
        return p_ref_pa * ratio
    return p_ref_pa * ratio ** gamma


@compiled
def slip_update(z: np.ndarray, dx: float, normal_pa: float, scale: float,
                slip_per_pa: np.ndarray) -> None:
    """Move the element deflections `z` (m, in place) by the contraction displacement `dx`
    (m); element i slides at its limit ``normal_pa * (scale * slip_per_pa[i])`` (m, = F_i /
    k_i; `scale` the run's friction factor)."""
    for i in range(z.shape[0]):
        limit = normal_pa * (scale * slip_per_pa[i])
        z[i] = min(max(z[i] + dx, -limit), limit)


@compiled
def friction_force(z: np.ndarray, stiffness: np.ndarray) -> float:
    """Total element force of a muscle, N: ``sum_i k_i z_i`` (left to right); `z` m, the
    stiffnesses N/m."""
    total = z[0] * stiffness[0]
    for i in range(1, z.shape[0]):
        total = total + z[i] * stiffness[i]
    return total


@compiled
def rate_damping(p_gauge_pa: float, eps: float, p_ref_pa: float, gamma: float,
                 rate_factor: float, muscle: np.ndarray) -> float:
    """The bending damping of one muscle's rate-dependent friction, N m s/rad: its normal load
    (`normal_load_pa` at gauge pressure `p_gauge_pa` Pa, times the contact area ratio at
    contraction `eps`) times `rate_factor` (the run's friction factor times ``r^2 eta``,
    N m s/(Pa rad))."""
    return (normal_load_pa(p_gauge_pa, p_ref_pa, gamma) * mckibben.contact_area_ratio(eps, muscle)
            * rate_factor)
