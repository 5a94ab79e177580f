"""``dualpam experiment law-bounds`` on short runs: the shape of its tables, CSVs and figure, the
doc block, its refusals, and what the two modes must show (the ceiling holds, a step pumps the
paper's gain, a protocol sinusoid is left alone)."""
import argparse
import csv

import pytest

from dualpam_bringup import cli
from dualpam_control.core.compound_references import RampHold, Steps
from dualpam_control.core.gain_bounds import GainBounds
from dualpam_sim.experiments import law_bounds

SHORT = {'ramp_hold': RampHold((30.0, 45.0), rate_deg_per_s=30.0, hold_s=0.5),
         'steps': Steps((15.0, 45.0), hold_s=0.75)}
PROTOCOL = ((20.0, 2.0),)


@pytest.fixture(scope='module')
def short_run():
    records = law_bounds.run_modes(repeats=1, seed=0, protocol=PROTOCOL, cycles=3,
                                   references=SHORT)
    protocol = [row for m in law_bounds.MODES
                for row in law_bounds.protocol_rows(m, records[m])]
    compound = [row for m in law_bounds.MODES
                for row in law_bounds.compound_rows(m, records[m], SHORT)]
    return records, protocol, compound


def test_rows_of_both_modes(short_run):
    records, protocol, compound = short_run
    assert set(records) == {'paper_exact', 'bounded'}
    assert [(r.mode, r.amplitude_deg, r.period_s) for r in protocol] == [
        ('paper_exact', 20.0, 2.0), ('bounded', 20.0, 2.0)]
    assert [(r.mode, r.reference) for r in compound] == [
        (m, name) for m in law_bounds.MODES for name in SHORT]
    by = {(r.mode, r.reference): r for r in compound}
    # one 30 deg jump: the paper's law goes past the ceiling, the bounded one stops at it
    assert by[('paper_exact', 'steps')].kp_peak_ratio > 3.0
    assert by[('bounded', 'steps')].kp_peak_ratio <= 3.0 + 1e-9
    for r in compound:
        assert 1.0 <= r.kp_final_ratio <= r.kp_peak_ratio
    # the bounds leave the protocol sinusoid's scored periods alone
    assert law_bounds.largest_change_percent(protocol) <= law_bounds.MAX_CHANGE_PERCENT


def test_table_csv_and_figure(short_run, tmp_path):
    records, protocol, compound = short_run
    table = law_bounds.table_markdown(protocol, compound, GainBounds())
    assert '| 20 | 2 |' in table and '| steps | bounded |' in table
    assert 'criterion <= 2 %' in table
    law_bounds.write_csv(tmp_path / 'p.csv', protocol)
    law_bounds.write_csv(tmp_path / 'c.csv', compound)
    rows = list(csv.reader(open(tmp_path / 'c.csv')))
    assert tuple(rows[0]) == law_bounds.COMPOUND_COLUMNS and len(rows) == 1 + len(compound)
    assert tuple(next(csv.reader(open(tmp_path / 'p.csv')))) == law_bounds.PROTOCOL_COLUMNS
    figure = law_bounds.write_figure(tmp_path / 'f.png', records, SHORT)
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_mode_settings_differ_only_in_the_bounds():
    settings = law_bounds.mode_settings(GainBounds(kp_max_ratio=2.0))
    exact, ours = settings['paper_exact'], settings['bounded']
    assert exact.adaptive.bounds == GainBounds(paper_exact=True, kp_max_ratio=2.0)
    assert ours.adaptive.bounds == GainBounds(kp_max_ratio=2.0)
    assert exact.outer == ours.outer and exact.adaptive.mu == ours.adaptive.mu


def test_run_writes_the_doc_block(tmp_path, monkeypatch, short_run):
    records = short_run[0]
    monkeypatch.setattr(law_bounds, 'run_modes', lambda *a, **k: records)   # the short run
    page = tmp_path / 'page.md'
    page.write_text('x\n<!-- BEGIN GENERATED law-bounds: dualpam y -->\nstale table\n'
                    '<!-- END GENERATED law-bounds -->\n')
    parser = argparse.ArgumentParser()
    law_bounds.add_arguments(parser)
    args = parser.parse_args(['--out', str(tmp_path / 'out'), '--repeats', '1', '--doc',
                              str(page)])
    assert law_bounds.run(args, SHORT) == 0
    text = page.read_text()
    assert 'stale table' not in text and '| steps | paper_exact |' in text
    assert (tmp_path / 'out' / 'law_bounds.png').exists()


@pytest.mark.parametrize('argv, reason', [
    (['--repeats', '0'], '--repeats must be >= 1'),
    (['--leak-d1-deg-per-s', '200'], 'GainBounds.leak_d1_deg_per_s (200 deg/s) must be <'),
])
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, argv, reason):
    code = cli.main(['experiment', 'law-bounds', '--out', str(tmp_path / 'o')] + argv)
    err = capsys.readouterr().err
    assert code == 2 and reason in err and err.count('\n') == 1
    assert err.startswith('dualpam experiment law-bounds: error: ')
    assert not (tmp_path / 'o').exists()
