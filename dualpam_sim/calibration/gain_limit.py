"""The gain limit as residuals of a fit: ``dualpam calibrate --gain-limit``.

The paper's real loop has an outer-gain limit (Sec. III: "an excessive gain increase might
instigate instability"), and a twin that a researcher tunes on must keep it; metric tables
and recorded runs under the paper's gains do not show it. `GainLimitTerm` runs the gain
sweep of `dualpam_sim.experiments.gain_sweep` (PID with K_P(0) = k x 0.08 kPa/deg at 20 deg /
2 s and 20 deg / 8 s) on the parameters being fitted and turns its shape into two residuals
per reference, zero where the shape holds:

- optimum: ``max(0, ln(low / high)) / OPTIMUM_SCALE``, with ``low`` the lowest RMSE at
  k <= `OPTIMUM_MAX_FACTOR` and ``high`` the lowest at larger k: one unit when a gain above
  twice the paper's errs 10 % less than every gain up to it;
- ringing: ``max(0, ln(RING_THRESHOLD_DEG / s)) / RING_SCALE``, with ``s`` the angle's
  standard deviation at the end of the hold at k = `RING_FACTOR` (mean over the repeats): one
  unit when k = 6 settles to half the ringing threshold.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from dualpam_sim.experiments import gain_sweep
from dualpam_sim.experiments.closed_loop import ControllerSettings
from dualpam_sim.experiments.paper import CYCLES
from dualpam_sim.physics.params import PlantParams

__all__ = ['OPTIMUM_MAX_FACTOR', 'RING_FACTOR', 'OPTIMUM_SCALE', 'RING_SCALE', 'shape_residuals',
           'GainLimitTerm']

#: The RMSE should be lowest at some k up to this factor on the paper's K_P(0).
OPTIMUM_MAX_FACTOR = 2.0
#: The factor at which the loop should ring after the reference stops.
RING_FACTOR = 6.0
#: One unit of the optimum residual: the best larger gain errs 10 % less (natural log).
OPTIMUM_SCALE = math.log(1.1)
#: One unit of the ringing residual: k = 6 settles to half the threshold (natural log).
RING_SCALE = math.log(2.0)


def shape_residuals(rows: Sequence[gain_sweep.SweepRow]) -> np.ndarray:
    """The residuals of a sweep's `rows` (see the module docstring), in `GainLimitTerm.labels`
    order; `rows` must hold factors on both sides of `OPTIMUM_MAX_FACTOR` and `RING_FACTOR`."""
    means = gain_sweep.mean_by_factor(rows)
    out = []
    for _, period in gain_sweep.REFERENCES:
        rmse = {k: m[0] for (p, k), m in means.items() if p == period}
        low = min(v for k, v in rmse.items() if k <= OPTIMUM_MAX_FACTOR)
        high = min(v for k, v in rmse.items() if k > OPTIMUM_MAX_FACTOR)
        hold = max(means[(period, RING_FACTOR)][2], 1e-9)     # an exactly still angle
        out.append(max(0.0, math.log(low / high)) / OPTIMUM_SCALE)
        out.append(max(0.0, math.log(gain_sweep.RING_THRESHOLD_DEG / hold)) / RING_SCALE)
    return np.array(out)


@dataclass(frozen=True)
class GainLimitTerm:
    """The gain sweep's shape as residuals: `repeats` runs per factor, `cycles` periods per run,
    the factors on the K_P(0) of `settings` (default: the paper's controller)."""

    seed: int = 0
    repeats: int = 1
    cycles: int = CYCLES
    settings: Optional[ControllerSettings] = None

    def residuals(self, params: PlantParams) -> np.ndarray:
        """The four residuals of the twin `params` (`labels` order)."""
        cfg = ControllerSettings() if self.settings is None else self.settings
        records = gain_sweep.run_sweep(gain_sweep.FACTORS, self.repeats, self.seed, params,
                                       cfg, self.cycles)
        return shape_residuals(gain_sweep.sweep_rows(records, cfg.outer.kp0_kpa_per_deg))

    @staticmethod
    def labels() -> list[str]:
        """``gain limit <amplitude>deg/<period>s optimum|ringing`` per residual."""
        return [f'gain limit {a:g}deg/{p:g}s {what}' for a, p in gain_sweep.REFERENCES
                for what in ('optimum', 'ringing')]
