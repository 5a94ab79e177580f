"""The paper experiment and the demonstration: protocol, files, tables, stability (short runs)."""
import argparse
import csv
import math

import numpy as np
import pytest

from dualpam_control.core import references
from dualpam_control.core.compensator import Method
from dualpam_control.evaluation.reference_info import describe_reference
from dualpam_control.evaluation.scoring import score_record, scoring_window
from dualpam_drivers.errors import CommandError
from dualpam_sim.experiments import demo as experiment_demo
from dualpam_sim.experiments import paper as experiment_paper
from dualpam_sim.experiments import report
from dualpam_sim.experiments.closed_loop import simulate_jobs
from dualpam_sim.experiments.paper_figures import PAPER_PID


def _args(module, argv):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser.parse_args(argv)


def test_protocol_is_nine_references_three_methods_five_repeats():
    jobs = experiment_paper.protocol_jobs()
    assert len(jobs) == 135
    refs = {(j.reference.amplitude_deg, j.reference.period_s) for j in jobs}
    assert refs == set(PAPER_PID)
    assert {j.method for j in jobs} == set(Method)
    assert {j.repeat for j in jobs} == set(range(5))
    for job in jobs:
        p = job.reference.period_s
        assert job.reference.center_deg == 30.0
        assert job.duration_s == pytest.approx(7 * p)
        window = scoring_window(describe_reference(job.reference), window_s=job.window_s)
        assert (window.start_s, window.end_s) == pytest.approx((p, 6 * p))   # the central 5
    # About 6,500 s simulated in all (issue: "about 6,000 s").
    assert sum(j.duration_s for j in jobs) == pytest.approx(
        135 / 9 * 7 * (10 + 8 + 6 + 4 + 2 + 4 * 8))


def _rows():
    """Synthetic metrics: PID+AF = 1x, PID+FF = 2x, PID = 3x a per-reference base, 2 repeats."""
    rows = []
    for (amp, per) in experiment_paper.REFERENCES:
        for label, factor in (('PID', 3.0), ('PID+FF', 2.0), ('PID+AF', 1.0)):
            for rep, jitter in ((0, 0.9), (1, 1.1)):
                base = factor * amp / per * jitter
                rows.append({'amplitude_deg': amp, 'period_s': per, 'method': label,
                             'repeat': rep, 'mae_deg': base, 'rmse_deg': 1.2 * base,
                             'e_max_deg': 2 * base, 'e_min_deg': -2.5 * base,
                             'var_deg2': base ** 2})
    return rows


def test_tables_use_the_paper_layout_with_means_and_the_papers_figures(tmp_path):
    text = experiment_paper.tables_markdown(_rows())
    # 20 deg, 4 s: base mean = amp/per = 5 -> AF 5.00, PID 15.0, FF 10.0.
    row = next(line for line in text.splitlines() if line.startswith('| 20 deg, 4 s |'))
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[1] == '5.00 (15.0, 10.0)'                      # MAE: AF (PID, FF)
    assert cells[4] == '-12.5 (-37.5, -25.0)'                   # e_min
    assert cells[6] == 'yes, yes'                               # AF < FF < PID
    assert cells[7] == '4.60 / 5.40 / 11.0 / -13.0 / 30.0'      # the paper's PID row
    assert cells[8] == '1.90 / 2.70 / 7.40 / -9.40 / 7.60'      # the paper's PID+FF row
    assert cells[9] == '-'                                      # PID+AF: not released at 4 s
    assert cells[10] == '0.50 (-)'                              # AF/FF RMSE: 6.00 / 12.0
    row = next(line for line in text.splitlines() if line.startswith('| 20 deg, 8 s |'))
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[9] == '0.72 / 0.97 / 2.80 / -3.10 / 0.94'      # the paper's PID+AF row
    assert cells[10] == '0.50 (0.65)'                           # 0.97 / 1.5 on the rig
    assert 'Frequency sweep' in text and 'Amplitude sweep' in text
    # The 20 deg, 8 s reference appears in both sweeps and in the PID, PID+FF and PID+AF
    # comparisons.
    assert sum(line.startswith('| 20 deg, 8 s |') for line in text.splitlines()) == 5
    ff = text[text.index('### PID+FF on the simulated plant'):]
    row = next(line for line in ff.splitlines() if line.startswith('| 20 deg, 4 s |'))
    assert row.split('|')[2].strip() == '10.0 / 1.90 = 5.26'    # ours / paper = ratio


def test_speed_table_fits_each_sweep_for_the_paper_and_for_us():
    text = experiment_paper.tables_markdown(_rows())
    speed = text[text.index("### Errors against the reference's peak speed"):]
    rows = {tuple(c.strip() for c in line.strip('|').split('|')[:3]):
            tuple(c.strip() for c in line.strip('|').split('|')[3:])
            for line in speed.splitlines() if line.startswith('| PID')}
    assert len(rows) == 8   # PID, PID+FF x RMSE, e_min x two sweeps
    # Synthetic means: RMSE = 1.2 f A / T = (1.2 f / 2 pi) v and |e_min| = (2.5 f / 2 pi) v,
    # no floor; f = 3 for PID, 2 for PID+FF.
    for label, f in (('PID', 3.0), ('PID+FF', 2.0)):
        for sweep in ('amplitude, 8 s', 'period, 20 deg'):
            assert rows[(label, 'RMSE', sweep)][1] == f'0.00 + {1.2 * f / (2 * math.pi):.3f} v'
            assert (rows[(label, 'magnitude of e_min', sweep)][1]
                    == f'0.00 + {2.5 * f / (2 * math.pi):.3f} v')
    # the paper's column is the paper's own line: PID+FF RMSE over the amplitudes (by hand in
    # test/sim/test_speed_fit.py)
    assert rows[('PID+FF', 'RMSE', 'amplitude, 8 s')][0] == '-0.09 + 0.099 v'


def test_speed_table_leaves_a_sweep_with_a_missing_row_blank():
    rows = [r for r in _rows() if (r['amplitude_deg'], r['period_s']) != (10.0, 8.0)]
    text = report.speed_table(report.mean_metrics(rows),
                              (('amplitude, 8 s', experiment_paper.AMPLITUDE_SWEEP),))
    line = next(x for x in text.splitlines() if x.startswith('| PID | RMSE |'))
    assert [c.strip() for c in line.strip('|').split('|')][3:] == ['0.20 + 0.158 v', '-']


def test_metrics_csv_has_exactly_the_issue_columns_and_round_trips(tmp_path):
    path = tmp_path / 'metrics.csv'
    rows = _rows()
    report.write_metrics_csv(path, rows)
    with open(path, newline='') as f:
        header = next(csv.reader(f))
    assert header == ['amplitude_deg', 'period_s', 'method', 'repeat', 'mae_deg', 'rmse_deg',
                      'e_max_deg', 'e_min_deg', 'var_deg2']
    back = report.read_metrics_csv(path)
    assert len(back) == len(rows)
    for a, b in zip(rows, back):
        assert a['method'] == b['method'] and a['repeat'] == b['repeat']
        for key in ('amplitude_deg', 'period_s', 'mae_deg', 'var_deg2'):
            assert b[key] == pytest.approx(a[key], rel=1e-5)
    path.write_text('amplitude_deg,period_s\n1,2\n')
    with pytest.raises(ValueError, match='expected columns'):
        report.read_metrics_csv(path)


def test_paper_command_end_to_end_on_a_shortened_protocol(tmp_path, monkeypatch, capsys):
    # The real command with the protocol's references sped up 20x (period 8 s -> 0.4 s) and
    # 3 periods played: files, columns, one row per run, figures.
    short = tuple((a, p / 20) for a, p in experiment_paper.REFERENCES[:2])
    real = experiment_paper.run_protocol
    monkeypatch.setattr(experiment_paper, 'run_protocol',
                        lambda repeats, seed, params: real(repeats, seed, params,
                                                           references=short, cycles=3))
    out = tmp_path / 'paper'
    assert experiment_paper.run(_args(experiment_paper, ['--out', str(out), '--repeats', '2'])) == 0
    rows = report.read_metrics_csv(out / 'metrics.csv')
    assert len(rows) == 2 * 3 * 2
    assert {r['method'] for r in rows} == {'PID', 'PID+FF', 'PID+AF'}
    assert all(np.isfinite(r['mae_deg']) and r['mae_deg'] > 0 for r in rows)
    assert all(r['e_min_deg'] <= r['e_max_deg'] for r in rows)
    assert (out / 'tables.md').read_text().startswith('# The paper')
    pngs = sorted(p.name for p in out.glob('fig_*.png'))
    assert pngs == ['fig_A20_T0.4.png', 'fig_A20_T0.5.png']
    assert (out / 'fig_A20_T0.5.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    printed = capsys.readouterr().out
    assert str(out / 'metrics.csv') in printed and 'runs' in printed


def test_compound_signal_stays_stable_under_every_method():
    # Three plays of an 8 s compound signal: the error stays bounded and does not grow from the
    # second play to the third; pressures and the adaptive gain stay bounded.
    ref = references.Compound(duration_s=8.0, seed=4)
    res = simulate_jobs(experiment_demo.demo_jobs(ref, experiment_demo.METHOD_CHOICES['all'], 1),
                        seed=2)
    window = scoring_window(res[0].reference)
    assert (window.start_s, window.end_s) == pytest.approx((8.0, 16.0))
    for run in res:
        second = (run.t_s >= 8.0) & (run.t_s < 16.0)
        third = run.t_s >= 16.0
        e = run.theta_d_deg - run.theta_deg
        assert np.all(np.isfinite(e)), run.method_label
        assert np.max(np.abs(e[second])) < 15.0, run.method_label
        assert np.max(np.abs(e[third])) < 1.2 * np.max(np.abs(e[second])), run.method_label
        assert np.all(np.abs(run.theta_deg) < 90.0)
        assert run.p_ref_kpa.max() < 500.0
        assert score_record(run).metrics.rmse_deg < 8.0
    assert res[2].method is Method.PID_AF
    assert 1.0 < np.max(res[2].kp_kpa_per_deg) / res[2].kp0_kpa_per_deg < 10.0


def test_demo_command_with_a_csv_reference(tmp_path, capsys):
    table = tmp_path / 'ref.csv'
    table.write_text('time_s,angle_deg\n0,20\n1.0,35\n1.5,35\n2.5,20\n')
    out = tmp_path / 'demo'
    args = _args(experiment_demo, ['--out', str(out), '--reference-csv', str(table),
                                   '--method', 'pid_af', '--repeats', '2'])
    assert experiment_demo.run(args) == 0
    with open(out / 'demo_metrics.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert [r['method'] for r in rows] == ['PID+AF', 'PID+AF']
    assert list(rows[0]) == list(experiment_demo.DEMO_COLUMNS)
    assert all(float(r['mae_deg']) > 0 for r in rows)
    assert '| PID+AF | 2 |' in (out / 'demo_table.md').read_text()
    assert (out / 'demo.png').stat().st_size > 1000
    assert 'demo_metrics.csv' in capsys.readouterr().out


def test_demo_refuses_a_malformed_csv(tmp_path):
    table = tmp_path / 'bad.csv'
    table.write_text('time_s,angle_deg\n0,20\n1.0,abc\n')
    args = _args(experiment_demo, ['--out', str(tmp_path / 'o'), '--reference-csv', str(table)])
    with pytest.raises(CommandError, match='line 3'):
        experiment_demo.run(args)
