"""The gain limit as residuals of a fit: ``dualpam calibrate --gain-limit``.

The paper's real loop has an outer-gain limit (Sec. III: "an excessive gain increase might
instigate instability"), and a twin that a researcher tunes on must keep it; metric tables
and recorded runs under the paper's gains do not show it. `GainLimitTerm` runs the gain
sweep of `dualpam_sim.experiments.gain_sweep` (PID with K_P(0) = k x 0.08 kPa/deg at 20 deg /
2 s and 20 deg / 8 s) on the parameters being fitted and turns its shape into one residual
per reference, zero where the loop rings at k = `RING_FACTOR`:
``max(0, ln(RING_THRESHOLD_DEG / s)) / RING_SCALE``, with ``s`` the angle's standard deviation
at the end of the hold at k = 6 (mean over the repeats): one unit when k = 6 settles to half
the ringing threshold.  Where the sweep's lowest RMSE lies is not fitted: the paper measures no
fixed-gain sweep, and its words on gain margins say only that an excessive gain rings.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from dualpam_sim.experiments import gain_sweep
from dualpam_sim.experiments.closed_loop import ControllerSettings
from dualpam_sim.experiments.paper import CYCLES
from dualpam_sim.physics.params import PlantParams

__all__ = ['RING_FACTOR', 'RING_SCALE', 'shape_residuals', 'GainLimitTerm']

#: The factor at which the loop should ring after the reference stops.
RING_FACTOR = 6.0
#: One unit of the ringing residual: k = 6 settles to half the threshold (natural log).
RING_SCALE = math.log(2.0)


def shape_residuals(rows: Sequence[gain_sweep.SweepRow]) -> np.ndarray:
    """The residuals of a sweep's `rows` (see the module docstring), in `GainLimitTerm.labels`
    order; `rows` must hold `RING_FACTOR` for each reference."""
    means = gain_sweep.mean_by_factor(rows)
    out = []
    for _, period in gain_sweep.REFERENCES:
        hold = max(means[(period, RING_FACTOR)][2], 1e-9)     # an exactly still angle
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
        """The two residuals of the twin `params` (`labels` order)."""
        cfg = ControllerSettings() if self.settings is None else self.settings
        records = gain_sweep.run_sweep(gain_sweep.FACTORS, self.repeats, self.seed, params,
                                       cfg, self.cycles)
        return shape_residuals(gain_sweep.sweep_rows(records, cfg.outer.kp0_kpa_per_deg))

    @staticmethod
    def labels() -> list[str]:
        """``gain limit <amplitude>deg/<period>s ringing`` per residual."""
        return [f'gain limit {a:g}deg/{p:g}s ringing' for a, p in gain_sweep.REFERENCES]
