"""The outer gain's limit on the twin: PID with a fixed K_P(0) = k x 0.08 kPa/deg.

The paper found its gains by trial and error and warns that "an excessive gain increase might
instigate instability during large-scale reference changes" (Sec. III); this sweep shows the
twin's gain limit. For every factor k (default 0.5, 1, 1.5, 2, 3, 4, 6) it plays the protocol's
20 deg sinusoids at 2 s and 8 s (7 periods, the central 5 scored, paper Sec. IV) under PID
with K_P(0) = k times the paper's, then holds the reference's last value for `HOLD_S` more.

Ringing is detected after the reference stops: a stable loop settles within the braid
friction, a loop past its limit keeps oscillating. A run **rings** when the angle's standard
deviation over the last `HOLD_WINDOW_S` of the hold exceeds `RING_THRESHOLD_DEG` (0.3 deg, six
times the sensor noise). The table also gives the error's RMS above `HF_CUTOFF_HZ` (3 Hz, far
above the references' 0.5 Hz and 0.125 Hz and their first harmonics) inside the scored window.

Writes to --out: ``gain_sweep.csv`` (one row per reference, factor and repeat; `CSV_COLUMNS`)
and ``gain_sweep.png`` (RMSE against k for both references, ringing runs marked). With
--doc PAGE the table also goes into the generated block ``gain-sweep`` of that page.
"""
import argparse
import csv
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from dualpam_control.core.compensator import Method
from dualpam_control.core.outer_loop import OuterGains
from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_control.evaluation.scoring import score_record
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.experiments.closed_loop import ControllerSettings, Job, simulate_jobs
from dualpam_sim.experiments.paper import CYCLES, protocol_reference
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import add_plant_params_option, plant_params_from_args
from dualpam_sim.tools.arguments import seed
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['FACTORS', 'REFERENCES', 'HOLD_S', 'HOLD_WINDOW_S', 'RING_THRESHOLD_DEG',
           'HF_CUTOFF_HZ', 'CSV_COLUMNS', 'DOC_BLOCK', 'SweepRow', 'hold_std_deg', 'sweep_rows',
           'mean_by_factor', 'run_sweep',
           'write_csv', 'table_markdown', 'write_figure', 'add_arguments', 'run']

#: Factors k on the paper's K_P(0) (0.08 kPa/deg).
FACTORS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
#: (amplitude deg, period s) of the swept references.
REFERENCES = ((20.0, 2.0), (20.0, 8.0))
#: Time the reference's last value is held after its end, s.
HOLD_S = 2.0
#: Final part of the hold over which a sustained oscillation is measured, s.
HOLD_WINDOW_S = 1.0
#: Angle standard deviation over the end of the hold above which a run rings, deg.
RING_THRESHOLD_DEG = 0.3
#: Cut-off of the error's high-frequency RMS, Hz.
HF_CUTOFF_HZ = 3.0
#: Columns of ``gain_sweep.csv``.
CSV_COLUMNS = ('amplitude_deg', 'period_s', 'factor', 'kp0_kpa_per_deg', 'repeat', 'mae_deg',
               'rmse_deg', 'e_max_deg', 'e_min_deg', 'hf_rms_deg', 'hold_std_deg', 'rings')
#: Generated block of the manual that ``--doc`` rewrites.
DOC_BLOCK = 'gain-sweep'


@dataclass(frozen=True)
class SweepRow:
    """One run of the sweep: reference, factor, repeat and what was measured (deg)."""

    amplitude_deg: float
    period_s: float
    factor: float
    kp0_kpa_per_deg: float
    repeat: int
    mae_deg: float
    rmse_deg: float
    e_max_deg: float
    e_min_deg: float
    #: RMS of the error above `HF_CUTOFF_HZ` in the scored window, deg.
    hf_rms_deg: float
    #: Standard deviation of the angle over the last `HOLD_WINDOW_S` of the hold, deg.
    hold_std_deg: float

    @property
    def rings(self) -> bool:
        """True when the loop keeps oscillating after the reference stops."""
        return self.hold_std_deg > RING_THRESHOLD_DEG


def hold_std_deg(record: RunRecord) -> float:
    """The ringing measure: the angle's standard deviation over the last `HOLD_WINDOW_S` of the
    run (the end of its hold), deg; the loop rings when it exceeds `RING_THRESHOLD_DEG`."""
    t = record.t_s
    period = float(np.median(np.diff(t)))
    return float(np.std(record.theta_deg[t >= t[-1] - HOLD_WINDOW_S + 0.5 * period]))


def _hf_rms(error_deg: np.ndarray, sample_period_s: float) -> float:
    """RMS of the part of `error_deg` above `HF_CUTOFF_HZ` (Parseval on the real FFT), deg."""
    e = error_deg - error_deg.mean()
    spectrum = np.fft.rfft(e)
    freq = np.fft.rfftfreq(e.size, sample_period_s)
    power = np.abs(spectrum[freq > HF_CUTOFF_HZ]) ** 2
    if e.size % 2 == 0 and freq[-1] > HF_CUTOFF_HZ:
        power[-1] /= 2.0                      # the Nyquist bin appears once, not twice
    return float(math.sqrt(2.0 * power.sum()) / e.size)


def sweep_rows(records: Sequence[RunRecord],
               base_kp0_kpa_per_deg: float = OuterGains().kp0_kpa_per_deg) -> list[SweepRow]:
    """Measure each run of `run_sweep`; k = its K_P(0) over `base_kp0_kpa_per_deg` (kPa/deg)."""
    rows = []
    for record in records:
        scored = score_record(record)
        period = float(np.median(np.diff(record.t_s)))
        error = record.theta_d_deg - record.theta_deg
        m = scored.metrics
        rows.append(SweepRow(
            amplitude_deg=float(record.reference.params['amplitude_deg']),
            period_s=float(record.reference.period_s),
            factor=round(float(record.kp0_kpa_per_deg) / base_kp0_kpa_per_deg, 9),
            kp0_kpa_per_deg=float(record.kp0_kpa_per_deg), repeat=int(record.repeat),
            mae_deg=m.mae_deg, rmse_deg=m.rmse_deg, e_max_deg=m.e_max_deg, e_min_deg=m.e_min_deg,
            hf_rms_deg=_hf_rms(error[scored.mask], period),
            hold_std_deg=hold_std_deg(record)))
    return rows


def run_sweep(factors: Sequence[float] = FACTORS, repeats: int = 1, seed: int = 0,
              plant_params: Optional[PlantParams] = None,
              settings: Optional[ControllerSettings] = None,
              cycles: int = CYCLES) -> tuple[RunRecord, ...]:
    """Run the sweep: one batch per reference (factors x repeats); records in that order."""
    cfg = ControllerSettings() if settings is None else settings
    records = []
    for amplitude, period in REFERENCES:
        reference = protocol_reference(amplitude, period, cycles)
        jobs = [Job(reference, Method.PID, r, duration_s=reference.duration_s + HOLD_S,
                    outer=replace(cfg.outer, kp0_kpa_per_deg=k * cfg.outer.kp0_kpa_per_deg))
                for k in factors for r in range(int(repeats))]
        records.extend(simulate_jobs(jobs, seed, plant_params, cfg))
    return tuple(records)


def write_csv(path: Path, rows: Sequence[SweepRow]) -> None:
    """Write `CSV_COLUMNS`, one row per run."""
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(CSV_COLUMNS)
        for r in rows:
            writer.writerow([f'{r.amplitude_deg:g}', f'{r.period_s:g}', f'{r.factor:g}',
                             f'{r.kp0_kpa_per_deg:.6g}', r.repeat]
                            + [f'{v:.6g}' for v in (r.mae_deg, r.rmse_deg, r.e_max_deg,
                                                    r.e_min_deg, r.hf_rms_deg, r.hold_std_deg)]
                            + [int(r.rings)])


def mean_by_factor(rows: Sequence[SweepRow]) -> dict:
    """{(period s, factor): (mean RMSE, mean hf RMS, mean hold std (deg), rings in any repeat)}
    over the repeats of `rows`."""
    groups = {}
    for r in rows:
        groups.setdefault((r.period_s, r.factor), []).append(r)
    return {key: (float(np.mean([r.rmse_deg for r in g])),
                  float(np.mean([r.hf_rms_deg for r in g])),
                  float(np.mean([r.hold_std_deg for r in g])), any(r.rings for r in g))
            for key, g in groups.items()}


def table_markdown(rows: Sequence[SweepRow]) -> str:
    """Markdown table: one row per factor, RMSE (hf RMS, hold std) per reference, ringing marked."""
    means = mean_by_factor(rows)
    factors = sorted({r.factor for r in rows})
    periods = [p for _, p in REFERENCES]
    n = min(len([r for r in rows if (r.period_s, r.factor) == key]) for key in means)
    lines = [f'Mean of {n} repeat(s). Cells: RMSE in the scored window (error RMS above '
             f'{HF_CUTOFF_HZ:g} Hz; angle std over the last {HOLD_WINDOW_S:g} s of a {HOLD_S:g} s '
             f'hold), deg; **rings** when that std exceeds {RING_THRESHOLD_DEG:g} deg.', '',
             '| k | K_P(0), kPa/deg | ' + ' | '.join(f'20 deg, {p:g} s' for p in periods) + ' |',
             '|---' * (2 + len(periods)) + '|']
    for k in factors:
        cells = []
        for p in periods:
            rmse, hf, hold, rings = means[(p, k)]
            cells.append(f'{rmse:.2f} ({hf:.2f}; {hold:.2f})' + (' **rings**' if rings else ''))
        kp0 = next(r.kp0_kpa_per_deg for r in rows if r.factor == k)
        lines.append(f'| {k:g} | {kp0:.3g} | ' + ' | '.join(cells) + ' |')
    best = {p: min(factors, key=lambda k: means[(p, k)][0]) for p in periods}
    lines.append('')
    lines.append('Lowest RMSE at ' + ', '.join(f'k = {best[p]:g} ({p:g} s)' for p in periods)
                 + '.')
    return '\n'.join(lines) + '\n'


def write_figure(path: Path, rows: Sequence[SweepRow]) -> Path:
    """RMSE against k for both references (log scale), ringing runs marked; returns the path."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    means = mean_by_factor(rows)
    factors = sorted({r.factor for r in rows})
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for _, p in REFERENCES:
        rmse = [means[(p, k)][0] for k in factors]
        ax.plot(factors, rmse, 'o-', label=f'20 deg, {p:g} s')
        ring = [(k, v) for k, v in zip(factors, rmse) if means[(p, k)][3]]
        if ring:
            ax.plot(*zip(*ring), 'x', color='red', markersize=10, mew=2)
    ax.plot([], [], 'x', color='red', label='rings after the reference stops')
    ax.set_xlabel('k (K_P(0) = k x 0.08 kPa/deg, PID)')
    ax.set_ylabel('RMSE, deg')
    ax.set_yscale('log')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    ax.set_title('Outer gain limit of the twin')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam experiment gain-sweep``."""
    parser.add_argument('--out', required=True, type=Path, help='output directory (created)')
    parser.add_argument('--factors', type=float, nargs='+', default=list(FACTORS),
                        help='factors k on the paper K_P(0) = 0.08 kPa/deg')
    parser.add_argument('--repeats', type=int, default=1, help='repeats per reference and factor')
    parser.add_argument('--seed', type=seed, default=0,
                        help='batch seed (plant variation and sensor noise of each repeat)')
    add_plant_params_option(parser)
    add_doc_option(parser, DOC_BLOCK)


def run(args: argparse.Namespace) -> int:
    """Run the sweep, write the CSV and the figure; returns the exit code."""
    if args.repeats < 1:
        raise CommandError('--repeats must be >= 1')
    if not args.factors or any(not (math.isfinite(k) and k > 0) for k in args.factors):
        raise CommandError(f'--factors must be finite and > 0, got {args.factors}')
    check_block(args.doc, DOC_BLOCK)
    params = plant_params_from_args(args)
    out = check_output_dir(args.out)

    def work() -> int:
        t0 = time.perf_counter()
        rows = sweep_rows(run_sweep(args.factors, args.repeats, args.seed, params))
        wall = time.perf_counter() - t0
        with staged_outputs(out) as stage:
            write_csv(stage / 'gain_sweep.csv', rows)
            write_figure(stage / 'gain_sweep.png', rows)
        table = table_markdown(rows)
        print(table)
        print(f'{len(rows)} runs in {wall:.1f} s wall')
        print(f'table:  {out / "gain_sweep.csv"}')
        print(f'figure: {out / "gain_sweep.png"}')
        write_doc_block(args.doc, DOC_BLOCK, table)
        return 0

    return run_interruptible('dualpam experiment gain-sweep', work)
