"""``dualpam tune --method pid_af --out DIR``: search the adaptive law's parameters on the twin.

The search (`dualpam_sim.tuning.search`, CMA-ES, seeded, bounded) tunes M1, b1, c1, M2, b2, c2,
mu and the bounds' ceiling and leak time constant (`dualpam_sim.tuning.space.LAW`; with
``--with-gains`` also K_ff and K_P(0)) for the lowest mean RMSE over the protocol's nine
references (paper Sec. IV) on ``--repeats`` plants of the twin (``--plant-params``, the calibrated
one), under the hard constraint that no compound reference (ramps and holds, steps, a chirp, a
sum of sines, each played three times) makes the loop ring (`dualpam_sim.tuning.objective`).
Evaluations run in parallel on local worker processes (``--workers``) or on a Ray cluster
(``--ray ADDRESS``), as in ``dualpam calibrate``; one progress line per generation.

Then the tuned values and the paper's are compared on the protocol and on held-out references
the search never saw (`problem.HELD_OUT`: other amplitudes and periods, another seed).  Outputs
in DIR (`dualpam_sim.tuning.outputs`): ``tuned.yaml`` (``--params-file`` or ``ros2 param
load``), ``convergence.csv``, ``convergence.png`` and ``tables.md``; with ``--doc PAGE`` the
tables also go into the block ``tune`` of that page.
"""
import argparse
from pathlib import Path

from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.calibration.evaluators import add_evaluator_options, make_evaluator
from dualpam_sim.experiments.paper import CYCLES
from dualpam_sim.physics.params_file import add_plant_params_option, plant_params_from_args
from dualpam_sim.tools.arguments import seed
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block
from dualpam_sim.tuning import outputs, space
from dualpam_sim.tuning.objective import HELD_OUT, TuneProblem
from dualpam_sim.tuning.search import search

__all__ = ['DOC_BLOCK', 'build_problem', 'add_arguments', 'run']

#: Generated block of the manual that ``--doc`` rewrites.
DOC_BLOCK = 'tune'


def build_problem(args: argparse.Namespace) -> tuple[tuple, TuneProblem]:
    """(ranges, problem) the options ask for; every option checked here (`CommandError`)."""
    if args.method != 'pid_af':
        raise CommandError(f"--method: only pid_af has an adaptive law to tune, got "
                           f"'{args.method}'")
    for name, low in (('repeats', 1), ('evals', 2), ('cycles', 3)):
        if getattr(args, name) < low:
            raise CommandError(f'--{name} must be >= {low}')
    if args.popsize < 0:
        raise CommandError('--popsize must be >= 0 (0: the default)')
    ranges = space.LAW + (space.GAINS if args.with_gains else ())
    problem = TuneProblem(tuple(r.name for r in ranges), cycles=args.cycles,
                          repeats=args.repeats, seed=args.seed,
                          plant_params=plant_params_from_args(args))
    return ranges, problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam tune``."""
    parser.add_argument('--method', default='pid_af', choices=('pid', 'pid_ff', 'pid_af'),
                        help='the method tuned (only pid_af has a law to tune)')
    parser.add_argument('--out', required=True, type=Path, help='output directory (created)')
    parser.add_argument('--evals', type=int, default=120, help='evaluation budget of CMA-ES')
    parser.add_argument('--popsize', type=int, default=0,
                        help="CMA-ES population per generation (0: cma's default)")
    parser.add_argument('--repeats', type=int, default=2,
                        help="plants per reference (the twin's per-run variation)")
    parser.add_argument('--cycles', type=int, default=CYCLES,
                        help='periods per protocol sinusoid (the first and last not scored)')
    parser.add_argument('--seed', type=seed, default=0, help='seed of the runs and of CMA-ES')
    parser.add_argument('--with-gains', action='store_true',
                        help='also tune K_ff and K_P(0) (paper Table I)')
    add_evaluator_options(parser)
    add_plant_params_option(parser)
    add_doc_option(parser, DOC_BLOCK)


def run(args: argparse.Namespace, problem: TuneProblem | None = None,
        held_out: tuple = HELD_OUT) -> int:
    """Search, validate and write the outputs; returns the exit code (130/143 when
    interrupted by SIGINT/SIGTERM: no output written, the workers stopped).

    `problem` replaces the one the options describe (the options still give the ranges), and
    `held_out` ((amplitude deg, period s) pairs) the held-out references.
    """
    ranges, built = build_problem(args)
    problem = built if problem is None else problem
    check_block(args.doc, DOC_BLOCK)
    out = check_output_dir(args.out)
    print(f'dualpam tune: {len(ranges)} parameters, {len(problem.protocol)} references x '
          f'{problem.repeats} plants, {len(problem.stability)} stability references, '
          f'budget {args.evals} evaluations')
    return run_interruptible('dualpam tune', lambda: _search_and_write(args, problem, ranges,
                                                                       held_out, out))


def _search_and_write(args: argparse.Namespace, problem: TuneProblem, ranges, held_out: tuple,
                      out: Path) -> int:
    """The work of `run` once the input is checked."""
    with make_evaluator(problem, args.workers, args.ray) as evaluator:
        result = search(ranges, evaluator, evals=args.evals, popsize=args.popsize,
                        seed=args.seed)
    protocol = outputs.compare(problem, result.best, result.start)
    held = TuneProblem(problem.names, tuple(held_out), problem.cycles, problem.repeats,
                       problem.seed + 1000, {}, problem.plant_params)
    held_out = outputs.compare(held, result.best, result.start)
    description = (f'PID+AF on the twin, {problem.repeats} plant(s) per reference, seed '
                   f'{problem.seed} (held out: seed {held.seed}); tuned by CMA-ES, '
                   f'{len(ranges)} parameters.')
    tables = outputs.tables_markdown(result, protocol, held_out, description)
    with staged_outputs(out) as stage:
        (stage / 'tables.md').write_text('# dualpam tune: tuned (paper parameters)\n\n'
                                         + tables)
        yaml_path = outputs.write_params_yaml(
            stage / 'tuned.yaml', result.names, result.best,
            f'dualpam tune: mean protocol RMSE {result.best_cost:.4f} deg '
            f'(paper {result.start_cost:.4f} deg).\nLoad with --params-file or ros2 param '
            'load.')
        figure = outputs.write_convergence(stage, result)
    print(tables)
    print(f'params: {out / yaml_path.name}')
    print(f'figure: {out / figure.name}')
    write_doc_block(args.doc, DOC_BLOCK, tables)
    return 0
