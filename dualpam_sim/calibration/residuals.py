"""What a calibration minimises: the residuals of one set of plant parameters.

Two kinds, both picklable (they are sent to worker processes or a Ray cluster) and both
deterministic for a seed:

- `TableProblem`: the protocol's sinusoids named by the target rows (paper Sec. IV: 7
  periods from rest, the central 5 scored, the mean of `repeats` runs with common random
  numbers), with each row's method and the paper's controller settings, in one vectorised
  batch. Residual per row and fitted metric: ``(ours / target - 1) / band``
  (`dualpam_sim.calibration.targets.BANDS`), so |r| <= 1 is within the band.
- `BagProblem`: recorded runs replayed open loop (`dualpam_sim.calibration.bag_runs`).
  Residuals: the simulated minus the recorded angle over ``ANGLE_SCALE_DEG`` and pressures
  over ``PRESSURE_SCALE_KPA``, every `stride`-th sample after `skip_s`.

Either may append the gain limit's residuals (`gain_limit`: a
`dualpam_sim.calibration.gain_limit.GainLimitTerm`) and then the hysteresis trends' (`trends`:
a `dualpam_sim.calibration.trends_term.TrendsTerm`) to its own.
"""
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from dualpam_control.evaluation.scoring import score_record
from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.bag_runs import RecordedRun, replay
from dualpam_sim.calibration.gain_limit import GainLimitTerm
from dualpam_sim.calibration.targets import (
    BANDS,
    FITTED_METRICS,
    RATIO_BAND,
    TargetRow,
    ratio_pairs,
)
from dualpam_sim.calibration.trends_term import TrendsTerm
from dualpam_sim.experiments.closed_loop import ControllerSettings, Job, simulate_jobs
from dualpam_sim.experiments.paper import protocol_reference
from dualpam_sim.physics.params import PlantParams

__all__ = ['ANGLE_SCALE_DEG', 'PRESSURE_SCALE_KPA', 'TableProblem', 'BagProblem', 'extra_labels']

#: Angle difference that counts as one unit of residual in a bag fit, deg.
ANGLE_SCALE_DEG = 1.0
#: Pressure difference that counts as one unit of residual in a bag fit, kPa.
PRESSURE_SCALE_KPA = 10.0


def _terms(problem) -> list:
    """The extra terms of a problem that it has, in residual order."""
    return [t for t in (problem.gain_limit, problem.trends) if t is not None]


def _appended(problem, own: np.ndarray, params: PlantParams) -> np.ndarray:
    """`own` residuals, then those of the problem's extra terms on `params`."""
    return np.concatenate([own] + [t.residuals(params) for t in _terms(problem)])


def extra_labels(problem) -> list[str]:
    """The labels of the residuals a problem's extra terms append (gain limit, trends)."""
    return [label for t in _terms(problem) for label in t.labels()]


@dataclass(frozen=True)
class TableProblem:
    """Fit `rows` of `base` to target metric tables (see the module docstring)."""

    targets: tuple[TargetRow, ...]
    rows: tuple[parameters.FitParameter, ...]
    base: PlantParams
    repeats: int = 5
    seed: int = 0
    settings: Optional[ControllerSettings] = None
    gain_limit: Optional[GainLimitTerm] = None
    trends: Optional[TrendsTerm] = None
    ratio_weight: float = 1.0

    def params(self, values: Sequence[float]) -> PlantParams:
        """The plant with the fitted parameters set to `values` (their units)."""
        return parameters.apply(self.base, self.rows, values)

    def _ratio_pairs(self) -> list[tuple[int, int]]:
        return ratio_pairs(self.targets) if self.ratio_weight > 0 else []

    def means(self, values: Sequence[float]) -> list[dict]:
        """Per target row, the twin's mean metrics over the repeats ({metric: deg})."""
        groups = list(dict.fromkeys(t.key for t in self.targets))
        jobs = [Job(protocol_reference(a, p), m, r) for a, p, m in groups
                for r in range(self.repeats)]
        records = simulate_jobs(jobs, self.seed, self.params(values), self.settings)
        scored = [score_record(r).metrics.as_dict() for r in records]
        per_group = {}
        for i, key in enumerate(groups):
            chunk = scored[i * self.repeats:(i + 1) * self.repeats]
            per_group[key] = {m: float(np.mean([c[m] for c in chunk])) for m in chunk[0]}
        return [per_group[t.key] for t in self.targets]

    def residuals_of(self, means: Sequence[dict]) -> np.ndarray:
        """Residuals of given means (`means` order: the target rows): each row's metrics,
        then the PID+AF / PID+FF RMSE ratio of each reference that has both
        (`targets.ratio_pairs`), times `ratio_weight` (none when it is 0)."""
        rows = [(mean[m] / t.metrics[m] - 1.0) / BANDS[m]
                for t, mean in zip(self.targets, means) for m in FITTED_METRICS]
        ratios = [self.ratio_weight * (means[af]['rmse_deg'] / means[ff]['rmse_deg']
                                       - self.targets[af].metrics['rmse_deg']
                                       / self.targets[ff].metrics['rmse_deg']) / RATIO_BAND
                  for ff, af in self._ratio_pairs()]
        return np.array(rows + ratios)

    def residuals(self, values: Sequence[float]) -> np.ndarray:
        """Residuals at `values`, one per target row and fitted metric (row-major), then the
        extra terms' (`extra_labels`)."""
        return _appended(self, self.residuals_of(self.means(values)), self.params(values))

    def labels(self) -> list[str]:
        """One label per residual: ``<method> <amplitude>deg/<period>s <metric>``, then
        ``pid_af/pid_ff <amplitude>deg/<period>s rmse`` per ratio, then the extra terms'."""
        ratios = [self.targets[af] for _, af in self._ratio_pairs()]
        return ([f'{t.method.value} {t.amplitude_deg:g}deg/{t.period_s:g}s {m}'
                 for t in self.targets for m in FITTED_METRICS]
                + [f'pid_af/pid_ff {t.amplitude_deg:g}deg/{t.period_s:g}s rmse' for t in ratios]
                + extra_labels(self))


@dataclass(frozen=True)
class BagProblem:
    """Fit `rows` of `base` to recorded runs replayed open loop (see the module docstring)."""

    runs: tuple[RecordedRun, ...]
    rows: tuple[parameters.FitParameter, ...]
    base: PlantParams
    stride: int = 25
    skip_s: float = 0.5
    gain_limit: Optional[GainLimitTerm] = None
    trends: Optional[TrendsTerm] = None

    def params(self, values: Sequence[float]) -> PlantParams:
        """The plant with the fitted parameters set to `values` (their units)."""
        return parameters.apply(self.base, self.rows, values)

    def _parts(self, values: Sequence[float]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per run, (angle residuals, pressure residuals) on the compared samples."""
        out = []
        for run, (angle, p) in zip(self.runs, replay(self.params(values), self.runs)):
            pick = np.zeros(run.n_samples, dtype=bool)
            first = int(np.ceil(self.skip_s / run.sample_period_s))
            pick[first::self.stride] = True
            d_angle = np.where(pick & np.isfinite(run.angle_deg), angle - run.angle_deg, 0.0)
            d_p = np.zeros(0)
            if run.p_kpa is not None:
                ok = pick[:, None] & np.isfinite(run.p_kpa)
                d_p = np.where(ok, p - np.nan_to_num(run.p_kpa), 0.0)[pick].ravel()
            out.append((d_angle[pick] / ANGLE_SCALE_DEG, d_p / PRESSURE_SCALE_KPA))
        return out

    def residuals(self, values: Sequence[float]) -> np.ndarray:
        """Residuals at `values`: every run's angle, then pressure residuals; then the extra
        terms' (`extra_labels`)."""
        own = np.concatenate([np.concatenate(part) for part in self._parts(values)])
        return _appended(self, own, self.params(values))

    def rms(self, values: Sequence[float]) -> list[tuple[float, float]]:
        """Per run, the RMS angle error (deg) and RMS pressure error (kPa) of the replay."""
        return [(float(np.sqrt(np.mean(a ** 2))) * ANGLE_SCALE_DEG,
                 float(np.sqrt(np.mean(p ** 2))) * PRESSURE_SCALE_KPA if p.size else float('nan'))
                for a, p in self._parts(values)]
