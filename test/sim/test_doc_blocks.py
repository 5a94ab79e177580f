"""``--doc PAGE``: the experiment commands write their Markdown tables into a generated block.

Each command runs on a short input against a temporary page; the block then holds exactly the
table the command wrote to its own output, the rest of the page is untouched, and a page
without the block is refused before anything runs.
"""
import argparse
import csv
import importlib

import pytest

from dualpam_bringup import cli
from dualpam_drivers.errors import CommandError
from dualpam_sim.experiments import characterize, hysteresis_trends
from dualpam_sim.experiments import demo as experiment_demo
from dualpam_sim.experiments import paper as experiment_paper
from dualpam_sim.tools.doc_blocks import block_names

from helpers import ROOT

BEFORE = '# A page\n\nText before the block.\n\n'
AFTER = '\n\nText after the block.\n'


def page_with(tmp_path, name):
    """A Markdown page holding the generated block `name` (stale content inside)."""
    page = tmp_path / 'page.md'
    page.write_text(f'{BEFORE}<!-- BEGIN GENERATED {name}: dualpam something --doc page.md -->\n'
                    f'stale table\n<!-- END GENERATED {name} -->{AFTER}', encoding='utf-8')
    return page


def block_of(page, name):
    """The body of block `name` in `page`, checking that the text around it is unchanged."""
    text = page.read_text(encoding='utf-8')
    begin = f'<!-- BEGIN GENERATED {name}: dualpam something --doc page.md -->\n'
    end = f'<!-- END GENERATED {name} -->'
    assert text.startswith(BEFORE + begin) and text.endswith(end + AFTER)
    return text[len(BEFORE + begin):-len(end + AFTER)]


def _args(module, argv):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser.parse_args(argv)


def test_paper_tables_go_into_the_page(tmp_path, monkeypatch):
    # One protocol reference (20 deg, 2 s) played 3 periods, one repeat: its row gets numbers.
    real = experiment_paper.run_protocol
    monkeypatch.setattr(experiment_paper, 'run_protocol', lambda repeats, seed, params: real(
        repeats, seed, params, references=((20.0, 2.0),), cycles=3))
    page = page_with(tmp_path, 'paper-tables')
    out = tmp_path / 'paper'
    args = _args(experiment_paper, ['--out', str(out), '--repeats', '1', '--no-figures',
                                    '--doc', str(page)])
    assert experiment_paper.run(args) == 0
    body = block_of(page, 'paper-tables')
    title = "# The paper's protocol on the simulated plant\n\n"
    assert title + body == (out / 'tables.md').read_text()
    assert not body.startswith('#')                            # no page title inside the block
    row = next(line for line in body.splitlines() if line.startswith('| 20 deg, 2 s |'))
    assert '-' not in row.split('|')[2]                         # MAE cell holds numbers


def test_a_page_without_the_block_is_refused_before_the_run(tmp_path, monkeypatch):
    def must_not_run(*args, **kwargs):
        raise AssertionError('the protocol ran although the page has no block')

    monkeypatch.setattr(experiment_paper, 'run_protocol', must_not_run)
    page = page_with(tmp_path, 'demo-table')                   # the wrong block
    args = _args(experiment_paper, ['--out', str(tmp_path / 'o'), '--doc', str(page)])
    with pytest.raises(CommandError, match="no generated block 'paper-tables'"):
        experiment_paper.run(args)
    with pytest.raises(CommandError, match='cannot read'):
        experiment_paper.run(_args(experiment_paper, ['--out', str(tmp_path / 'o'), '--doc',
                                                      str(tmp_path / 'missing.md')]))
    assert not (tmp_path / 'o').exists()


def test_demo_table_goes_into_the_page(tmp_path):
    table = tmp_path / 'ref.csv'
    table.write_text('time_s,angle_deg\n0,20\n1.0,35\n1.5,35\n2.5,20\n')
    page = page_with(tmp_path, 'demo-table')
    out = tmp_path / 'demo'
    args = _args(experiment_demo, ['--out', str(out), '--reference-csv', str(table),
                                   '--method', 'pid_af', '--repeats', '1', '--doc', str(page)])
    assert experiment_demo.run(args) == 0
    assert block_of(page, 'demo-table') == (out / 'demo_table.md').read_text()


def test_characterize_table_goes_into_the_page(tmp_path):
    page = page_with(tmp_path, 'characterize-table')
    args = _args(characterize, ['--out', str(tmp_path), '--period-s', '4', '--cycles', '2',
                                '--decrement-kpa', '150', '--slow-factor', '1.5',
                                '--doc', str(page)])
    assert characterize.run(args) == 0
    lines = block_of(page, 'characterize-table').splitlines()
    with open(tmp_path / 'deadzones.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(lines) == 2 + len(rows) == 2 + 2 * 4            # header, rule, 2 loops x 4 runs
    for line, row in zip(lines[2:], rows):
        cells = [c.strip() for c in line.strip('|').split('|')]
        assert cells[0] == f"({row['protocol']})" and float(cells[1]) == float(row['period_s'])
        assert cells[5] == f"{float(row['top_width_kpa']):.1f}"
        assert cells[6] == f"{float(row['bottom_width_kpa']):.1f}"
        assert cells[3] == f"{float(row['p_min_kpa']):.1f} - {float(row['p_max_kpa']):.1f}"


def test_characterize_writes_the_trends_with_seven_cycles(tmp_path, capsys):
    """Seven cycles (here of 2 s, too fast to be quasi-static): trends.csv has one row per trend
    of hysteresis_trends, holds exactly where the margin is positive; the same is printed and,
    after the dead-zone table and a blank line, in the page's block."""
    page = page_with(tmp_path, 'characterize-table')
    args = _args(characterize, ['--out', str(tmp_path), '--period-s', '2', '--doc', str(page)])
    assert characterize.run(args) == 0
    with open(tmp_path / 'trends.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert [r['trend'] for r in rows] == list(hysteresis_trends.TREND_NAMES)
    assert all(r['holds'] == ('1' if float(r['margin']) > 0 else '0') for r in rows)
    printed = capsys.readouterr().out
    lines = block_of(page, 'characterize-table').splitlines()
    table_end = 2 + 7 * 4                                       # header, rule, 7 loops x 4 runs
    assert lines[table_end] == '' and lines[table_end + 1].startswith('| trend of Sec. II-B |')
    assert len(lines) == table_end + 3 + len(rows)
    for r, line in zip(rows, lines[table_end + 3:]):
        verdict = 'holds' if r['holds'] == '1' else 'FAILS'
        assert f"{r['trend']:<26} {verdict:<5} margin {float(r['margin']):+.3g}" in printed
        cells = [c.strip() for c in line.strip('|').split('|')]
        assert cells[:2] == [f"`{r['trend']}`", 'yes' if r['holds'] == '1' else 'no']
        assert cells[2].split()[0] == f"{float(r['margin']):+.3g}"


DOC = ROOT / 'doc'


@pytest.mark.parametrize('page', sorted(p.name for p in DOC.glob('*.md')))
def test_every_generated_block_of_the_manual_holds_its_command_s_output(page):
    """No block is left with a placeholder, and each names a ``dualpam`` subcommand that
    exists and takes ``--doc``, so that the page says how to regenerate it."""
    text = (DOC / page).read_text(encoding='utf-8')
    for name, command in block_names(text).items():
        body = text.split(f'GENERATED {name}: {command} -->\n', 1)[1].split(
            f'<!-- END GENERATED {name} -->', 1)[0]
        assert body.strip() and not body.startswith('(filled by'), (page, name)
        words = command.split()
        sub = ' '.join(words[1:3]) if ' '.join(words[1:3]) in cli.SUBCOMMANDS else words[1]
        assert words[0] == 'dualpam' and sub in cli.SUBCOMMANDS, (page, name, command)
        parser = argparse.ArgumentParser()
        importlib.import_module(cli.SUBCOMMANDS[sub][0]).add_arguments(parser)
        assert '--doc' in parser._option_string_actions, (page, name, command)
