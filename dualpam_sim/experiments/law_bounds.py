"""The bounded adaptive law against the paper's, side by side on the twin (PID+AF).

Two modes of the same controller (paper Tables I-II), differing only in the bounds of the
adaptive law (`dualpam_control.core.gain_bounds`, beyond the paper):

- ``paper_exact``: the paper's law (Sec. III), no bounds;
- ``bounded``: the step guard, the leak on quiet references and the ceiling, at their defaults
  (or the values given on the command line).

(a) The nine protocol references (paper Sec. IV: 7 periods, the central 5 scored): MAE and RMSE
of both modes and their relative change; the defaults are meant to change no row by more than
`MAX_CHANGE_PERCENT`.  (b) The compound references of
`dualpam_control.core.compound_references` (ramps and holds, steps, a chirp, an irregular sum of
sines), each played three times (the paper's demonstration protocol, middle play scored) and then
held for `gain_sweep.HOLD_S`: the peak of K_P(k)/K_P(0) and its value at the end of the third
play, and whether the loop rings, by the gain sweep's criterion (the angle's standard deviation
over the last `gain_sweep.HOLD_WINDOW_S` of the hold above `gain_sweep.RING_THRESHOLD_DEG`).

Writes to --out: ``law_bounds_protocol.csv`` (`PROTOCOL_COLUMNS`, one row per run),
``law_bounds_compound.csv`` (`COMPOUND_COLUMNS`, one row per run) and ``law_bounds.png`` (per
compound reference: reference and angle, and K_P(k)/K_P(0), of both modes, repeat 0).  With
--doc PAGE the tables also go into the generated block ``law-bounds`` of that page.
"""
import argparse
import csv
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from dualpam_control.core.compensator import Method
from dualpam_control.core.compound_references import COMPOUND_REFERENCES, PLAYS, played
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_control.evaluation.output_files import check_output_dir, staged_outputs
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_control.evaluation.scoring import score_record
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_sim.experiments.closed_loop import ControllerSettings, Job, simulate_jobs
from dualpam_sim.experiments.gain_sweep import (
    HOLD_S,
    HOLD_WINDOW_S,
    RING_THRESHOLD_DEG,
    hold_std_deg,
)
from dualpam_sim.experiments.paper import CYCLES, REFERENCES, protocol_reference
from dualpam_sim.physics.params import PlantParams
from dualpam_sim.physics.params_file import add_plant_params_option, plant_params_from_args
from dualpam_sim.tools.arguments import seed
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['MODES', 'MAX_CHANGE_PERCENT', 'DOC_BLOCK', 'PROTOCOL_COLUMNS', 'COMPOUND_COLUMNS',
           'ProtocolRow', 'CompoundRow', 'mode_settings', 'run_modes', 'protocol_rows',
           'compound_rows', 'largest_change_percent', 'write_csv', 'table_markdown',
           'write_figure', 'add_arguments', 'run']

#: The two modes, in table order.
MODES = ('paper_exact', 'bounded')
#: Largest change of a protocol row's MAE or RMSE the bounds' defaults may make, %.
MAX_CHANGE_PERCENT = 2.0
#: Generated block of the manual that ``--doc`` rewrites.
DOC_BLOCK = 'law-bounds'
#: Columns of ``law_bounds_protocol.csv``.
PROTOCOL_COLUMNS = ('mode', 'amplitude_deg', 'period_s', 'repeat', 'mae_deg', 'rmse_deg',
                    'kp_peak_ratio')
#: Columns of ``law_bounds_compound.csv``.
COMPOUND_COLUMNS = ('mode', 'reference', 'repeat', 'kp_peak_ratio', 'kp_final_ratio',
                    'rmse_deg', 'hold_std_deg', 'rings')


@dataclass(frozen=True)
class ProtocolRow:
    """One protocol run: mode, reference (deg, s), repeat, MAE and RMSE (deg), peak K_P/K_P(0)."""

    mode: str
    amplitude_deg: float
    period_s: float
    repeat: int
    mae_deg: float
    rmse_deg: float
    kp_peak_ratio: float


@dataclass(frozen=True)
class CompoundRow:
    """One compound run played `PLAYS` times then held.

    Ratios are K_P(k)/K_P(0): the peak over the run and the value at the end of the last play;
    `rmse_deg` is over the middle play, deg; `hold_std_deg` the angle's standard deviation over
    the end of the hold, deg.
    """

    mode: str
    reference: str
    repeat: int
    kp_peak_ratio: float
    kp_final_ratio: float
    rmse_deg: float
    hold_std_deg: float

    @property
    def rings(self) -> bool:
        """True when the loop keeps oscillating after the reference stops (gain sweep's rule)."""
        return self.hold_std_deg > RING_THRESHOLD_DEG


def mode_settings(bounds: GainBounds,
                  base: Optional[ControllerSettings] = None) -> dict[str, ControllerSettings]:
    """{mode: settings}: `base` (the paper's) with the law paper-exact, and with `bounds` on."""
    base = ControllerSettings() if base is None else base
    return {mode: replace(base, adaptive=replace(
                base.adaptive, bounds=replace(bounds, paper_exact=mode == 'paper_exact')))
            for mode in MODES}


def _jobs(repeats, protocol, cycles, references, plays):
    jobs = [Job(protocol_reference(a, p, cycles), Method.PID_AF, r)
            for a, p in protocol for r in range(repeats)]
    for ref in references.values():
        whole = played(ref, plays)
        jobs.extend(Job(whole, Method.PID_AF, r, duration_s=whole.duration_s + HOLD_S)
                    for r in range(repeats))
    return jobs


def run_modes(repeats: int = 5, seed: int = 0, plant_params: Optional[PlantParams] = None,
              bounds: Optional[GainBounds] = None,
              protocol: Sequence[tuple[float, float]] = REFERENCES, cycles: int = CYCLES,
              references: Mapping[str, object] = COMPOUND_REFERENCES,
              plays: int = PLAYS) -> dict[str, tuple[RunRecord, ...]]:
    """Both modes, one batch each (the same plants and noise): {mode: records}.

    Records per mode: the `protocol` references ((amplitude deg, period s), the paper's nine by
    default) x repeats, `cycles` periods each, then each of `references` (name -> reference)
    played `plays` times and held `HOLD_S` s, x repeats.
    """
    bounds = GainBounds() if bounds is None else bounds
    jobs = _jobs(int(repeats), protocol, cycles, references, plays)
    return {mode: simulate_jobs(jobs, seed, plant_params, settings)
            for mode, settings in mode_settings(bounds).items()}


def protocol_rows(mode: str, records: Sequence[RunRecord]) -> list[ProtocolRow]:
    """The protocol runs among `records` (sinusoids), each scored over its central periods."""
    rows = []
    for record in records:
        if record.reference.params.get('kind') != 'sinusoid':
            continue
        m = score_record(record).metrics
        rows.append(ProtocolRow(mode, float(record.reference.params['amplitude_deg']),
                                float(record.reference.period_s), int(record.repeat), m.mae_deg,
                                m.rmse_deg, float(np.max(record.kp_amplification))))
    return rows


def compound_rows(mode: str, records: Sequence[RunRecord],
                  references: Mapping[str, object] = COMPOUND_REFERENCES) -> list[CompoundRow]:
    """The compound runs among `records`, in order, named by `references` (as given to
    `run_modes`)."""
    rows = []
    for name, record in ((n, r) for n, recs in _compound(records, references).items()
                         for r in recs):
        t = record.t_s
        period = float(np.median(np.diff(t)))
        plays_end = t[-1] - HOLD_S
        last = np.flatnonzero(t <= plays_end + 0.5 * period)[-1]
        rows.append(CompoundRow(
            mode, name, int(record.repeat), float(np.max(record.kp_amplification)),
            float(record.kp_amplification[last]), score_record(record).metrics.rmse_deg,
            hold_std_deg(record)))
    return rows


def _compound(records, references):
    """{name: records} of the compound runs among `records` (in the job order of `run_modes`)."""
    compound = [r for r in records if r.reference.params.get('kind') != 'sinusoid']
    per = len(compound) // len(references)
    return {name: compound[i * per:(i + 1) * per] for i, name in enumerate(references)}


def _mean(rows, key):
    groups = {}
    for r in rows:
        groups.setdefault(key(r), []).append(r)
    return groups


def largest_change_percent(rows: Sequence[ProtocolRow]) -> float:
    """Largest |change| of a reference's mean MAE or RMSE, bounded against paper-exact, %."""
    groups = _mean(rows, lambda r: (r.amplitude_deg, r.period_s, r.mode))
    worst = 0.0
    for a, p in {(r.amplitude_deg, r.period_s) for r in rows}:
        for metric in ('mae_deg', 'rmse_deg'):
            exact, bounded = (float(np.mean([getattr(r, metric) for r in groups[(a, p, m)]]))
                              for m in MODES)
            worst = max(worst, abs(bounded - exact) / exact * 100.0)
    return worst


def write_csv(path: Path, rows: Sequence[ProtocolRow | CompoundRow]) -> None:
    """One row per run, the columns of the rows' type (`PROTOCOL_COLUMNS`, `COMPOUND_COLUMNS`)."""
    columns = PROTOCOL_COLUMNS if isinstance(rows[0], ProtocolRow) else COMPOUND_COLUMNS
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(columns)
        for r in rows:
            writer.writerow([f'{v:.6g}' if isinstance(v, float) else int(v)
                             if isinstance(v, bool) else v
                             for v in (getattr(r, c) for c in columns)])


def _pct(new, old):
    return f'{(new - old) / old * 100.0:+.2f} %'


def table_markdown(protocol: Sequence[ProtocolRow], compound: Sequence[CompoundRow],
                   bounds: GainBounds) -> str:
    """The two tables side by side by mode, with the bounds used and the verdicts."""
    n = len({r.repeat for r in protocol})
    b = bounds
    lines = [f'PID+AF, paper parameters (Tables I-II), mean of {n} repeat(s). **bounded**: '
             f'kp_max_ratio = {b.kp_max_ratio:g}, leak_tau_s = {b.leak_tau_s:g} s while '
             f'|d1| < {b.leak_d1_deg_per_s:g} deg/s and |d2| < {b.leak_d2_deg_per_s2:g} deg/s^2, '
             f'step guard |d1| <= {b.guard_d1_deg_per_s:g} deg/s, '
             f'|d2| <= {b.guard_d2_deg_per_s2:g} deg/s^2. Errors in deg.', '',
             '(a) Protocol references (all periods but the first and last scored)', '',
             '| amplitude, deg | period, s | MAE paper-exact | MAE bounded | change '
             '| RMSE paper-exact | RMSE bounded | change | peak K_P/K_P(0) |',
             '|---|---|---|---|---|---|---|---|---|']
    groups = _mean(protocol, lambda r: (r.amplitude_deg, r.period_s, r.mode))
    for a, p in REFERENCES:
        if (a, p, MODES[0]) not in groups:
            continue
        ex, bo = ({k: float(np.mean([getattr(r, k) for r in groups[(a, p, m)]]))
                   for k in ('mae_deg', 'rmse_deg', 'kp_peak_ratio')} for m in MODES)
        lines.append(f'| {a:g} | {p:g} | {ex["mae_deg"]:.3f} | {bo["mae_deg"]:.3f} | '
                     f'{_pct(bo["mae_deg"], ex["mae_deg"])} | {ex["rmse_deg"]:.3f} | '
                     f'{bo["rmse_deg"]:.3f} | {_pct(bo["rmse_deg"], ex["rmse_deg"])} | '
                     f'{ex["kp_peak_ratio"]:.2f} / {bo["kp_peak_ratio"]:.2f} |')
    worst = largest_change_percent(protocol)
    verdict = 'holds' if worst <= MAX_CHANGE_PERCENT else 'fails'
    lines += ['', f'Largest change of a row: {worst:.2f} % (criterion <= '
              f'{MAX_CHANGE_PERCENT:g} %: {verdict}).', '',
              f'(b) Compound references, each played {PLAYS} times then held {HOLD_S:g} s; '
              f'K_P/K_P(0) peak and at the end of the last play; RMSE over the middle play; '
              f'angle std over the last {HOLD_WINDOW_S:g} s of the hold (**rings** above '
              f'{RING_THRESHOLD_DEG:g} deg, in any repeat)', '',
              '| reference | mode | peak K_P/K_P(0) | final K_P/K_P(0) | RMSE | hold std |',
              '|---|---|---|---|---|---|']
    cgroups = _mean(compound, lambda r: (r.reference, r.mode))
    for name in dict.fromkeys(r.reference for r in compound):
        for mode in MODES:
            g = cgroups[(name, mode)]
            rings = ' **rings**' if any(r.rings for r in g) else ''
            cells = [float(np.mean([getattr(r, k) for r in g]))
                     for k in ('kp_peak_ratio', 'kp_final_ratio', 'rmse_deg', 'hold_std_deg')]
            lines.append(f'| {name} | {mode} | {cells[0]:.2f} | {cells[1]:.2f} | '
                         f'{cells[2]:.2f} | {cells[3]:.2f}{rings} |')
    return '\n'.join(lines) + '\n'


def write_figure(path: Path, records: Mapping[str, Sequence[RunRecord]],
                 references: Mapping[str, object] = COMPOUND_REFERENCES) -> Path:
    """Per compound reference (repeat 0): theta_d and theta, and K_P(k)/K_P(0), both modes."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    by_mode = {mode: _compound(recs, references) for mode, recs in records.items()}
    fig, axes = plt.subplots(len(references), 2, figsize=(11.0, 2.3 * len(references)),
                             squeeze=False)
    colours = {'paper_exact': 'tab:red', 'bounded': 'tab:blue'}
    for row, name in enumerate(references):
        ax_angle, ax_kp = axes[row]
        for mode in MODES:
            rec = by_mode[mode][name][0]
            if mode == MODES[0]:
                ax_angle.plot(rec.t_s, rec.theta_d_deg, color='black', lw=1.0, label='reference')
            ax_angle.plot(rec.t_s, rec.theta_deg, color=colours[mode], lw=0.8, label=mode)
            ax_kp.plot(rec.t_s, rec.kp_amplification, color=colours[mode], lw=1.0, label=mode)
        ax_angle.set_ylabel(f'{name}\nangle, deg')
        ax_kp.set_ylabel('K_P/K_P(0)')
        ax_kp.set_yscale('log')
        for ax in (ax_angle, ax_kp):
            ax.grid(True, alpha=0.3)
    axes[0][0].legend(loc='upper right', fontsize=7)
    axes[0][1].legend(loc='upper left', fontsize=7)
    axes[-1][0].set_xlabel('t, s')
    axes[-1][1].set_xlabel('t, s')
    fig.suptitle(f'PID+AF on compound references played {PLAYS} times: paper-exact and '
                 'bounded law')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam experiment law-bounds``."""
    parser.add_argument('--out', required=True, type=Path, help='output directory (created)')
    parser.add_argument('--repeats', type=int, default=5, help='repeats per reference and mode')
    parser.add_argument('--seed', type=seed, default=0,
                        help='batch seed (plant variation and sensor noise of each repeat)')
    defaults = GainBounds()
    for f in fields(GainBounds):
        if f.name != 'paper_exact':
            parser.add_argument(f'--{f.name.replace("_", "-")}', type=float,
                                default=getattr(defaults, f.name),
                                help=f'bounded mode: GainBounds.{f.name} (unit in the name)')
    add_plant_params_option(parser)
    add_doc_option(parser, DOC_BLOCK)


def run(args: argparse.Namespace,
        references: Optional[Mapping[str, object]] = None) -> int:
    """Run both modes, write the CSVs and the figure; returns the exit code.

    `references` replaces `COMPOUND_REFERENCES` (name -> reference) for part (b).
    """
    references = COMPOUND_REFERENCES if references is None else references
    if args.repeats < 1:
        raise CommandError('--repeats must be >= 1')
    try:
        bounds = GainBounds(**{f.name: getattr(args, f.name) for f in fields(GainBounds)
                               if f.name != 'paper_exact'})
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    check_block(args.doc, DOC_BLOCK)
    params = plant_params_from_args(args)
    out = check_output_dir(args.out)

    def work() -> int:
        t0 = time.perf_counter()
        records = run_modes(args.repeats, args.seed, params, bounds, references=references)
        wall = time.perf_counter() - t0
        protocol = [row for mode in MODES for row in protocol_rows(mode, records[mode])]
        compound = [row for mode in MODES for row in compound_rows(mode, records[mode], references)]
        with staged_outputs(out) as stage:
            write_csv(stage / 'law_bounds_protocol.csv', protocol)
            write_csv(stage / 'law_bounds_compound.csv', compound)
            write_figure(stage / 'law_bounds.png', records, references)
        table = table_markdown(protocol, compound, bounds)
        print(table)
        simulated = float(sum(r.t_s[-1] for recs in records.values() for r in recs))
        print(f'{sum(len(v) for v in records.values())} runs, {simulated:.0f} s simulated in '
              f'{wall:.1f} s wall')
        print(f'tables: {out / "law_bounds_protocol.csv"}, {out / "law_bounds_compound.csv"}')
        print(f'figure: {out / "law_bounds.png"}')
        write_doc_block(args.doc, DOC_BLOCK, table)
        return 0

    return run_interruptible('dualpam experiment law-bounds', work)
