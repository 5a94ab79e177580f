"""The hysteresis trends as residuals of a fit: ``dualpam calibrate --trends``.

A twin fitted to metric tables or recorded runs can reach them by losing what the paper's
characterisation found on the real actuator (Sec. II-B: dead-zones that widen with bending,
asymmetric and rate-independent loops). `TrendsTerm` runs protocols (a) and (b) at
`period_s` and (a) again at twice that, on the parameters being fitted, and turns every trend
of `dualpam_sim.experiments.hysteresis_trends` into one residual, zero where it holds:
``max(0, -margin) / SCALES[name]``: one unit for a trend missed by its scale, a tenth or
less of the widths it compares (10 kPa), a quarter of the branches' 1 deg tolerance.
"""
from dataclasses import dataclass

import numpy as np

from dualpam_sim.experiments import characterize, hysteresis_trends
from dualpam_sim.physics.params import PlantParams

__all__ = ['SCALES', 'TrendsTerm']

#: One unit of each trend's residual, in the unit of its margin.
SCALES = {'a_top_widens': 10.0,                # kPa
          'b_bottom_widens_unbending': 10.0,   # kPa
          'b_bottom_share_grows': 0.02,        # share of the loop's pressure span
          'a_ends_differ': 10.0,               # kPa
          'b_ends_differ': 10.0,               # kPa
          'a_ends_scale_apart': 0.1,           # natural log of a width ratio
          'rate_independent_widths': 0.04,     # relative width difference
          'rate_independent_branches': 0.25}   # deg


@dataclass(frozen=True)
class TrendsTerm:
    """The trends of the twin as residuals: protocols at `period_s` (s) and twice that, on the
    actuator of `seed`."""

    seed: int = 0
    period_s: float = 16.0

    def trends(self, params: PlantParams) -> list:
        """The `hysteresis_trends.Trend` s of the twin `params`."""
        runs = characterize.run_protocols(
            characterize.protocols(self.period_s)
            + (characterize.protocols(2.0 * self.period_s, cycles=3)[0],), params, self.seed)
        return hysteresis_trends.trends(*runs)

    def residuals(self, params: PlantParams) -> np.ndarray:
        """One residual per trend (`labels` order)."""
        return np.array([max(0.0, -t.margin) / SCALES[t.name] for t in self.trends(params)])

    @staticmethod
    def labels() -> list[str]:
        """``trend <name>`` per residual."""
        return [f'trend {name}' for name in hysteresis_trends.TREND_NAMES]
