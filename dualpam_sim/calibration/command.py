"""``dualpam calibrate``: fit the twin's physics to metric tables or to recorded runs.

``dualpam calibrate --targets FILE.csv [FILE.csv ...] [--method M ...] --out DIR`` fits the
named plant parameters (``--params``, default the friction, stiffness and exhaust parameters of
`dualpam_sim.calibration.parameters.DEFAULT_NAMES`; bounds from its table or ``--bounds``) so
that the protocol's runs (paper Sec. IV, the paper's gains) reproduce the tables' MAE, RMSE,
e_max and e_min row by row, and, for each reference that both a PID+FF and a PID+AF table name,
the ratio of their RMSEs (``--ratio-weight``, `dualpam_sim.calibration.targets.ratio_pairs`).
``dualpam calibrate --bags BAG [BAG ...] --out DIR`` fits them so that the recorded valve volts,
played into the twin, give the recorded angle and pressures. ``--gain-limit`` adds the residuals
of the outer gain's limit to either fit (`dualpam_sim.calibration.gain_limit`), so that the
fitted twin keeps it, and ``--trends`` the residuals of the hysteresis trends of paper Sec. II-B
(`dualpam_sim.calibration.trends_term`).

The fit (`dualpam_sim.calibration.fit`): CMA-ES on the non-smooth parameters, then bounded
least squares on the smooth ones, seeded; evaluations run in parallel on local worker
processes (``--workers``, default one per core) or on a Ray cluster (``--ray ADDRESS``).
Progress goes to the terminal, one line per CMA-ES generation and least-squares step. Outputs
in DIR (`dualpam_sim.calibration.outputs`): ``plant.yaml`` (load it with ``--plant-params``),
``parameters.csv``, ``before_after.md``, ``residuals.csv``, ``convergence.csv`` and
``convergence.png``. Bad input (a table without the needed columns, a bag without valve or angle
topics, an unknown parameter, bounds that exclude the start) fails with one line before any
run.
"""
import argparse
import shlex
import time
from pathlib import Path

import numpy as np

from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.calibration import outputs, parameters
from dualpam_sim.calibration.bag_runs import read_recorded_run
from dualpam_sim.calibration.evaluators import add_evaluator_options, make_evaluator
from dualpam_sim.calibration.fit import fit
from dualpam_sim.calibration.gain_limit import GainLimitTerm
from dualpam_sim.calibration.residuals import BagProblem, TableProblem, extra_labels
from dualpam_sim.calibration.targets import read_target_files
from dualpam_sim.calibration.trends_term import TrendsTerm
from dualpam_sim.physics.params_file import add_plant_params_option, plant_params_from_args
from dualpam_sim.tools.arguments import seed

__all__ = ['parse_bounds', 'build_problem', 'command_line', 'add_arguments', 'run']


def parse_bounds(items) -> dict:
    """``NAME=LOWER:UPPER`` items as {name: (lower, upper)} (`CommandError` if malformed)."""
    out = {}
    for item in items or []:
        try:
            name, span = item.split('=', 1)
            lo, hi = (float(v) for v in span.split(':'))
        except ValueError:
            raise CommandError(f"--bounds takes NAME=LOWER:UPPER, got '{item}'") from None
        parameters.lookup(name)
        out[name] = (lo, hi)
    return out


def build_problem(args: argparse.Namespace):
    """The `TableProblem` or `BagProblem` the options ask for (all input checked here)."""
    base = plant_params_from_args(args)
    names = args.params or list(parameters.DEFAULT_NAMES)
    rows = parameters.check_start(base, parameters.parse_names(names), parse_bounds(args.bounds))
    if not args.ratio_weight >= 0:
        raise CommandError(f'--ratio-weight must be >= 0, got {args.ratio_weight:g}')
    if args.repeats < 1:
        raise CommandError('--repeats must be >= 1')
    term = GainLimitTerm(args.seed) if args.gain_limit else None
    trends = TrendsTerm(args.seed) if args.trends else None
    if args.targets:
        targets = read_target_files(args.targets, args.method)
        return TableProblem(tuple(targets), rows, base, args.repeats, args.seed,
                            gain_limit=term, trends=trends, ratio_weight=args.ratio_weight)
    if args.method:
        raise CommandError('--method applies to --targets tables, not to bags')
    if args.stride < 1 or args.skip_s < 0:
        raise CommandError('--stride must be >= 1 and --skip-s >= 0')
    runs = tuple(read_recorded_run(b, base.sample_period_s, base.p_atm_pa) for b in args.bags)
    return BagProblem(runs, rows, base, args.stride, args.skip_s, term, trends)


def command_line(args: argparse.Namespace) -> str:
    """The command that reproduces this fit (for the parameter file's header)."""
    parts = ['dualpam', 'calibrate']
    if args.targets:
        parts += ['--targets', *map(str, args.targets)]
        if args.method:
            parts += ['--method', *args.method]
    else:
        parts += ['--bags', *map(str, args.bags), '--stride', str(args.stride),
                  '--skip-s', f'{args.skip_s:g}']
    parts += ['--params', *(args.params or parameters.DEFAULT_NAMES)]
    if args.bounds:
        parts += ['--bounds', *args.bounds]
    if args.plant_params:
        parts += ['--plant-params', str(args.plant_params)]
    if args.gain_limit:
        parts += ['--gain-limit']
    if args.trends:
        parts += ['--trends']
    if args.targets:
        parts += ['--ratio-weight', f'{args.ratio_weight:g}']
    if args.global_search:
        parts += ['--global']
    parts += ['--repeats', str(args.repeats), '--seed', str(args.seed), '--cma-evals',
              str(args.cma_evals), '--lsq-steps', str(args.lsq_steps), '--rounds',
              str(args.rounds), '--out', str(args.out)]
    return shlex.join(parts)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam calibrate``."""
    data = parser.add_mutually_exclusive_group(required=True)
    data.add_argument('--targets', type=Path, nargs='+', metavar='FILE.csv',
                      help='target metric tables (columns amplitude_deg, period_s, mae_deg, '
                           'rmse_deg, e_max_deg, e_min_deg; method from a method column or '
                           '--method)')
    data.add_argument('--bags', type=Path, nargs='+', metavar='BAG',
                      help='recorded runs (rosbag2 MCAP with valve commands, angle and pressures)')
    parser.add_argument('--method', nargs='+', choices=('pid', 'pid_ff', 'pid_af'),
                        help='method of target files without a method column: one for all '
                             'files or one per file')
    parser.add_argument('--out', required=True, type=Path, help='output directory (created)')
    parser.add_argument('--params', nargs='+', metavar='NAME',
                        help='PlantParams fields to fit (default: '
                             + ' '.join(parameters.DEFAULT_NAMES) + '; table: '
                             'dualpam_sim/calibration/parameters.py, doc/plant.md)')
    parser.add_argument('--bounds', nargs='+', metavar='NAME=LOWER:UPPER',
                        help="narrower bounds of fitted parameters, in the parameter's unit")
    add_plant_params_option(parser)
    parser.add_argument('--gain-limit', action='store_true',
                        help='also fit the outer gain limit: at 20 deg / 2 s and / 8 s under '
                             'PID the loop ringing at K_P(0) = 6 x 0.08 kPa/deg (two '
                             'residuals, one gain sweep per evaluation)')
    parser.add_argument('--trends', action='store_true',
                        help='also fit the hysteresis trends of paper Sec. II-B (one residual '
                             'per trend, zero where it holds; protocols (a) and (b) at a 16 s '
                             'cycle and (a) at 32 s per evaluation)')
    parser.add_argument('--global', dest='global_search', action='store_true',
                        help='CMA-ES over every fitted parameter, the smooth ones too (then '
                             'least squares on those): for costs with many local minima')
    parser.add_argument('--ratio-weight', type=float, default=1.0, metavar='W',
                        help='weight of the PID+AF / PID+FF RMSE ratio residuals (each '
                             'reference both tables name; |r| <= 1 within +-0.1 of the '
                             "target's ratio); 0 leaves them out")
    parser.add_argument('--repeats', type=int, default=5,
                        help='repeats per target reference (tables; common random numbers)')
    parser.add_argument('--seed', type=seed, default=0, help='seed of the runs and of CMA-ES')
    parser.add_argument('--cma-evals', type=int, default=48,
                        help='evaluations of each CMA-ES stage (non-smooth parameters)')
    parser.add_argument('--lsq-steps', type=int, default=6,
                        help='function evaluations of each least-squares stage (smooth '
                             'parameters; each also costs a parallel Jacobian)')
    parser.add_argument('--rounds', type=int, default=1,
                        help='alternations of the CMA-ES and least-squares stages')
    add_evaluator_options(parser)
    parser.add_argument('--stride', type=int, default=25,
                        help='bags: compare every STRIDE-th sample')
    parser.add_argument('--skip-s', type=float, default=0.5,
                        help='bags: leave the first SKIP_S seconds out of the comparison, s')


def run(args: argparse.Namespace) -> int:
    """Fit, write the outputs, print a summary; returns the exit code (130/143 when
    interrupted by SIGINT/SIGTERM: no output written, the workers stopped)."""
    if min(args.cma_evals, args.lsq_steps) < 0 or args.rounds < 1:
        raise CommandError('--cma-evals and --lsq-steps must be >= 0 and --rounds >= 1')
    problem = build_problem(args)
    out = check_output_dir(args.out)
    kind = f'{len(problem.targets)} target rows' if args.targets else f'{len(args.bags)} bag(s)'
    print(f'dualpam calibrate: {kind}; fitting ' + ', '.join(r.name for r in problem.rows))
    return run_interruptible('dualpam calibrate', lambda: _fit_and_write(args, problem, out))


def _fit_and_write(args: argparse.Namespace, problem, out: Path) -> int:
    """The work of `run` once the input is checked."""
    t0 = time.perf_counter()
    with make_evaluator(problem, args.workers, args.ray) as evaluator:
        print(f'evaluations on {evaluator.workers} worker(s)'
              + (f' of the Ray cluster {args.ray}' if args.ray else ''))
        result = fit(problem, evaluator, seed=args.seed, cma_evals=args.cma_evals,
                     global_search=args.global_search,
                     lsq_steps=args.lsq_steps, rounds=args.rounds)
    fitted = problem.params(result.best)
    extra = extra_labels(problem)
    if args.targets:
        labels = problem.labels()
        table = outputs.table_before_after(problem.targets, problem.means(result.start),
                                           problem.means(result.best))
    else:
        labels = [f'{i}' for i in range(result.best_residuals.size - len(extra))] + extra
        table = outputs.bags_before_after(problem.runs, problem.rms(result.start),
                                          problem.rms(result.best))
    if extra:
        table += outputs.residuals_before_after(extra, result.start_residuals[-len(extra):],
                                                result.best_residuals[-len(extra):])
    with staged_outputs(out) as stage:
        outputs.write_params_file(stage / 'plant.yaml', fitted, command_line(args))
        outputs.write_parameters_csv(stage / 'parameters.csv', result)
        outputs.write_convergence(stage / 'convergence.csv', stage / 'convergence.png', result)
        outputs.write_residuals_csv(stage / 'residuals.csv', labels, result)
        (stage / 'before_after.md').write_text('# Calibration: before and after\n\n' + table)
    print(table)
    for row, a, b in zip(result.rows, result.start, result.best):
        print(f'{row.name}: {a:.4g} -> {b:.4g} {row.unit}')
    print(f'cost {result.start_cost:.4g} -> {result.best_cost:.4g}; max |residual| '
          f'{np.max(np.abs(result.start_residuals)):.3g} -> '
          f'{np.max(np.abs(result.best_residuals)):.3g}; {len(result.history)} evaluations in '
          f'{time.perf_counter() - t0:.0f} s')
    print(f'parameters: {out / "plant.yaml"} (load with --plant-params)')
    print(f'tables:     {out / "before_after.md"}, {out / "residuals.csv"}')
    print(f'plot:       {out / "convergence.png"}')
    return 0
