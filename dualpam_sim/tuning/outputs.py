"""What ``dualpam tune`` writes: the params YAML, the convergence data and plot, the tables.

- ``tuned.yaml``: a ROS 2 params file with the tuned values in the shared ``/**/position_loop``
  block (both sides; side B mirrors inside the core), for ``--params-file`` and
  ``ros2 param load``;
- ``convergence.csv`` (evaluation, cost, best so far) and ``convergence.png``;
- ``tables.md``: per protocol reference and per held-out reference, MAE and RMSE in the paper's
  layout "tuned (paper parameters)", with the verdicts.
"""
import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from dualpam_control.evaluation.scoring import score_record
from dualpam_sim.tuning.objective import TuneProblem
from dualpam_sim.tuning.search import SearchResult

__all__ = ['Comparison', 'compare', 'write_params_yaml', 'write_convergence', 'tables_markdown']


@dataclass(frozen=True)
class Comparison:
    """One reference (amplitude deg, period s): MAE and RMSE (deg, mean over repeats) under the
    tuned and the paper's values."""

    amplitude_deg: float
    period_s: float
    mae_tuned: float
    rmse_tuned: float
    mae_paper: float
    rmse_paper: float

    @property
    def no_worse(self) -> bool:
        """Tuned RMSE at most the paper's (within 1e-9 deg)."""
        return self.rmse_tuned <= self.rmse_paper + 1e-9


def _means(problem: TuneProblem, values: Sequence[float]) -> list[tuple[float, float]]:
    records = problem.run(values)
    out = []
    for i in range(len(problem.protocol)):
        group = records[i * problem.repeats:(i + 1) * problem.repeats]
        metrics = [score_record(r).metrics for r in group]
        out.append((float(np.mean([m.mae_deg for m in metrics])),
                    float(np.mean([m.rmse_deg for m in metrics]))))
    return out


def compare(problem: TuneProblem, tuned: Sequence[float],
            paper: Sequence[float]) -> list[Comparison]:
    """Both value vectors on `problem`'s protocol references (its stability set not run)."""
    scored = TuneProblem(problem.names, problem.protocol, problem.cycles, problem.repeats,
                         problem.seed, {}, problem.plant_params)
    return [Comparison(a, p, *t, *q) for (a, p), t, q in zip(
        scored.protocol, _means(scored, tuned), _means(scored, paper))]


def write_params_yaml(path: Path, names: Sequence[str], values: Sequence[float],
                      header: str) -> Path:
    """``/**/position_loop`` params file with ``method: pid_af`` and `names` = `values`."""
    body = {'method': 'pid_af', **{n: float(v) for n, v in zip(names, values)}}
    text = ''.join(f'# {line}\n' for line in header.splitlines())
    text += yaml.safe_dump({'/**/position_loop': {'ros__parameters': body}}, sort_keys=False)
    Path(path).write_text(text)
    return Path(path)


def write_convergence(out: Path, result: SearchResult) -> Path:
    """``convergence.csv`` and ``convergence.png`` in `out`; returns the PNG's path."""
    best = np.minimum.accumulate(np.array(result.costs, dtype=float))
    with open(out / 'convergence.csv', 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(('evaluation', 'cost_deg', 'best_deg'))
        for i, (c, b) in enumerate(zip(result.costs, best)):
            writer.writerow((i, f'{c:.6g}', f'{b:.6g}'))
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    feasible = np.array(result.costs) < 100.0
    idx = np.arange(len(result.costs))
    ax.plot(idx[feasible], np.array(result.costs)[feasible], '.', color='0.6', label='evaluation')
    ax.plot(idx, best, '-', color='tab:blue', label='best so far')
    ax.axhline(result.start_cost, color='tab:red', ls='--', label="paper's parameters")
    ax.set_xlabel('evaluation')
    ax.set_ylabel('mean RMSE over the protocol, deg')
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title('dualpam tune: CMA-ES convergence')
    fig.tight_layout()
    path = out / 'convergence.png'
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _table(title: str, rows: Sequence[Comparison]) -> list[str]:
    lines = [f'**{title}**', '', '| amplitude, deg | period, s | MAE tuned (paper) | '
             'RMSE tuned (paper) | change of RMSE |', '|---|---|---|---|---|']
    for r in rows:
        lines.append(f'| {r.amplitude_deg:g} | {r.period_s:g} | {r.mae_tuned:.3f} '
                     f'({r.mae_paper:.3f}) | {r.rmse_tuned:.3f} ({r.rmse_paper:.3f}) | '
                     f'{(r.rmse_tuned - r.rmse_paper) / r.rmse_paper * 100.0:+.1f} % |')
    mean_t = float(np.mean([r.rmse_tuned for r in rows]))
    mean_p = float(np.mean([r.rmse_paper for r in rows]))
    worse = [r for r in rows if not r.no_worse]
    lines += ['', f'Mean RMSE {mean_t:.3f} deg tuned, {mean_p:.3f} deg paper '
              f'({(mean_t - mean_p) / mean_p * 100.0:+.1f} %); '
              + (f'{len(worse)} row(s) worse.' if worse else 'no row worse.'), '']
    return lines


def tables_markdown(result: SearchResult, protocol: Sequence[Comparison],
                    held_out: Sequence[Comparison], description: str) -> str:
    """The tuned values against the paper's, and both tables (body of ``tables.md``)."""
    lines = [description, '', '| parameter | tuned | paper |', '|---|---|---|']
    lines += [f'| `{n}` | {t:.4g} | {p:.4g} |'
              for n, t, p in zip(result.names, result.best, result.start)]
    lines += ['', f'{len(result.costs)} evaluations in {result.seconds:.0f} s.', '']
    lines += _table('Protocol references (searched)', protocol)
    lines += _table('Held-out references (never seen by the search; other seed)', held_out)
    return '\n'.join(lines).rstrip('\n') + '\n'
