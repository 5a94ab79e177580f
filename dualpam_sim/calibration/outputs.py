"""What ``dualpam calibrate`` writes: the parameter file, before/after tables, residuals, plot.

In the output directory:

- ``plant.yaml``: every `PlantParams` field of the fitted twin (`dualpam_sim.physics.params_file`);
  ``--plant-params plant.yaml`` loads it in ``dualpam experiment ...``, ``dualpam sim``, the
  plant node (``plant_params_file``) and the main job;
- ``parameters.csv``: each fitted parameter's unit, bounds, start and fitted value;
- ``before_after.md``: per target table (or per bag), the target and the twin before and after;
  with ``--gain-limit`` or ``--trends``, their residuals before and after;
- ``residuals.csv``: every residual before and after (label, before, after);
- ``convergence.csv`` and ``convergence.png``: the cost of every evaluation and the best so far.
"""
import csv
from pathlib import Path
from typing import Sequence

import numpy as np

from dualpam_sim.calibration.fit import FitResult
from dualpam_sim.calibration.targets import FITTED_METRICS
from dualpam_sim.physics.params_file import write_plant_params

__all__ = ['write_parameters_csv', 'write_residuals_csv', 'table_before_after',
           'bags_before_after', 'residuals_before_after', 'write_convergence', 'write_params_file']

_HEAD = {'mae_deg': 'MAE', 'rmse_deg': 'RMSE', 'e_max_deg': 'e_max', 'e_min_deg': 'e_min'}


def write_parameters_csv(path: Path, result: FitResult) -> None:
    """``name,unit,lower,upper,start,fitted`` per fitted parameter."""
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(('name', 'unit', 'lower', 'upper', 'start', 'fitted'))
        for row, a, b in zip(result.rows, result.start, result.best):
            writer.writerow((row.name, row.unit, f'{row.lower:.6g}', f'{row.upper:.6g}',
                             f'{a:.6g}', f'{b:.6g}'))


def write_residuals_csv(path: Path, labels: Sequence[str], result: FitResult) -> None:
    """``residual,before,after``: one row per residual (|r| <= 1 is within the band)."""
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(('residual', 'before', 'after'))
        for label, a, b in zip(labels, result.start_residuals, result.best_residuals):
            writer.writerow((label, f'{a:.6g}', f'{b:.6g}'))


def table_before_after(targets, before: Sequence[dict], after: Sequence[dict]) -> str:
    """Markdown: per target file, one row per reference: target, before and after (ratio)."""
    lines = []
    for source in dict.fromkeys(t.source for t in targets):
        lines += [f'### {source}', '',
                  '| method | reference | ' + ' | '.join(
                      f'{_HEAD[m]}: target, before, after' for m in FITTED_METRICS) + ' |',
                  '|---' * (2 + len(FITTED_METRICS)) + '|']
        for t, b, a in zip(targets, before, after):
            if t.source != source:
                continue
            cells = [f'{t.metrics[m]:.3g}, {b[m]:.3g} ({b[m] / t.metrics[m]:.2f}), '
                     f'{a[m]:.3g} ({a[m] / t.metrics[m]:.2f})' for m in FITTED_METRICS]
            lines.append(f'| {t.method.value} | {t.amplitude_deg:g} deg, {t.period_s:g} s | '
                         + ' | '.join(cells) + ' |')
        lines.append('')
    return '\n'.join(lines)


def bags_before_after(runs, before: Sequence[tuple], after: Sequence[tuple]) -> str:
    """Markdown: per bag, the replay's RMS angle (deg) and pressure (kPa) errors before and
    after."""
    lines = ['| bag | angle RMS before, deg | after | pressure RMS before, kPa | after |',
             '|---|---|---|---|---|']
    for run, b, a in zip(runs, before, after):
        lines.append(f'| {run.source} | {b[0]:.3g} | {a[0]:.3g} | {b[1]:.3g} | {a[1]:.3g} |')
    return '\n'.join(lines) + '\n'


def residuals_before_after(labels: Sequence[str], before: Sequence[float],
                           after: Sequence[float]) -> str:
    """Markdown: named residuals before and after (0 where the gain limit's shape or the trend
    holds)."""
    lines = ['', '| residual | before | after |', '|---|---|---|']
    lines += [f'| {label} | {b:.3g} | {a:.3g} |' for label, b, a in zip(labels, before, after)]
    return '\n'.join(lines) + '\n'


def write_convergence(csv_path: Path, png_path: Path, result: FitResult) -> None:
    """The cost of every evaluation and the best so far: a CSV and a log-scale plot."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    costs = np.array([e.cost for e in result.history])
    best = np.minimum.accumulate(costs)
    with open(csv_path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(('evaluation', 'stage', 'cost', 'best_cost')
                        + tuple(r.name for r in result.rows))
        for i, (e, b) in enumerate(zip(result.history, best)):
            writer.writerow((i, e.stage, f'{e.cost:.6g}', f'{b:.6g}')
                            + tuple(f'{v:.6g}' for v in e.values))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    index = np.arange(costs.size)
    for stage, marker in (('start', 's'), ('cma', '.'), ('least_squares', 'x')):
        pick = np.array([e.stage == stage for e in result.history])
        if pick.any():
            ax.plot(index[pick], costs[pick], marker, linestyle='none', label=stage, alpha=0.6)
    ax.plot(index, best, '-', color='black', label='best so far')
    ax.set_yscale('log')
    ax.set_xlabel('evaluation')
    ax.set_ylabel('cost (sum of squared residuals)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    ax.set_title(f'Calibration: {len(result.history)} evaluations in {result.seconds:.0f} s')
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def write_params_file(path: Path, params, command_line: str) -> None:
    """The fitted twin as a parameter file whose header names the command that made it."""
    write_plant_params(path, params, header=f'dualpam plant parameters, written by:\n'
                                            f'  {command_line}')
