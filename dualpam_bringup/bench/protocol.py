"""Benchmark: the paper's whole protocol on the core (135 runs, about 6,500 s simulated).

Runs the 9 references x 3 methods x --repeats of paper Sec. IV in one vectorised batch (every
run stepped to the longest one's length, shorter runs masked) and prints the wall time, the
real-time factor (simulated seconds of all runs per wall second) and the process's peak
resident memory (``resource.getrusage(RUSAGE_SELF).ru_maxrss``). Goal: <= 30 s and < 2 GiB on
a 2-core machine.  ``--doc PAGE`` also writes the results table into the page's generated
block ``bench-protocol``.

--grouped also times the alternative of one batch per run duration, and --profile prints the
functions that take the most time (cProfile, own time).
"""
import argparse
import cProfile
import io
import os
import pstats
import resource
import sys
import time
from collections.abc import Sequence

import numpy as np

from dualpam_bringup.bench.tables import markdown_table, measured_line
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_drivers.errors import CommandError
from dualpam_sim.experiments.closed_loop import Job, simulate_jobs
from dualpam_sim.experiments.paper import CYCLES, METHODS, REFERENCES, metrics_rows, protocol_jobs
from dualpam_sim.tools.arguments import seed
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['GOAL_WALL_S', 'GOAL_PEAK_MIB', 'add_arguments', 'peak_rss_mib', 'results_markdown',
           'run', 'simulated_seconds', 'time_batch', 'time_grouped']

#: Goals on a 2-core machine: wall time of the whole protocol, s, and peak memory, MiB.
GOAL_WALL_S = 30.0
GOAL_PEAK_MIB = 2048.0
#: The generated block of a doc page that ``--doc`` rewrites.
DOC_BLOCK = 'bench-protocol'


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far, MiB."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == 'darwin' else rss / 1024.0


def simulated_seconds(jobs: Sequence[Job]) -> float:
    """Simulated time summed over runs, s."""
    return float(sum(j.duration_s for j in jobs))


def time_batch(jobs: Sequence[Job], seed: int) -> tuple[float, tuple[RunRecord, ...]]:
    """Wall time of one batch over `jobs`, s; returns (seconds, one record per job)."""
    t0 = time.perf_counter()
    result = simulate_jobs(jobs, seed)
    return time.perf_counter() - t0, result


def time_grouped(jobs: Sequence[Job], seed: int) -> float:
    """Wall time of one batch per distinct duration, s."""
    by_duration = {}
    for job in jobs:
        by_duration.setdefault(job.duration_s, []).append(job)
    t0 = time.perf_counter()
    for group in by_duration.values():
        simulate_jobs(group, seed)
    return time.perf_counter() - t0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam bench protocol``."""
    parser.add_argument('--repeats', type=int, default=5, help='repeats per reference and method')
    parser.add_argument('--cycles', type=int, default=CYCLES,
                        help="periods played per run (the paper's 7; the first and last are "
                             'not scored, so at least 3)')
    parser.add_argument('--seed', type=seed, default=0, help='batch seed')
    parser.add_argument('--grouped', action='store_true',
                        help='also time one batch per run duration instead of one masked batch')
    parser.add_argument('--profile', action='store_true',
                        help='profile the batch and print the top functions by own time')
    add_doc_option(parser, DOC_BLOCK)


def _mean_mae(records: Sequence[RunRecord]) -> dict[str, float]:
    """Mean MAE over all runs of each method (central periods), deg."""
    by_method = {}
    for row in metrics_rows(records):
        by_method.setdefault(row['method'], []).append(row['mae_deg'])
    return {k: float(np.mean(v)) for k, v in by_method.items()}


def results_markdown(figures: dict, command: str, load_before: float) -> str:
    """The results table of one run of the benchmark, in Markdown.

    Parameters
    ----------
    figures : dict
        ``runs``, ``repeats``, ``cycles``, ``simulated_s``, ``steps``, ``wall_s``,
        ``peak_mib``, ``mean_mae_deg`` (method -> deg), optionally ``grouped_s`` and
        ``profiled``, as `run` collects them.
    command : str
        The command line that measured.
    load_before : float
        1-minute load average before the run.
    """
    f = figures
    wall = f['wall_s']
    rows = [
        ('runs', f"{f['runs']} ({len(REFERENCES)} references x {len(METHODS)} methods x "
                 f"{f['repeats']} repeats, {f['cycles']} periods each), "
                 f"{f['simulated_s']:,.0f} s simulated"),
        ('wall time', f'{wall:.2f} s (goal <= {GOAL_WALL_S:g} s for the whole protocol)'
         + (', under cProfile' if f.get('profiled') else '')),
        ('real-time factor', f"{f['simulated_s'] / wall:,.0f} x (simulated s of all runs per "
                             'wall s)'),
        ('per sample', f"{wall / f['steps'] * 1e6:,.0f} us for all {f['runs']} runs"),
        ('peak memory', f"{f['peak_mib']:,.0f} MiB (ru_maxrss; goal < {GOAL_PEAK_MIB:g} MiB)"),
        ('mean MAE over all runs', ', '.join(f'{k} {v:.2f} deg'
                                             for k, v in f['mean_mae_deg'].items())),
    ]
    if 'grouped_s' in f:
        rows.append(('one batch per run duration', f"{f['grouped_s']:.2f} s wall "
                                                   f"({f['grouped_s'] / wall:.2f} x the masked "
                                                   'batch)'))
    return measured_line(command, load_before) + '\n\n' + markdown_table(
        ('measurement', 'result'), rows)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print its figures; returns the exit code."""
    if args.repeats < 1:
        raise CommandError(f'--repeats must be >= 1, got {args.repeats}')
    if args.cycles < 3:
        raise CommandError(f'--cycles must be >= 3 (first and last are not scored), got '
                           f'{args.cycles}')
    check_block(args.doc, DOC_BLOCK)
    load_before = os.getloadavg()[0]
    jobs = protocol_jobs(args.repeats, cycles=args.cycles)
    sim_s = simulated_seconds(jobs)
    prof = cProfile.Profile() if args.profile else None
    if prof is not None:
        prof.enable()
    wall, records = time_batch(jobs, args.seed)
    if prof is not None:
        prof.disable()
    steps = max(r.t_s.size for r in records)
    figures = {'runs': len(jobs), 'repeats': args.repeats, 'cycles': args.cycles,
               'simulated_s': sim_s, 'steps': steps, 'wall_s': wall, 'peak_mib': peak_rss_mib(),
               'mean_mae_deg': _mean_mae(records), 'profiled': prof is not None}
    print(f'protocol: {len(jobs)} runs, {sim_s:.0f} s simulated, one batch of {steps} samples '
          f'x {len(jobs)} runs')
    print(f'wall time:        {wall:.2f} s' + ('  (under cProfile)' if prof else ''))
    print(f'real-time factor: {sim_s / wall:.0f} x  (simulated s of all runs per wall s)')
    print(f'per sample:       {wall / steps * 1e6:.0f} us for all {len(jobs)} runs')
    print(f"peak memory:      {figures['peak_mib']:.0f} MiB (ru_maxrss)")
    print('mean MAE over all runs: ' + ', '.join(
        f'{k} {v:.2f} deg' for k, v in figures['mean_mae_deg'].items()))
    if args.grouped:
        del records
        figures['grouped_s'] = grouped = time_grouped(jobs, args.seed)
        print(f'grouped by duration: {grouped:.2f} s wall ({grouped / wall:.2f} x the masked '
              'batch)')
    if prof is not None:
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats('tottime').print_stats(20)
        print(buf.getvalue())
    if args.doc:
        command = f'dualpam bench protocol --repeats {args.repeats} --cycles {args.cycles}'
        write_doc_block(args.doc, DOC_BLOCK, results_markdown(figures, command, load_before))
    return 0
