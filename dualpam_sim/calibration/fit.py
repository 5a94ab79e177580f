"""The fit: CMA-ES for the non-smooth parameters, bounded least squares for the smooth ones.

Parameters are fitted in unit coordinates (each scaled to [0, 1] between its bounds). A round
first runs CMA-ES (the ``cma`` package, seeded, bounded to [0, 1], population evaluated in
parallel) on the non-smooth parameters with the smooth ones held (a single non-smooth
parameter: ``scipy.optimize.minimize_scalar``'s bounded Brent search, as CMA-ES needs two
dimensions), then
``scipy.optimize.least_squares`` (trust-region reflective, bounded) on the smooth ones with
the non-smooth ones held; its Jacobian is a forward difference of `diff_step` in unit
coordinates, all columns evaluated in parallel. The cost is the sum of squared residuals.
Every evaluation is kept (`FitResult.history`) for the convergence plot; one progress line
per CMA-ES generation and per least-squares step goes to `progress`.  With `global_search`
the CMA-ES stage runs over every parameter, the smooth ones too (a cost with many local minima,
such as the PID+AF / PID+FF ratio's), and least squares then polishes the smooth ones.
"""
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Optional

import cma
import numpy as np
import scipy.optimize

from dualpam_sim.calibration import parameters

__all__ = ['Evaluation', 'FitResult', 'fit']


@dataclass(frozen=True)
class Evaluation:
    """One evaluation: which stage made it, its cost and its parameter values (their units)."""

    stage: str
    cost: float
    values: tuple


@dataclass
class FitResult:
    """Start and best parameter values (their units), their residuals, and every evaluation."""

    rows: tuple
    start: np.ndarray
    best: np.ndarray
    start_residuals: np.ndarray
    best_residuals: np.ndarray
    history: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def start_cost(self) -> float:
        """Sum of squared residuals at the start."""
        return float(np.sum(self.start_residuals ** 2))

    @property
    def best_cost(self) -> float:
        """Sum of squared residuals at the best values."""
        return float(np.sum(self.best_residuals ** 2))


class _Tracker:
    """Evaluates unit-coordinate vectors of all rows through the evaluator, keeps the best."""

    def __init__(self, rows, evaluator, progress, x_start):
        self.rows = rows
        self.evaluator = evaluator
        self.progress = progress
        self.history = []
        self.t0 = time.perf_counter()
        self.best_x = np.array(x_start, dtype=float)
        self.best_r = None

    def evaluate(self, stage: str, xs: list[np.ndarray]) -> list[np.ndarray]:
        values = [parameters.from_unit(self.rows, x) for x in xs]
        residuals = self.evaluator.map(values)
        for x, v, r in zip(xs, values, residuals):
            cost = float(np.sum(r ** 2)) if np.all(np.isfinite(r)) else float('inf')
            self.history.append(Evaluation(stage, cost, tuple(float(a) for a in v)))
            if self.best_r is None or cost < float(np.sum(self.best_r ** 2)):
                self.best_x, self.best_r = np.array(x, dtype=float), r
        return residuals

    def say(self, what: str) -> None:
        best = float(np.sum(self.best_r ** 2))
        self.progress(f'  {what}: best cost {best:.4g}, max |r| {np.max(np.abs(self.best_r)):.3g}'
                      f' ({len(self.history)} evaluations, {time.perf_counter() - self.t0:.0f} s)')


def _scalar_stage(tracker: _Tracker, idx: np.ndarray, max_evals: int) -> None:
    """One non-smooth parameter: bounded Brent search (CMA-ES needs two dimensions or more)."""
    base = tracker.best_x.copy()

    def cost(z):
        x = base.copy()
        x[idx] = z
        r = tracker.evaluate('cma', [x])[0]
        tracker.say(f'bounded scalar search evaluation {len(tracker.history)}')
        return float(np.sum(r ** 2)) if np.all(np.isfinite(r)) else 1e300

    scipy.optimize.minimize_scalar(cost, bounds=(0.0, 1.0), method='bounded',
                                   options={'maxiter': int(max_evals), 'xatol': 1e-4})


def _cma_stage(tracker: _Tracker, idx: np.ndarray, seed: int, max_evals: int,
               sigma0: float) -> None:
    if idx.size == 1:
        _scalar_stage(tracker, idx, max_evals)
        return
    base = tracker.best_x.copy()
    opts = {'bounds': [0.0, 1.0], 'seed': int(seed) + 1, 'maxfevals': int(max_evals),
            'verbose': -9, 'tolfun': 1e-6}
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')                     # cma's notes on small dimensions
        es = cma.CMAEvolutionStrategy(list(base[idx]), sigma0, opts)
        generation = 0
        while not es.stop():
            pop = es.ask()
            xs = []
            for p in pop:
                x = base.copy()
                x[idx] = np.clip(p, 0.0, 1.0)
                xs.append(x)
            residuals = tracker.evaluate('cma', xs)
            costs = [float(np.sum(r ** 2)) if np.all(np.isfinite(r)) else 1e300
                     for r in residuals]
            es.tell(pop, costs)
            generation += 1
            tracker.say(f'CMA-ES generation {generation}')


def _lsq_stage(tracker: _Tracker, idx: np.ndarray, max_steps: int, diff_step: float) -> None:
    base = tracker.best_x.copy()
    cache = {}

    def full(z):
        x = base.copy()
        x[idx] = np.clip(z, 0.0, 1.0)
        return x

    def fun(z):
        key = tuple(np.round(z, 12))
        if key not in cache:
            cache[key] = tracker.evaluate('least_squares', [full(z)])[0]
            tracker.say(f'least squares evaluation {len(cache)}')
        return cache[key]

    def jac(z):
        f0 = fun(z)
        steps = np.where(z + diff_step <= 1.0, diff_step, -diff_step)
        xs = []
        for j in range(len(z)):
            zj = z.copy()
            zj[j] += steps[j]
            xs.append(full(zj))
        columns = tracker.evaluate('least_squares', xs)
        return np.stack([(c - f0) / s for c, s in zip(columns, steps)], axis=1)

    z0 = np.clip(base[idx], 0.0, 1.0)
    scipy.optimize.least_squares(fun, z0, jac=jac, bounds=(0.0, 1.0), method='trf',
                                 max_nfev=int(max_steps), x_scale=1.0, xtol=1e-4, ftol=1e-4)


def fit(problem, evaluator, *, seed: int = 0, cma_evals: int = 48, lsq_steps: int = 6,
        rounds: int = 1, sigma0: float = 0.15, diff_step: float = 0.03,
        global_search: bool = False,
        progress: Optional[Callable[[str], None]] = print) -> FitResult:
    """Fit `problem.rows` (see the module docstring); returns the start, the best and the path.

    Parameters
    ----------
    problem : TableProblem or BagProblem
        Its ``rows`` are fitted, starting from their values in ``problem.base``.
    evaluator : LocalEvaluator or RayEvaluator
        Evaluates lists of parameter sets (`dualpam_sim.calibration.evaluators`).
    seed : int
        Seed of CMA-ES.
    cma_evals : int
        Evaluations per CMA-ES stage (non-smooth parameters).
    lsq_steps : int
        Function evaluations per least-squares stage (each step also costs one Jacobian).
    rounds : int
        Alternations of the two stages.
    sigma0 : float
        Initial CMA-ES step, unit coordinates (- ).
    diff_step : float
        Finite-difference step of the Jacobian, unit coordinates (- ).
    global_search : bool
        CMA-ES over every parameter, not only the non-smooth ones.
    progress : callable, optional
        Receives one line per generation and step (None: silent).
    """
    rows = tuple(problem.rows)
    say = progress or (lambda line: None)
    start = parameters.values_of(problem.base, rows)
    x0 = parameters.to_unit(rows, start)
    tracker = _Tracker(rows, evaluator, say, x0)
    start_r = tracker.evaluate('start', [x0])[0]
    tracker.say('start')
    smooth = np.array([i for i, r in enumerate(rows) if r.smooth], dtype=int)
    rough = np.array([i for i, r in enumerate(rows) if global_search or not r.smooth],
                     dtype=int)
    for _ in range(int(rounds)):
        if rough.size and cma_evals > 0:
            _cma_stage(tracker, rough, seed, cma_evals, sigma0)
        if smooth.size and lsq_steps > 0:
            _lsq_stage(tracker, smooth, lsq_steps, diff_step)
    best = parameters.from_unit(rows, tracker.best_x)
    return FitResult(rows, start, best, start_r, tracker.best_r, tracker.history,
                     time.perf_counter() - tracker.t0)
