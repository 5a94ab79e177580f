"""Experiment outputs: the per-run metrics CSV and Markdown tables in the paper's layout.

Metrics rows are dicts with the keys of `METRICS_COLUMNS` (errors e = theta_d - theta in deg,
variance in deg^2), one per scored run (`metrics_row`). Tables give the mean over repeats, as
the paper's do, in its layout "PID+AF (PID, PID+FF)", with the paper's PID figures
(`dualpam_sim.experiments.paper_figures`) beside ours, and each sweep's errors against the
reference's peak speed (`speed_table`).  Figures are drawn by
`dualpam_control.evaluation.band_plots`.
"""
import csv
import math
import os
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

from dualpam_control.evaluation.run_record import RunRecord
from dualpam_control.evaluation.scoring import RunScore
from dualpam_sim.experiments.paper_figures import METRICS, paper_figures
from dualpam_sim.experiments.speed_fit import speed_line

__all__ = ['METRICS_COLUMNS', 'METHOD_LABELS', 'PLOT_ORDER', 'metrics_row', 'write_metrics_csv',
           'read_metrics_csv', 'mean_metrics', 'ordering_holds', 'sweep_table',
           'calibration_table', 'speed_table', 'by_method']

#: Column order of `metrics.csv`: the reference, the method, the repeat, then the metrics.
METRICS_COLUMNS = ('amplitude_deg', 'period_s', 'method', 'repeat') + METRICS
#: Method labels as the paper prints them, in the order of its tables' cells.
METHOD_LABELS = ('PID+AF', 'PID', 'PID+FF')
#: Plot order: worst to best.
PLOT_ORDER = ('PID', 'PID+FF', 'PID+AF')
_HEAD = {'mae_deg': 'MAE', 'rmse_deg': 'RMSE', 'e_max_deg': 'e_max', 'e_min_deg': 'e_min',
         'var_deg2': 'Var'}


def metrics_row(run: RunScore) -> dict:
    """The `METRICS_COLUMNS` row of a scored run: its sinusoid's amplitude (deg) and period (s)
    (NaN when the reference has none), method label, repeat and metrics."""
    record = run.record
    row = {'amplitude_deg': record.reference.params.get('amplitude_deg', math.nan),
           'period_s': record.reference.period_s or math.nan,
           'method': record.method_label, 'repeat': record.repeat}
    row.update(run.metrics.as_dict())
    return row


def write_metrics_csv(path: os.PathLike, rows: Iterable[Mapping]) -> None:
    """Write one row per run with exactly the columns `METRICS_COLUMNS`."""
    with open(path, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=METRICS_COLUMNS, extrasaction='ignore',
                                lineterminator='\n')
        writer.writeheader()
        for row in rows:
            out = dict(row)
            for key in METRICS:
                out[key] = f'{float(row[key]):.6g}'
            out['amplitude_deg'] = f"{float(row['amplitude_deg']):g}"
            out['period_s'] = f"{float(row['period_s']):g}"
            writer.writerow(out)


def read_metrics_csv(path: os.PathLike) -> list[dict]:
    """Read a metrics CSV back into dicts with numbers as floats (repeat as int)."""
    with open(path, newline='') as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != METRICS_COLUMNS:
            raise ValueError(f'{path}: expected columns {",".join(METRICS_COLUMNS)}, '
                             f'got {",".join(reader.fieldnames or ())}')
        rows = []
        for line, raw in enumerate(reader, start=2):
            try:
                row = {k: float(raw[k]) for k in ('amplitude_deg', 'period_s') + METRICS}
                row['repeat'] = int(raw['repeat'])
            except (TypeError, ValueError) as exc:
                raise ValueError(f'{path}:{line}: malformed row ({exc})') from None
            row['method'] = raw['method']
            rows.append(row)
    return rows


def mean_metrics(rows: Iterable[Mapping]) -> dict:
    """Mean of each metric over repeats: {(amplitude, period, method): {metric: mean}}."""
    groups = {}
    for row in rows:
        key = (float(row['amplitude_deg']), float(row['period_s']), row['method'])
        groups.setdefault(key, []).append(row)
    return {key: {m: float(np.mean([r[m] for r in group])) for m in METRICS}
            | {'n': len(group)} for key, group in groups.items()}


def _fmt(x: Optional[float]) -> str:
    """A number as the tables print it: 2 decimals below 10, 1 below 100, else 3 digits."""
    if x is None or not math.isfinite(x):
        return '-'
    return f'{x:.3g}' if abs(x) >= 100 else f'{x:.2f}' if abs(x) < 10 else f'{x:.1f}'


def ordering_holds(means: Mapping, amplitude: float, period: float,
                   metric: str = 'mae_deg') -> Optional[bool]:
    """True when PID+AF < PID+FF < PID on `metric` (|value| for e_max and e_min)."""
    try:
        vals = [abs(means[(amplitude, period, m)][metric]) for m in ('PID+AF', 'PID+FF', 'PID')]
    except KeyError:
        return None
    return vals[0] < vals[1] < vals[2]


def _paper_cell(method_label: str, amplitude: float, period: float) -> str:
    paper = paper_figures(method_label, amplitude, period)
    return ' / '.join(_fmt(paper[m]) for m in METRICS) if paper else '-'


def sweep_table(means: Mapping, references: Sequence[tuple[float, float]], title: str) -> str:
    """One Markdown table: rows `references` [(amplitude, period)], cells "AF (PID, FF)", then
    the paper's PID, PID+FF and PID+AF rows ('-' where the paper gives none), and the PID+AF /
    PID+FF RMSE ratio, ours and the paper's."""
    heads = ' / '.join(_HEAD[m] for m in METRICS)
    lines = [f'### {title}', '',
             '| reference | ' + ' | '.join(_HEAD[m] for m in METRICS)
             + f' | order AF<FF<PID (MAE, RMSE) | paper PID: {heads} | paper PID+FF: {heads} '
             f'| paper PID+AF: {heads} | AF/FF RMSE (paper) |',
             '|---' * (len(METRICS) + 6) + '|']
    for amp, per in references:
        cells = []
        for m in METRICS:
            vals = [means.get((amp, per, lab), {}).get(m) for lab in METHOD_LABELS]
            cells.append(f'{_fmt(vals[0])} ({_fmt(vals[1])}, {_fmt(vals[2])})')
        order = [ordering_holds(means, amp, per, m) for m in ('mae_deg', 'rmse_deg')]
        order_txt = ', '.join('-' if o is None else 'yes' if o else 'no' for o in order)
        lines.append(f'| {amp:g} deg, {per:g} s | ' + ' | '.join(cells)
                     + f' | {order_txt} | {_paper_cell("PID", amp, per)} | '
                     + f'{_paper_cell("PID+FF", amp, per)} | {_paper_cell("PID+AF", amp, per)} '
                     + f'| {_ratio_cell(means, amp, per)} |')
    return '\n'.join(lines) + '\n'


def _ratio_cell(means: Mapping, amplitude: float, period: float) -> str:
    """PID+AF's RMSE over PID+FF's on the twin, then the paper's in brackets ('-' if none)."""
    try:
        ours = (means[(amplitude, period, 'PID+AF')]['rmse_deg']
                / means[(amplitude, period, 'PID+FF')]['rmse_deg'])
    except KeyError:
        return '-'
    af, ff = (paper_figures(m, amplitude, period) for m in ('PID+AF', 'PID+FF'))
    paper = f'{af["rmse_deg"] / ff["rmse_deg"]:.2f}' if af and ff else '-'
    return f'{ours:.2f} ({paper})'


def calibration_table(means: Mapping, references: Sequence[tuple[float, float]],
                      method_label: str = 'PID') -> str:
    """Markdown table of one method on the twin against the paper's (ours / paper = ratio).

    `method_label` is ``PID``, ``PID+FF`` or ``PID+AF`` (whose figures the paper gives; PID+AF
    on the 8 s rows only, '-' elsewhere).
    """
    lines = [f'### {method_label} on the simulated plant against the paper\'s {method_label} '
             '(ours / paper = ratio)', '',
             '| reference | ' + ' | '.join(_HEAD[m] for m in METRICS) + ' |',
             '|---' * (len(METRICS) + 1) + '|']
    for amp, per in references:
        ours = means.get((amp, per, method_label))
        paper = paper_figures(method_label, amp, per)
        cells = []
        for m in METRICS:
            if ours is None or paper is None:
                cells.append('-')
            else:
                cells.append(f'{_fmt(ours[m])} / {_fmt(paper[m])} = {ours[m] / paper[m]:.2f}')
        lines.append(f'| {amp:g} deg, {per:g} s | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def _magnitude(x: Optional[float]) -> Optional[float]:
    return None if x is None else abs(x)


def _speed_cell(values: Mapping[tuple[float, float], Optional[float]]) -> str:
    """The speed line through {(amplitude, period): error} as a cell, '-' if a value is missing."""
    if any(v is None for v in values.values()):
        return '-'
    return str(speed_line((a, t, v) for (a, t), v in values.items()))


def speed_table(means: Mapping, sweeps: Sequence[tuple[str, Sequence[tuple[float, float]]]]
                ) -> str:
    """Markdown table: for each method with the paper's figures (PID, PID+FF), each error (RMSE,
    e_min's magnitude) and each sweep ``(name, references)``, the straight line through the
    sweep's rows against the reference's peak speed (`dualpam_sim.experiments.speed_fit`), the
    paper's and ours."""
    lines = ["### Errors against the reference's peak speed", '',
             'The least-squares line e = a + b v through the rows of a sweep, v = 2 pi A / T '
             "the reference's peak speed in deg/s (a in deg, b in s): a floor a > 0 is error "
             'that does not shrink with the speed.', '',
             '| method | error | sweep | paper | ours |', '|---|---|---|---|---|']
    for label in ('PID', 'PID+FF'):
        for metric, head in (('rmse_deg', 'RMSE'), ('e_min_deg', 'magnitude of e_min')):
            for name, refs in sweeps:
                paper = {(a, t): _magnitude((paper_figures(label, a, t) or {}).get(metric))
                         for a, t in refs}
                ours = {(a, t): _magnitude(means.get((a, t, label), {}).get(metric))
                        for a, t in refs}
                lines.append(f'| {label} | {head} | {name} | {_speed_cell(paper)} | '
                             f'{_speed_cell(ours)} |')
    return '\n'.join(lines) + '\n'


def by_method(records: Iterable[RunRecord]) -> dict[str, list[RunRecord]]:
    """Records grouped by method label, in `PLOT_ORDER` (the figures' columns)."""
    groups = {label: [] for label in PLOT_ORDER}
    for record in records:
        groups[record.method_label].append(record)
    return {label: group for label, group in groups.items() if group}
