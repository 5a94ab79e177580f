"""The objective of ``dualpam tune``: protocol RMSE on the twin, with stability as a constraint.

One evaluation of a parameter vector is one batch of the vectorised runner (PID+AF):

- the protocol references (paper Sec. IV, central periods scored), each over `repeats` plants
  (repeat r draws the twin's per-run variation and noise from ``default_rng([seed, r])``);
- the stability set: compound references (`dualpam_control.core.compound_references`), each
  played three times and then held `gain_sweep.HOLD_S`, one plant.

`TuneProblem.residuals` (the contract of `dualpam_sim.calibration.evaluators`) returns the
references' RMSE, deg (mean over the repeats), then one stability excess: the largest angle std
over the end of a hold minus `gain_sweep.RING_THRESHOLD_DEG` (deg, > 0 when some run rings).
`cost` turns that into the scalar the search minimises: the mean RMSE, plus `INFEASIBLE` and the
excess when a run rings (a hard constraint).
"""
import math
from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence

import numpy as np

from dualpam_control.core.compensator import Method
from dualpam_control.core.compound_references import COMPOUND_REFERENCES, PLAYS, played
from dualpam_control.evaluation.scoring import score_record
from dualpam_sim.experiments.closed_loop import Job, simulate_jobs
from dualpam_sim.experiments.gain_sweep import (
    HOLD_S,
    RING_THRESHOLD_DEG,
    hold_std_deg,
)
from dualpam_sim.experiments.paper import CYCLES, REFERENCES, protocol_reference
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.tuning import space

__all__ = ['INFEASIBLE', 'HELD_OUT', 'TuneProblem', 'cost']

#: Added to the cost of a parameter set under which some stability run rings.
INFEASIBLE = 1000.0
#: Held-out references (amplitude deg, period s) that the search never sees.
HELD_OUT = ((12.0, 8.0), (22.0, 8.0), (28.0, 8.0), (20.0, 3.0), (20.0, 5.0), (20.0, 7.0))


def cost(residuals: np.ndarray) -> float:
    """Mean RMSE (deg) of `residuals`, plus `INFEASIBLE` + the excess if a run rings."""
    r = np.asarray(residuals, dtype=float)
    if not np.all(np.isfinite(r)):
        return math.inf
    rmse, excess = r[:-1], r[-1]
    return float(np.mean(rmse)) + (INFEASIBLE + float(excess) if excess > 0 else 0.0)


@dataclass(frozen=True)
class TuneProblem:
    """Tuned `names` (flat position-loop parameters) scored on `protocol` x `repeats`.

    Attributes
    ----------
    names : tuple of str
        The flat parameter names a value vector sets (units in the names).
    protocol : tuple of (float, float)
        (amplitude deg, period s) of the scored sinusoids (centre 30 deg).
    cycles : int
        Periods per sinusoid (the first and last are not scored).
    repeats : int
        Plants per reference (the twin's per-run variation).
    seed : int
        Batch seed.
    stability : mapping
        name -> compound reference of the stability set (played `PLAYS` times, then held).
    plant_params : PlantParams, optional
        The twin (default ``PlantParams()``).
    """

    names: tuple
    protocol: tuple = REFERENCES
    cycles: int = CYCLES
    repeats: int = 2
    seed: int = 0
    stability: Mapping = field(default_factory=lambda: dict(COMPOUND_REFERENCES))
    plant_params: Optional[PlantParams] = None

    def jobs(self) -> list[Job]:
        """The batch of one evaluation: protocol x repeats, then the stability set."""
        jobs = [Job(protocol_reference(a, p, self.cycles), Method.PID_AF, r)
                for a, p in self.protocol for r in range(self.repeats)]
        for ref in self.stability.values():
            whole = played(ref, PLAYS)
            jobs.append(Job(whole, Method.PID_AF, 0, duration_s=whole.duration_s + HOLD_S))
        return jobs

    def run(self, values: Sequence[float]) -> tuple:
        """The batch's records under `values` (their units)."""
        settings = space.settings_of(space.config_of(self.names, values))
        return simulate_jobs(self.jobs(), self.seed, self.plant_params, settings)

    def residuals(self, values: Sequence[float]) -> np.ndarray:
        """RMSE per protocol reference (mean over repeats), deg, then the stability excess, deg."""
        records = self.run(values)
        n = len(self.protocol) * self.repeats
        rmse = [score_record(r).metrics.rmse_deg for r in records[:n]]
        per_ref = np.mean(np.reshape(rmse, (len(self.protocol), self.repeats)), axis=1)
        hold_std = [hold_std_deg(r) for r in records[n:]]
        excess = max(hold_std, default=0.0) - RING_THRESHOLD_DEG
        return np.append(per_ref, excess)
