"""A demonstration reference on the core and the simulated plant (paper Sec. IV).

The reference (the 60 s compound signal with irregular, frequent changes by default, or any
table of time_s, angle_deg given with --reference-csv) is played three times in a row and only
the middle play is scored: the adaptive law depends on recent history. Errors e = theta_d -
theta in deg, Var in deg^2. Writes to --out: demo_metrics.csv (one row per run, columns
reference, method, repeat, mae_deg, rmse_deg, e_max_deg, e_min_deg, var_deg2); demo_table.md
(means over repeats per method); demo.png (reference against actual with the min-max band over
repeats, the error and K_P(k)/K_P(0), one column per method, the scored play shaded). With
--doc PAGE the table also goes into the generated block ``demo-table`` of that Markdown page.

Input is checked before anything runs or is written: a --reference-csv must be a readable
table (`dualpam_control.core.references.TableReference.from_csv`) whose angles lie within the
rig's angle range (`dualpam_control.core.reference_config.check_angle_reference`) and whose
play lasts `MIN_PLAY_S` .. `MAX_PLAY_S`; --repeats is 1 .. `MAX_REPEATS`, and the whole batch
records at most `MAX_RUN_SAMPLES` samples.  Anything else is one line naming the file or option
(exit code 2).  The three files are written all or nothing
(`dualpam_control.evaluation.output_files`); SIGINT or SIGTERM leaves none and exits with 130
(143).
"""
import argparse
import csv
import os
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from dualpam_control.core import references
from dualpam_control.core.compensator import Method
from dualpam_control.core.reference_config import check_angle_reference
from dualpam_control.evaluation.band_plots import band_figure
from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_control.evaluation.scoring import RunScore, score_record
from dualpam_drivers import rig
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.experiments import report
from dualpam_sim.experiments.closed_loop import Job, simulate_jobs
from dualpam_sim.experiments.paper_figures import METRICS
from dualpam_sim.physics.params_file import add_plant_params_option, plant_params_from_args
from dualpam_sim.tools.arguments import seed
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['DEMO_COLUMNS', 'METHOD_CHOICES', 'PLAYS', 'DOC_BLOCK', 'MIN_PLAY_S', 'MAX_PLAY_S',
           'MAX_REPEATS', 'MAX_RUN_SAMPLES', 'load_reference', 'check_batch', 'demo_jobs',
           'write_demo_csv', 'demo_table', 'demo_figure', 'add_arguments', 'run']

#: Columns of demo_metrics.csv.
DEMO_COLUMNS = ('reference', 'method', 'repeat') + METRICS
#: --method choices.
METHOD_CHOICES = {'pid': (Method.PID,), 'pid_ff': (Method.PID_FF,), 'pid_af': (Method.PID_AF,),
                  'all': (Method.PID, Method.PID_FF, Method.PID_AF)}
#: Plays of the reference per run; the middle one is scored.
PLAYS = 3
#: Generated block of the manual that ``--doc`` rewrites.
DOC_BLOCK = 'demo-table'
#: Shortest and longest play of a --reference-csv, s: at least 500 samples at 500 Hz (the
#: paper's fastest reference has a 2 s period); at most 10 min (three plays simulate 30 min,
#: several minutes of CPU per method and repeat batch).
MIN_PLAY_S = 1.0
MAX_PLAY_S = 600.0
#: Most repeats per method.
MAX_REPEATS = 100
#: Most samples of the whole batch, runs x samples per run (about 80 bytes each: 1.6 GB).
MAX_RUN_SAMPLES = 20_000_000


def load_reference(csv_path: Optional[os.PathLike] = None) -> object:
    """The compound signal, or the (time, angle) table in `csv_path`.

    Raises
    ------
    ValueError
        One line starting with `csv_path`: an unreadable or malformed table, angles outside
        the rig's range, or a play shorter than `MIN_PLAY_S` or longer than `MAX_PLAY_S`.
    """
    if csv_path is None:
        return references.Compound()
    table = references.TableReference.from_csv(csv_path)
    source = os.fspath(csv_path)
    check_angle_reference(table, source, max_duration_s=MAX_PLAY_S)
    if table.duration_s < MIN_PLAY_S:
        raise ValueError(f'{source}: the reference lasts {table.duration_s:g} s, shorter than '
                         f'a demonstration play may be ({MIN_PLAY_S:g} s)')
    return table


def check_batch(reference: object, n_methods: int, repeats: int) -> None:
    """CommandError unless ``n_methods x repeats`` runs of three plays of `reference` stay
    within `MAX_REPEATS` and `MAX_RUN_SAMPLES`."""
    if not 1 <= repeats <= MAX_REPEATS:
        raise CommandError(f'--repeats must be within 1 .. {MAX_REPEATS}, got {repeats}')
    samples = (round(PLAYS * reference.duration_s / rig.SAMPLE_PERIOD_S) + 1) * n_methods * repeats
    if samples > MAX_RUN_SAMPLES:
        raise CommandError(f'{n_methods} method(s) x --repeats {repeats} x {PLAYS} plays of '
                           f'{reference.duration_s:g} s record {samples:.3g} samples, more than '
                           f'{MAX_RUN_SAMPLES:.3g}: use fewer repeats, one method or a shorter '
                           'reference')


def demo_jobs(reference: object, methods: Sequence[Method], repeats: int) -> list[Job]:
    """Jobs of the demonstration: `reference` played three times in a row (one play is the
    reference's period, so its scoring window is the middle play, see
    `dualpam_control.evaluation.scoring`), each method, `repeats` times."""
    played = references.repeated(reference, PLAYS)
    return [Job(played, m, r) for m in methods for r in range(repeats)]


def write_demo_csv(path: os.PathLike, name: str, scores: Sequence[RunScore]) -> None:
    """One row per scored run with `DEMO_COLUMNS`."""
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(DEMO_COLUMNS)
        for s in scores:
            m = s.metrics.as_dict()
            writer.writerow([name, s.record.method_label, s.record.repeat]
                            + [f'{m[k]:.6g}' for k in METRICS])


def demo_table(name: str, scores: Sequence[RunScore]) -> str:
    """Markdown table: mean of each metric over repeats, one row per method."""
    by_method = {}
    for s in scores:
        by_method.setdefault(s.record.method_label, []).append(s.metrics.as_dict())
    heads = ('MAE', 'RMSE', 'e_max', 'e_min', 'Var')
    lines = [f'### Demonstration: {name}, played three times, the middle play scored', '',
             '| method | repeats | ' + ' | '.join(heads) + ' |', '|---' * (len(heads) + 2) + '|']
    for label in report.PLOT_ORDER:
        rows = by_method.get(label)
        if rows:
            cells = [f'{np.mean([r[k] for r in rows]):.2f}' for k in METRICS]
            lines.append(f'| {label} | {len(rows)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def demo_figure(path: os.PathLike, name: str, scores: Sequence[RunScore], step: int = 2) -> Path:
    """The demonstration's figure (see module docstring)."""
    records = [s.record for s in scores]
    t_s = max(records, key=lambda r: r.t_s.size).t_s[::step]
    return band_figure(path, f'{name}, played three times (middle play scored)',
                       report.by_method(records), t_s, scores[0].window)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam experiment demo``."""
    parser.add_argument('--out', required=True, type=Path, help='output directory (created)')
    parser.add_argument('--reference-csv', type=Path, default=None,
                        help='(time s, angle deg) table to play instead of the compound signal')
    parser.add_argument('--method', choices=sorted(METHOD_CHOICES), default='all',
                        help='compensation method(s) to run')
    parser.add_argument('--repeats', type=int, default=5, help='repeats per method')
    parser.add_argument('--seed', type=seed, default=0,
                        help='batch seed (plant variation and sensor noise of each repeat)')
    add_plant_params_option(parser)
    add_doc_option(parser, DOC_BLOCK)


def run(args: argparse.Namespace) -> int:
    """Run the demonstration and write its outputs; returns the exit code (0, or 130/143 when
    interrupted by SIGINT/SIGTERM); raises CommandError for bad input, before any work."""
    check_block(args.doc, DOC_BLOCK)
    plant_params = plant_params_from_args(args)
    out = check_output_dir(args.out)
    try:
        reference = load_reference(args.reference_csv)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    methods = METHOD_CHOICES[args.method]
    check_batch(reference, len(methods), args.repeats)
    name = 'compound signal' if args.reference_csv is None else Path(args.reference_csv).name
    files = ('demo_metrics.csv', 'demo_table.md', 'demo.png')

    def work() -> int:
        records = simulate_jobs(demo_jobs(reference, methods, args.repeats), args.seed,
                                plant_params)
        scores = [score_record(r) for r in records]
        table = demo_table(name, scores)
        with staged_outputs(out) as stage:
            write_demo_csv(stage / files[0], name, scores)
            (stage / files[1]).write_text(table)
            demo_figure(stage / files[2], name, scores)
        print(table)
        for f in files:
            print(f'wrote {out / f}')
        write_doc_block(args.doc, DOC_BLOCK, table)
        return 0

    return run_interruptible('dualpam experiment demo', work)
