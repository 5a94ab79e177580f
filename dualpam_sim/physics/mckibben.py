"""McKibben muscle: Tondu-Lopez force, braid-geometry volume and braid contact area.

Contraction ``eps = (L0 - L) / L0`` (positive when the muscle shortens; negative when it is
stretched). Tondu and Lopez (IEEE Control Systems 2000):

    F = pi r0^2 p_eff [a (1 - k eps)^2 - b],   a = 3 / tan^2(alpha0),   b = 1 / sin^2(alpha0)

with ``p_eff`` the gauge pressure left after the bladder's threshold pressure, and the force
clamped at zero (a braid cannot push). An inextensible braid of fixed thread length has
``cos alpha = (1 - eps) cos alpha0``, radius ``r0 sin alpha / sin alpha0`` and length
``L0 cos alpha / cos alpha0``, so

    V / V0 = (1 - eps) (1 - (1 - eps)^2 cos^2 alpha0) / sin^2 alpha0,     V0 = pi r0^2 L0
    S / S0 = sin alpha cos alpha / (sin alpha0 cos alpha0)       (lateral contact area)

A stretched muscle cannot pass the point where its fibres run straight (cos alpha = 1): there
volume and contact area reach zero and stay there.
"""
import math
from functools import lru_cache

import numpy as np

from dualpam_drivers.compiled import compiled
from dualpam_sim.physics.params import PlantParams

__all__ = ['contact_area_ratio', 'force_n', 'muscle_constants', 'volume_m3']

# Where `muscle_constants` puts each number.
AREA, TONDU_A, TONDU_B, TONDU_K, THRESHOLD, COS0, V0B, SINCOS0 = range(8)


@lru_cache(maxsize=32)
def muscle_constants(params: PlantParams) -> np.ndarray:
    """The muscle's numbers as the compiled functions read them: area m^2, Tondu-Lopez a, b,
    k (-), threshold Pa, cos(alpha0), V0 b m^3 and sin(alpha0) cos(alpha0)."""
    alpha = np.deg2rad(params.braid_angle_deg)
    sin0, cos0 = float(np.sin(alpha)), float(np.cos(alpha))
    area = float(np.pi * params.muscle_radius_m ** 2)
    b = 1.0 / sin0 ** 2
    out = np.array([area, 3.0 * cos0 ** 2 / sin0 ** 2, b, params.tondu_k,
                    params.threshold_pressure_pa, cos0, area * params.muscle_length_m * b,
                    sin0 * cos0])
    out.flags.writeable = False
    return out


@compiled
def force_n(p_gauge_pa: float, eps: float, c: np.ndarray) -> float:
    """Tension of a muscle, N, at gauge pressure `p_gauge_pa` (Pa) and contraction `eps` (-)."""
    p_eff = max(p_gauge_pa - c[THRESHOLD], 0.0)
    x = 1.0 - c[TONDU_K] * eps
    shape = c[TONDU_A] * (x * x) - c[TONDU_B]
    return c[AREA] * p_eff * max(shape, 0.0)


@compiled
def _cos_alpha(eps: float, c: np.ndarray) -> float:
    return min((1.0 - eps) * c[COS0], 1.0)


@compiled
def volume_m3(eps: float, c: np.ndarray) -> float:
    """Air volume of a muscle, m^3, at contraction `eps` (without the dead volume)."""
    cos_a = _cos_alpha(eps, c)
    return c[V0B] * cos_a * (1.0 - cos_a * cos_a) / c[COS0]


@compiled
def contact_area_ratio(eps: float, c: np.ndarray) -> float:
    """Lateral bladder-braid contact area relative to rest, - (0 once the fibres are straight)."""
    cos_a = _cos_alpha(eps, c)
    return cos_a * math.sqrt(1.0 - cos_a * cos_a) / c[SINCOS0]
