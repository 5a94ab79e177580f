"""Benchmark: ``dualpam bench calibrate``, evaluations per second of a calibration on two tables.

One evaluation is what one step of a fit costs: the paper's PID and PID+FF tables
(18 target rows, paper Tables III-IV) as a `TableProblem`, i.e. 9 references x 2 methods x
--repeats closed-loop runs in one vectorised batch, scored. The benchmark runs --evaluations
of them (parameter sets spread over the default fit's bounds) on --workers local processes
(or a Ray cluster, --ray) and prints the wall time, evaluations per second, and what the
default ``dualpam calibrate`` (48 CMA-ES evaluations, then least squares over the smooth
parameters) would take at that rate. Goal: a calibration within 30 minutes on 2 cores.
"""
import argparse
import time

import numpy as np

from dualpam_control.core.compensator import Method
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.evaluators import default_workers, make_evaluator
from dualpam_sim.calibration.residuals import TableProblem
from dualpam_sim.calibration.targets import FITTED_METRICS, TargetRow
from dualpam_sim.experiments.paper_figures import METRICS, PAPER_TABLES
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.tools.arguments import positive_int

__all__ = ['GOAL_CALIBRATION_S', 'paper_targets', 'default_fit_evaluations', 'add_arguments',
           'run']

#: Goal: a calibration on the paper's two tables within this wall time on 2 cores, s.
GOAL_CALIBRATION_S = 1800.0


def paper_targets() -> tuple[TargetRow, ...]:
    """The paper's PID and PID+FF tables as target rows."""
    rows = []
    for label, method in (('PID', Method.PID), ('PID+FF', Method.PID_FF)):
        for (amplitude, period), values in PAPER_TABLES[label].items():
            metrics = dict(zip(METRICS, values))
            rows.append(TargetRow(f'paper {label}', amplitude, period, method,
                                  {m: metrics[m] for m in FITTED_METRICS}))
    return tuple(rows)


def default_fit_evaluations(rows=None, cma_evals: int = 48, lsq_steps: int = 6) -> int:
    """Evaluations of a default fit: start, CMA-ES, and per least-squares step one function
    evaluation plus a Jacobian (one column per smooth parameter)."""
    rows = parameters.parse_names(parameters.DEFAULT_NAMES) if rows is None else rows
    smooth = sum(1 for r in rows if r.smooth)
    return 1 + cma_evals + lsq_steps * (1 + smooth)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam bench calibrate``."""
    parser.add_argument('--evaluations', type=int, default=None,
                        help='evaluations to time (default: two per worker)')
    parser.add_argument('--workers', type=positive_int, default=default_workers(),
                        help='local worker processes')
    parser.add_argument('--ray', metavar='ADDRESS', default=None,
                        help='evaluate on a Ray cluster instead (ray.init address)')
    parser.add_argument('--repeats', type=int, default=5, help='repeats per target reference')


def run(args: argparse.Namespace) -> int:
    """Time the evaluations and print the rates; returns the exit code (130/143 when
    interrupted by SIGINT/SIGTERM, the workers stopped)."""
    if args.repeats < 1 or (args.evaluations is not None and args.evaluations < 1):
        raise CommandError('--repeats and --evaluations must be >= 1')
    rows = parameters.parse_names(parameters.DEFAULT_NAMES)
    problem = TableProblem(paper_targets(), rows, PlantParams(), args.repeats, 0)
    return run_interruptible('dualpam bench calibrate', lambda: _measure(args, rows, problem),
                             left='nothing measured')


def _measure(args: argparse.Namespace, rows, problem: TableProblem) -> int:
    """The work of `run` once the options are checked."""
    with make_evaluator(problem, args.workers, args.ray) as evaluator:
        n = args.evaluations or 2 * evaluator.workers
        unit = np.random.default_rng(0).uniform(0.3, 0.7, (n, len(rows)))
        value_sets = [parameters.from_unit(rows, u) for u in unit]
        t0 = time.perf_counter()
        residuals = evaluator.map(value_sets)
        wall = time.perf_counter() - t0
        workers = evaluator.workers
    rate = n / wall
    total = default_fit_evaluations(rows)
    print(f'dualpam bench calibrate: {n} evaluations ({len(problem.targets)} target rows x '
          f'{args.repeats} repeats each, {residuals[0].size} residuals) on {workers} worker(s)')
    print(f'wall {wall:.1f} s: {rate:.3f} evaluations/s, {wall / n:.1f} s per evaluation')
    print(f'a default calibration ({total} evaluations) would take about {total / rate / 60:.1f} '
          f'min (goal: {GOAL_CALIBRATION_S / 60:.0f} min)')
    return 0
