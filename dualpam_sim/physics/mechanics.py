"""Bending mechanics of plate plus both muscles: one angle, two coupled contractions.

Both muscles lie at ``lever_arm_m`` either side of the plate's neutral plane, so bending by
``theta`` (rad, positive toward A) shortens A and lengthens B by the same arc:

    eps_A = + r theta / L0,    eps_B = - r theta / L0

The muscles' net pulls act on the same lever arm; the plate and sheath add a linear spring and
a viscous damper, the bladders' and sheath's rubber a viscoelastic branch (a spring k_v in
series with a dashpot, whose end sits at theta_v), the muscles, plate and metal end an inertia:

    J theta'' = r (F_A - F_B) - k theta - k_v (theta - theta_v) - c theta'
    theta_v' = (theta - theta_v) / tau_v

J and c follow from the vented bending mode: ``J = (k + k_v) / (2 pi f)^2`` and
``c = 2 zeta sqrt((k + k_v) J)`` with f = ``bending_mode_hz`` and zeta =
``bending_damping_ratio`` (a lightly damped mode: the viscoelastic branch is stiff against it).
A steady bending relaxes the branch, so the static stiffness is k.

Vented muscles pull nothing and every friction element is relaxed, so the plate rests at 0.
"""
import math
from functools import lru_cache

from dualpam_drivers.compiled import compiled
from dualpam_sim.physics.params import PlantParams

__all__ = ['creep_gain', 'damping_nms_per_rad', 'inertia_kg_m2', 'omega_update']


@lru_cache(maxsize=32)
def inertia_kg_m2(params: PlantParams) -> float:
    """Moment of inertia of the bending, kg m^2, from the vented mode's frequency."""
    k = params.plate_stiffness_nm_per_rad + params.creep_stiffness_nm_per_rad
    return k / (2.0 * math.pi * params.bending_mode_hz) ** 2


@lru_cache(maxsize=32)
def damping_nms_per_rad(params: PlantParams) -> float:
    """Viscous damping of the bending, N m s/rad, from the vented mode's damping ratio."""
    k = params.plate_stiffness_nm_per_rad + params.creep_stiffness_nm_per_rad
    return 2.0 * params.bending_damping_ratio * math.sqrt(k * inertia_kg_m2(params))


def creep_gain(params: PlantParams, h: float) -> float:
    """The dashpot's share of the way to the angle over ``h`` s, - (exact for a held angle):
    ``theta_v' = theta_v + (theta - theta_v) * creep_gain``."""
    return -math.expm1(-h / params.creep_time_s)


@compiled
def omega_update(theta: float, omega: float, pull_a: float, pull_b: float, creep: float,
                 lever_arm_m: float, k_plate: float, k_creep: float, h_per_j: float,
                 damping_den: float) -> float:
    """Bending rate after a sub-step, rad/s; semi-implicit (springs and pulls explicit, damping
    implicit, so any damping is stable):

        omega' = (omega + h (r (F_A - F_B) - k theta - k_v (theta - theta_v)) / J) / (1 + h c / J)

    `theta`, `creep` (theta_v) rad, `omega` rad/s, pulls N, `lever_arm_m` r m, stiffnesses
    N m/rad, `h_per_j` = h / J and `damping_den` = 1 + h c / J.
    """
    torque = lever_arm_m * (pull_a - pull_b) - k_plate * theta - k_creep * (theta - creep)
    return (omega + h_per_j * torque) / damping_den
