"""The twin's outer-gain limit: PID with K_P(0) = k x 0.08 kPa/deg at 20 deg / 2 s and / 8 s.

What the paper's words on gain margins say of the real loop ("an excessive gain increase might
instigate instability"): at k = 6 the loop rings (keeps oscillating after the reference
stops), at the paper's gain it does not. Where the RMSE is lowest is not a requirement: the
paper measures no fixed-gain sweep (`dualpam experiment gain-sweep` reports it,
doc/experiments.md). The references play 4 periods here (2 scored) to keep the test short; the
command plays the protocol's 7.
"""
import argparse
import csv
import math

import numpy as np
import pytest

from dualpam_sim.experiments import gain_sweep


@pytest.fixture(scope='module')
def rows():
    records = gain_sweep.run_sweep(cycles=4)
    return records, gain_sweep.sweep_rows(records)


def by_factor(rows, period):
    return {r.factor: r for r in rows if r.period_s == period}


@pytest.mark.parametrize('period', [2.0, 8.0])
def test_k_6_rings_after_the_reference_stops(rows, period):
    runs = by_factor(rows[1], period)
    assert sorted(runs) == list(gain_sweep.FACTORS)
    assert runs[6.0].rings
    assert not runs[1.0].rings


@pytest.mark.parametrize('period', [2.0, 8.0])
def test_the_papers_gain_is_inside_the_limit_and_k_6_past_it(rows, period):
    """K_P(0) = 0.08: settled after the stop, little error above 3 Hz; k = 6: several times more."""
    runs = by_factor(rows[1], period)
    assert not runs[1.0].rings
    assert runs[6.0].hf_rms_deg > 3 * runs[1.0].hf_rms_deg


def test_high_frequency_rms_is_parseval_on_a_known_signal():
    t = np.arange(5000) * 0.002
    slow = 3.0 * np.sin(2 * np.pi * 0.5 * t)              # 0.5 Hz: below the cut-off
    fast = 0.8 * np.sin(2 * np.pi * 7.0 * t)              # 7 Hz: above it, RMS 0.8 / sqrt 2
    assert gain_sweep._hf_rms(slow + fast, 0.002) == pytest.approx(0.8 / math.sqrt(2), rel=1e-6)
    assert gain_sweep._hf_rms(slow, 0.002) == pytest.approx(0.0, abs=1e-9)


def test_command_writes_the_csv_and_the_figure(rows, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(gain_sweep, 'run_sweep', lambda *a, **k: rows[0])
    parser = argparse.ArgumentParser()
    gain_sweep.add_arguments(parser)
    assert gain_sweep.run(parser.parse_args(['--out', str(tmp_path)])) == 0
    with open(tmp_path / 'gain_sweep.csv', newline='') as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == gain_sweep.CSV_COLUMNS
    assert len(table) == len(gain_sweep.FACTORS) * len(gain_sweep.REFERENCES)
    ring = {(float(r['period_s']), float(r['factor'])): r['rings'] for r in table}
    assert ring[(2.0, 6.0)] == '1' and ring[(2.0, 1.0)] == ring[(8.0, 1.0)] == '0'
    assert (tmp_path / 'gain_sweep.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    printed = capsys.readouterr().out
    assert 'Lowest RMSE at k = ' in printed and '**rings**' in printed
