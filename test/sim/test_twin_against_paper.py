"""Calibration: with the paper's gains the twin errs like the real actuator, under each method.

The nine references of paper Sec. IV (7 periods, central 5 scored, mean of 5 repeats, seed 0)
must give MAE and RMSE within +-25 % of the paper's PID and PID+FF figures (paper Tables III
and IV, kept in test/data/paper_pid_baseline.csv and paper_pid_ff.csv) on every row, and e_max
and e_min within +-35 %; so must PID+AF on the five 8 s rows the paper's figures give
(test/data/paper_pid_af_8s.csv), and there PID+AF's RMSE over PID+FF's must lie within +-0.1 of
the paper's ratio (0.61-0.71: the paper's main result). One vectorised batch of 135 runs.
"""
import csv

import numpy as np
import pytest

from dualpam_control.core.references import Sinusoid
from dualpam_control.evaluation.scoring import score_record
from dualpam_sim.experiments.closed_loop import Job, simulate_jobs
from dualpam_sim.experiments.paper_figures import METRICS as PAPER_COLUMNS
from dualpam_sim.experiments.paper_figures import PAPER_TABLES

from helpers import DATA

METRICS = ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg')
BANDS = (0.25, 0.25, 0.35, 0.35)
REPEATS = 5
FILES = {'pid': 'paper_pid_baseline.csv', 'pid_ff': 'paper_pid_ff.csv',
         'pid_af': 'paper_pid_af_8s.csv'}
#: The PID+AF / PID+FF RMSE ratio's band, absolute.
RATIO_BAND = 0.1


def paper_rows(method):
    """(amplitude, period, MAE, RMSE, e_max, e_min) rows of the paper's table of `method`."""
    with open(DATA / FILES[method], newline='') as f:
        return [tuple(float(r[k]) for k in ('amplitude_deg', 'period_s') + METRICS)
                for r in csv.DictReader(f)]


ROWS = [(m, row) for m in FILES for row in paper_rows(m)]
#: Rows the calibrated twin does not bring into the bands (doc/plant.md, "The shipped twin"):
#: PID+FF errs too much right after the turns at 15 deg / 8 s and 20 deg / 10 s, and too
#: little (MAE) at 20 deg / 6 s; PID+AF gains only 2-4 % over PID+FF where the rig gains 29-39 %,
#: so it errs too much on every 8 s row. Strict: a row that comes into its band makes the test
#: fail until it is moved.
OUT_OF_BAND = {('pid_ff', 15.0, 8.0), ('pid_ff', 20.0, 10.0), ('pid_ff', 20.0, 6.0),
               *(('pid_af', a, 8.0) for a in (10.0, 15.0, 20.0, 25.0, 30.0))}
#: References whose PID+AF / PID+FF ratio the twin misses by more than `RATIO_BAND` (0.96-0.98
#: against the paper's 0.61-0.71; doc/plant.md, "PID+AF's gain over PID+FF").
RATIO_MISSED = {(a, 8.0) for a in (10.0, 15.0, 20.0, 25.0, 30.0)}


def _param(method, row):
    marks = ()
    if (method, row[0], row[1]) in OUT_OF_BAND:
        marks = pytest.mark.xfail(strict=True, reason='out of band in the calibrated twin')
    return pytest.param(method, row, marks=marks, id=f'{method}_{row[0]:g}deg_{row[1]:g}s')


@pytest.fixture(scope='module')
def table():
    keys = list(dict.fromkeys((m, a, p) for m in FILES for _, (a, p, *_) in ROWS))
    jobs = [Job(Sinusoid(30.0, a, p, 7), m, r) for m, a, p in keys for r in range(REPEATS)]
    scored = [score_record(r).metrics for r in simulate_jobs(jobs, seed=0)]
    out = {}
    for i, key in enumerate(keys):
        chunk = scored[i * REPEATS:(i + 1) * REPEATS]
        out[key] = np.array([np.mean([getattr(s, m) for s in chunk]) for m in METRICS])
    return out


@pytest.mark.parametrize('method,row', [_param(m, r) for m, r in ROWS])
def test_errors_within_bands_of_the_paper(table, method, row):
    amplitude, period, *paper = row
    ours = table[(method, amplitude, period)]
    for name, value, ref, band in zip(METRICS, ours, paper, BANDS):
        assert abs(value / ref - 1.0) <= band, (
            f'{method} {amplitude:g} deg / {period:g} s: {name} = {value:.2f} deg, paper {ref} '
            f'deg, band +-{band:.0%}')


def test_errors_grow_with_frequency_and_feedforward_removes_a_third_or_more(table):
    """The paper's shape: RMSE grows as the period shrinks under both methods, and PID+FF's RMSE
    is below 0.75 of PID's on every row (the paper: 0.41-0.65; the twin before the valve, line
    and bending mode were modelled: 0.70-0.77), and within the paper's range at 2 and 4 s."""
    for method in FILES:
        rmse = [table[(method, 20.0, p)][1] for p in (10.0, 8.0, 6.0, 4.0, 2.0)]
        assert np.all(np.diff(rmse) > 0), (method, rmse)
    for a, p, *_ in paper_rows('pid'):
        ratio = table[('pid_ff', a, p)][1] / table[('pid', a, p)][1]
        assert ratio < 0.75, (a, p, ratio)
        if p <= 4.0:
            assert 0.41 <= ratio <= 0.65, (a, p, ratio)


def _ratio_param(row):
    amplitude, period = row[:2]
    marks = (pytest.mark.xfail(strict=True, reason='PID+AF gains too little over PID+FF')
             if (amplitude, period) in RATIO_MISSED else ())
    return pytest.param(row, marks=marks, id=f'{amplitude:g}deg_{period:g}s')


@pytest.mark.parametrize('row', [_ratio_param(r) for r in paper_rows('pid_af')])
def test_pid_af_gains_over_pid_ff_as_on_the_rig(table, row):
    """PID+AF's RMSE over PID+FF's within +-0.1 of the paper's on each released row."""
    amplitude, period = row[:2]
    paper_ff = next(r for r in paper_rows('pid_ff') if r[:2] == (amplitude, period))
    paper = row[3] / paper_ff[3]
    ours = table[('pid_af', amplitude, period)][1] / table[('pid_ff', amplitude, period)][1]
    assert abs(ours - paper) <= RATIO_BAND, (
        f'{amplitude:g} deg / {period:g} s: AF/FF RMSE {ours:.2f}, paper {paper:.2f}')


def test_pid_af_is_predicted_on_the_frequency_sweep(table):
    """The rows the paper's PID+AF figures are not released for: the twin still gives the
    paper's ordering PID+AF < PID+FF < PID on RMSE (a prediction, not a fit)."""
    for a, p, *_ in paper_rows('pid'):
        rmse = [table[(m, a, p)][1] for m in ('pid_af', 'pid_ff', 'pid')]
        assert rmse[0] < rmse[1] < rmse[2], (a, p, rmse)


def test_the_product_carries_the_same_paper_figures():
    """The tables `dualpam experiment paper` prints beside ours hold these files' numbers."""
    for method, label in (('pid', 'PID'), ('pid_ff', 'PID+FF'), ('pid_af', 'PID+AF')):
        with open(DATA / FILES[method], newline='') as f:
            rows = list(csv.DictReader(f))
        assert len(rows) == len(PAPER_TABLES[label]) == (5 if method == 'pid_af' else 9)
        for r in rows:
            key = (float(r['amplitude_deg']), float(r['period_s']))
            assert PAPER_TABLES[label][key] == tuple(float(r[c]) for c in PAPER_COLUMNS)
