"""The paper's protocol on the core and the simulated plant (paper Sec. IV).

Nine sinusoids centred at 30 deg (amplitude 20 deg at periods 10, 8, 6, 4, 2 s; period 8 s at
amplitudes 10, 15, 25, 30 deg), each played for 7 periods from rest with PID, PID+FF and
PID+AF, 5 repeats each: 135 runs, about 6,500 s simulated at 500 Hz, in one vectorised batch.
Only the central 5 periods are scored; errors e = theta_d - theta in deg, Var in deg^2.
Writes to --out: metrics.csv (one row per run, columns amplitude_deg, period_s, method,
repeat, mae_deg, rmse_deg, e_max_deg, e_min_deg, var_deg2); tables.md (frequency and amplitude
sweeps in the paper's layout "PID+AF (PID, PID+FF)", means over repeats, the paper's PID
and PID+FF figures beside, our PID and PID+FF against the paper's, and each sweep's RMSE
and e_min's magnitude against the reference's peak speed, the paper's and ours);
fig_A<amplitude>_T<period>.png (per reference and method: reference against actual with the
min-max band over repeats, the error, and K_P(k)/K_P(0)). With --doc PAGE the tables also go
into the generated block ``paper-tables`` of that Markdown page.
"""
import argparse
import time
from pathlib import Path
from typing import Iterable, Mapping, Optional, Sequence

from dualpam_control.core.compensator import Method
from dualpam_control.core.references import Sinusoid
from dualpam_control.evaluation.band_plots import band_figure
from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_control.evaluation.scoring import score_record, scoring_window
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.experiments import report
from dualpam_sim.experiments.closed_loop import ControllerSettings, Job, simulate_jobs
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import add_plant_params_option, plant_params_from_args
from dualpam_sim.tools.arguments import seed
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['CENTRE_DEG', 'CYCLES', 'FREQUENCY_SWEEP', 'AMPLITUDE_SWEEP', 'REFERENCES', 'METHODS',
           'DOC_BLOCK', 'protocol_reference', 'protocol_jobs', 'run_protocol', 'metrics_rows',
           'tables_body', 'tables_markdown', 'write_figures', 'add_arguments', 'run']

#: Centre of every protocol reference, deg.
CENTRE_DEG = 30.0
#: Periods played per run (the central CYCLES - 2 are scored).
CYCLES = 7
#: Frequency sweep: (amplitude deg, period s), paper Table III.
FREQUENCY_SWEEP = ((20.0, 10.0), (20.0, 8.0), (20.0, 6.0), (20.0, 4.0), (20.0, 2.0))
#: Amplitude sweep: (amplitude deg, period s), paper Table IV (20 deg, 8 s is shared).
AMPLITUDE_SWEEP = ((10.0, 8.0), (15.0, 8.0), (20.0, 8.0), (25.0, 8.0), (30.0, 8.0))
#: The nine distinct references of the protocol.
REFERENCES = FREQUENCY_SWEEP + tuple(r for r in AMPLITUDE_SWEEP if r not in FREQUENCY_SWEEP)
#: Methods in the order runs are listed.
METHODS = (Method.PID, Method.PID_FF, Method.PID_AF)
#: Generated block of the manual that ``--doc`` rewrites.
DOC_BLOCK = 'paper-tables'


def protocol_reference(amplitude_deg: float, period_s: float, cycles: int = CYCLES) -> Sinusoid:
    """One protocol sinusoid: centre 30 deg, amplitude in deg, period in s, `cycles` periods."""
    return Sinusoid(center_deg=CENTRE_DEG, amplitude_deg=amplitude_deg, period_s=period_s,
                    cycles=cycles)


def protocol_jobs(repeats: int = 5, references: Sequence[tuple[float, float]] = REFERENCES,
                  methods: Sequence[Method] = METHODS, cycles: int = CYCLES) -> list[Job]:
    """The protocol's runs as `Job`s: every reference x method x repeat."""
    return [Job(protocol_reference(a, p, cycles), m, r)
            for a, p in references for m in methods for r in range(int(repeats))]


def run_protocol(repeats: int = 5, seed: int = 0, plant_params: Optional[PlantParams] = None,
                 settings: Optional[ControllerSettings] = None,
                 references: Sequence[tuple[float, float]] = REFERENCES,
                 methods: Sequence[Method] = METHODS,
                 cycles: int = CYCLES) -> tuple[RunRecord, ...]:
    """Run the protocol in one batch; returns one `RunRecord` per run, in job order."""
    return simulate_jobs(protocol_jobs(repeats, references, methods, cycles), seed,
                         plant_params, settings)


def metrics_rows(records: Iterable[RunRecord]) -> list[dict]:
    """Per-run metrics rows (dicts with `report.METRICS_COLUMNS`), each over its central periods."""
    return [report.metrics_row(score_record(r)) for r in records]


def tables_body(rows: Iterable[Mapping]) -> str:
    """The paper-layout tables (frequency and amplitude sweeps) and the PID comparison, with
    a line that says what the cells are (the body of the ``paper-tables`` block)."""
    means = report.mean_metrics(rows)
    n = min((v['n'] for v in means.values()), default=0)
    intro = (f'Mean of {n} repeats per cell; each run plays 7 periods and the central 5 are '
             'scored. Cells: **PID+AF (PID, PID+FF)**, errors e = theta_d - theta in deg, '
             'Var in deg^2. "paper PID", "paper PID+FF" and "paper PID+AF" are the real actuator '
             'under each method (Shen et al., IEEE RA-L 2023, Tables III and IV; PID+AF on the '
             "8 s rows only: the twin's PID+AF on the other rows is a prediction).")
    body = [report.sweep_table(means, FREQUENCY_SWEEP,
                               'Frequency sweep (amplitude 20 deg; paper Table III)'),
            report.sweep_table(means, AMPLITUDE_SWEEP,
                               'Amplitude sweep (period 8 s; paper Table IV)'),
            report.calibration_table(means, REFERENCES, 'PID'),
            report.calibration_table(means, REFERENCES, 'PID+FF'),
            report.calibration_table(means, REFERENCES, 'PID+AF'),
            report.speed_table(means, (('amplitude, 8 s', AMPLITUDE_SWEEP),
                                       ('period, 20 deg', FREQUENCY_SWEEP)))]
    return intro + '\n\n' + '\n'.join(body)


def tables_markdown(rows: Iterable[Mapping]) -> str:
    """``tables.md``: a title over `tables_body`."""
    return "# The paper's protocol on the simulated plant\n\n" + tables_body(rows)


def write_figures(records: Iterable[RunRecord], out_dir: Path, step: int = 2) -> list[Path]:
    """One PNG per reference in `out_dir`; returns their paths. `step` thins samples for drawing."""
    by_ref = {}
    for record in records:
        key = (record.reference.params['amplitude_deg'], record.reference.period_s)
        by_ref.setdefault(key, []).append(record)
    paths = []
    for (amp, per), group in by_ref.items():
        t_s = max(group, key=lambda r: r.t_s.size).t_s[::step]
        window = scoring_window(group[0].reference, window_s=group[0].window_s)
        paths.append(band_figure(
            Path(out_dir) / f'fig_A{amp:g}_T{per:g}.png',
            f'sinusoid {amp:g} deg, {per:g} s (centre {CENTRE_DEG:g} deg)',
            report.by_method(group), t_s, window))
    return paths


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam experiment paper``."""
    parser.add_argument('--out', required=True, type=Path, help='output directory (created)')
    parser.add_argument('--repeats', type=int, default=5, help='repeats per reference and method')
    parser.add_argument('--seed', type=seed, default=0,
                        help='batch seed (plant variation and sensor noise of each repeat)')
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    add_plant_params_option(parser)
    add_doc_option(parser, DOC_BLOCK)


def run(args: argparse.Namespace) -> int:
    """Run the protocol, write metrics.csv, tables.md and figures; returns the exit code."""
    if args.repeats < 1:
        raise CommandError('--repeats must be >= 1')
    check_block(args.doc, DOC_BLOCK)
    params = plant_params_from_args(args)
    out = check_output_dir(args.out)

    def work() -> int:
        t0 = time.perf_counter()
        records = run_protocol(args.repeats, args.seed, params)
        wall = time.perf_counter() - t0
        rows = metrics_rows(records)
        tables = tables_markdown(rows)
        with staged_outputs(out) as stage:
            report.write_metrics_csv(stage / 'metrics.csv', rows)
            (stage / 'tables.md').write_text(tables)
            figures = [] if args.no_figures else write_figures(records, stage)
        simulated = float(sum(r.t_s[-1] for r in records))
        print(tables)
        print(f'{len(records)} runs, {simulated:.0f} s simulated in {wall:.1f} s wall')
        print(f'metrics: {out / "metrics.csv"}')
        print(f'tables:  {out / "tables.md"}')
        if figures:
            print(f'figures: {len(figures)} PNG in {out} (fig_A<amplitude>_T<period>.png)')
        write_doc_block(args.doc, DOC_BLOCK, tables_body(rows))
        return 0

    return run_interruptible('dualpam experiment paper', work)
