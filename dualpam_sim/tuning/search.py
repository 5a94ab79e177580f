"""The search of ``dualpam tune``: CMA-ES (the ``cma`` package) in unit coordinates, seeded and
bounded to [0, 1], each generation evaluated in parallel by an evaluator of
`dualpam_sim.calibration.evaluators` (local worker processes or a Ray cluster).

It starts at the paper's values (sigma0 in unit coordinates), keeps every evaluation for the
convergence plot, and prints one progress line per generation.
"""
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Sequence

import cma
import numpy as np

from dualpam_sim.tuning import space
from dualpam_sim.tuning.objective import cost

__all__ = ['SearchResult', 'search']


@dataclass
class SearchResult:
    """Start (paper) and best values (their units), their residuals, and the cost per evaluation."""

    names: tuple
    start: list
    best: list
    start_residuals: np.ndarray
    best_residuals: np.ndarray
    costs: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def start_cost(self) -> float:
        """`cost` at the start (the paper's values)."""
        return cost(self.start_residuals)

    @property
    def best_cost(self) -> float:
        """`cost` at the best values found."""
        return cost(self.best_residuals)


def search(ranges: Sequence[space.Range], evaluator, *, evals: int = 200, popsize: int = 0,
           sigma0: float = 0.15, seed: int = 0,
           progress: Callable[[str], None] = print) -> SearchResult:
    """Minimise `cost` of the evaluator's problem over `ranges` with CMA-ES (<= `evals`
    evaluations).

    Parameters
    ----------
    ranges : sequence of Range
        The tuned parameters (at least two: CMA-ES needs two dimensions).
    evaluator : LocalEvaluator or RayEvaluator
        Maps value vectors (their units) to residuals of the problem it holds.
    evals : int
        Evaluation budget, the start included.
    popsize : int
        Population per generation (0: cma's default, 4 + 3 ln n).
    sigma0 : float
        Initial step in unit coordinates.
    seed : int
        Seed of CMA-ES.
    progress : callable
        Receives one line per generation.
    """
    t0 = time.perf_counter()
    names = tuple(r.name for r in ranges)
    start = space.paper_values(ranges)
    start_r = evaluator.map([start])[0]
    result = SearchResult(names, start, start, start_r, start_r, [cost(start_r)])
    opts = {'bounds': [0.0, 1.0], 'seed': int(seed) + 1, 'maxfevals': max(1, int(evals) - 1),
            'verbose': -9}
    if popsize:
        opts['popsize'] = int(popsize)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')                     # cma's notes on small dimensions
        es = cma.CMAEvolutionStrategy(list(space.to_unit(ranges, start)), sigma0, opts)
        generation = 0
        while not es.stop() and len(result.costs) < evals:
            pop = es.ask()
            values = [space.from_unit(ranges, z) for z in pop]
            residuals = evaluator.map(values)
            costs = [cost(r) for r in residuals]
            es.tell(pop, [c if np.isfinite(c) else 1e300 for c in costs])
            for v, r, c in zip(values, residuals, costs):
                result.costs.append(c)
                if c < result.best_cost:
                    result.best, result.best_residuals = v, r
            generation += 1
            progress(f'  generation {generation}: best mean RMSE {result.best_cost:.4f} deg '
                     f'(paper {result.start_cost:.4f}), {len(result.costs)} evaluations, '
                     f'{time.perf_counter() - t0:.0f} s')
    result.seconds = time.perf_counter() - t0
    return result
