"""``dualpam bench protocol|graph|record --doc PAGE``: the results go into the page's block.

Each benchmark runs with a fast setting through the ``dualpam`` dispatcher; the page keeps
everything outside its generated block, and the block holds the results table.  The tables'
arithmetic is checked on hand-made figures.
"""
import re

import pytest

from dualpam_bringup import cli
from dualpam_bringup.bench import graph as bench_graph
from dualpam_bringup.bench import protocol as bench_protocol
from dualpam_bringup.bench import record as bench_record
from dualpam_bringup.bench.floor import FloorResult, RoundTrip
from dualpam_bringup.bench.skeleton import SkeletonResult

PAGE = """# Benchmarks

Text before.

<!-- BEGIN GENERATED {name}: dualpam bench ... --doc doc/benchmarks.md -->
stale table
<!-- END GENERATED {name} -->

Text after.
"""


def _page(tmp_path, name):
    path = tmp_path / 'benchmarks.md'
    path.write_text(PAGE.format(name=name), encoding='utf-8')
    return path


def _block(path, name):
    """The body of block `name`, after checking that the rest of the page is unchanged."""
    before, rest = PAGE.format(name=name).split('stale table\n')
    text = path.read_text(encoding='utf-8')
    assert text.startswith(before) and text.endswith(rest)
    body = text[len(before):len(text) - len(rest)]
    assert 'stale table' not in body
    return body


def _rows(body):
    """``{first cell: second cell}`` of the Markdown table rows in `body`."""
    return {m[1]: m[2] for m in re.finditer(r'^\| ([^|]+?) \| ([^|]+?) \|', body, re.M)}


@pytest.mark.slow
def test_protocol_doc(tmp_path, capsys):
    page = _page(tmp_path, 'bench-protocol')
    assert cli.main(['bench', 'protocol', '--repeats', '1', '--cycles', '3',
                     '--doc', str(page)]) == 0
    rows = _rows(_block(page, 'bench-protocol'))
    # 9 references x 3 methods x 1 repeat; 3 periods of 10, 8, 6, 4, 2 s and four more 8 s
    # sinusoids per method: 3 * 3 * (10 + 8 + 6 + 4 + 2 + 4 * 8) = 558 s.
    assert rows['runs'] == ('27 (9 references x 3 methods x 1 repeats, 3 periods each), '
                            '558 s simulated')
    assert set(rows) >= {'wall time', 'real-time factor', 'per sample', 'peak memory',
                         'mean MAE over all runs'}
    assert 'PID+AF' in rows['mean MAE over all runs']
    assert 'results written to' in capsys.readouterr().out


def test_record_doc_offline(tmp_path):
    page = _page(tmp_path, 'bench-record')
    assert cli.main(['bench', 'record', '--skip-live', '--offline-messages', '3000',
                     '--doc', str(page)]) == 0
    rows = _rows(_block(page, 'bench-record'))
    assert set(rows) == {'measurement', 'offline write, zstd (3,000 JointStates on 12 topics)',
                         'offline write, none (3,000 JointStates on 12 topics)'}
    for name, cell in rows.items():
        assert name == 'measurement' or re.fullmatch(
            r'[\d,]+ msg/s \(goal >= 50,000\), [\d.]+ B/msg on disk', cell)


@pytest.mark.slow
def test_graph_doc(tmp_path):
    """The real-time table and the lockstep line (the lockstep runs use both the separate
    processes and the single-process graph's own process)."""
    page = _page(tmp_path, 'bench-graph')
    assert cli.main(['bench', 'graph', '--duration', '1', '--warmup', '0.5', '--sweep', '',
                     '--lockstep-duration', '1', '--floor-duration', '0.5',
                     '--skeleton-duration', '0.5', '--doc', str(page)]) == 0
    body = _block(page, 'bench-graph')
    usage, floor = body.split("**Against rclpy's floor.**")
    rows = _rows(usage)
    assert set(rows) == {'node', 'daq_driver', 'plant', 'reference', 'pam_a/position_loop',
                         'pam_b/position_loop', 'pam_a/pressure_loop', 'pam_b/pressure_loop',
                         'total'}
    assert float(rows['plant']) > 0          # CPU share over the measured second
    # a row per node in the table's layout; the wiring counts and the figures of a 1 s run
    # on a loaded machine (discovery may be incomplete, counts and figures nan) are not
    # checked here (test/bringup/test_bench_skeleton.py compares the wiring node by node)
    count = r'(\d+(\.\d+)?|nan)'
    assert re.search(rf'^\| plant \| {count} \| {count} \| \S+ \| \S+ \| \S+ \| \S+ \| \S+ \| '
                     r'(met|missed) \|$', floor, re.M)
    assert "**The graph's skeleton** (0.5 s at 500 Hz" in body
    factor = r'(\S+x|n/a \(fewer than two plant statuses: use a longer --lockstep-duration\))'
    assert re.search(r'\*\*Lockstep real-time factor\*\* \(1 s simulated, goal >= 10x\): '
                     rf"single process {factor} \(rclpy's floor allows \S+x\), separate "
                     rf"processes {factor} \(rclpy's floor allows \S+x\)\.", body)
    assert 'Rate sweep' not in body


@pytest.mark.parametrize('argv', [
    ['bench', 'protocol', '--repeats', '1'],
    ['bench', 'graph'],
    ['bench', 'record', '--skip-live', '--offline-messages', '10'],
])
def test_missing_block_fails_before_measuring(tmp_path, capsys, argv):
    page = _page(tmp_path, 'another-block')
    assert cli.main(argv + ['--doc', str(page)]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and ': error: ' in err and 'has no generated block' in err
    assert page.read_text(encoding='utf-8') == PAGE.format(name='another-block')


def test_protocol_table_arithmetic():
    figures = {'runs': 135, 'repeats': 5, 'cycles': 7, 'simulated_s': 6510.0, 'steps': 35001,
               'wall_s': 21.0, 'peak_mib': 900.4, 'mean_mae_deg': {'PID': 3.149, 'PID+AF': 1.2},
               'grouped_s': 31.5}
    rows = _rows(bench_protocol.results_markdown(figures, 'dualpam bench protocol', 0.5))
    assert rows['real-time factor'].startswith('310 x')                   # 6510 / 21
    assert rows['per sample'] == '600 us for all 135 runs'              # 21 s / 35001
    assert rows['peak memory'].startswith('900 MiB')
    assert rows['mean MAE over all runs'] == 'PID 3.15 deg, PID+AF 1.20 deg'
    assert rows['one batch per run duration'].startswith('31.50 s wall (1.50 x')


def test_graph_table_marks_goals():
    def result(share, p99_ms):
        return {'driver': {'share': share, 'p50_s': 4e-4, 'p99_s': p99_ms * 1e-3,
                           'answered': 1000}, 'usage': {'plant': (0.25, 70.0, 72.0),
                                                        'daq_driver': (0.5, 71.0, 120.0)},
                'wiring': {'plant': (1, 1), 'daq_driver': (3, 4)},
                'rates': {'plant': 500.0, 'daq_driver': 250.0}}
    results = {'rate': 500.0, 'duration_s': 60.0, 'main': result(0.999, 1.0),
               'sweep': {'single process': [(500.0, result(0.999, 1.2)),
                                            (1000.0, result(0.9, 1.2))]},
               'sweep_duration_s': 10.0, 'lockstep': {'single process': (12.345, 1.5)},
               'lockstep_duration_s': 10.0,
               'floor': FloorResult(separate_s=1e-4, single_s=5e-5, relayed=1000, ping_s=2.5e-4),
               'round_trip': RoundTrip(separate_s=4e-4, single_s=2e-4),
               'skeleton': {'separate processes': SkeletonResult(False, 0.985, 9e-4, 2.1e-3,
                                                                 4990, 1.234,
                                                                 {'daq_driver': 0.4}),
                            'single process': SkeletonResult(True, 0.999, 2e-4, 4e-4, 5000,
                                                             0.3)},
               'skeleton_duration_s': 10.0}
    body = bench_graph.results_markdown(results, 'dualpam bench graph', 0.5)
    # the skeleton: 98.5 % misses the share goal, one process meets both
    assert ("**The graph's skeleton** (10 s at 500 Hz" in body
            and 'separate processes: within period 98.50 %, latency p50 0.90 ms, p99 2.10 ms '
                '(4990 answered), CPU 123 % of a core -> the goals are out of reach here' in body
            and 'single process: within period 99.90 %, latency p50 0.20 ms, p99 0.40 ms (5000 '
                'answered), CPU 30 % of a core -> the goals are within reach here' in body)
    # the driver against its skeleton node: 0.5 of a core at its 250 cycles/s = 2000 us, the
    # skeleton's 0.4 of a core at 500 samples/s = 800 us: 2.5x, judged on that; floor 700 us
    assert '| daq_driver | 3 | 4 | 2000 | 700 | 2.86 | 800 | 2.50 | missed |' in body
    del results['skeleton']              # a run with --skeleton-duration 0: the floor only
    bare = bench_graph.results_markdown(results, 'dualpam bench graph', 0.5)
    assert "**The graph's skeleton**" not in bare
    assert '| daq_driver | 3 | 4 | 2000 | 700 | 2.86 | - | - | missed |' in bare
    assert 'within period 99.90 %' in body and '): met.' in body
    assert '| total | 75.0 |  | 120.0 (goal < 100 per node) |' in body
    assert '| single process | 500 | 99.90 | 0.40 | 1.20 | 75 | met |' in body
    assert '| single process | 1000 | 90.00 | 0.40 | 1.20 | 75 | missed |' in body
    assert 'highest rate meeting both goals: single process 500 Hz.' in body
    assert "single process 12.35x (rclpy's floor allows 1.50x)." in body
    # plant: 0.25 of a core at 500 samples/s = 500 us; floor 2 x 100 us + the timer's 50 us
    assert '| plant | 1 | 1 | 500 | 250 | 2.00 | - | - | missed |' in body


def test_record_table_counts_losses():
    live = {'duration_s': 10.0, 'cpu_percent_of_core': 11.04, 'rss_mb': [(0, 70.0), (1, 71.0)],
            'recorded': {t: 5000 for t in bench_record.graph_topics()} | {'/diagnostics': 10},
            'published_per_topic': 5001, 'sequence_gaps': {'/reference': 1, '/diagnostics': 3},
            'latency_ms': {50: 0.25, 99: 1.5, 100: 7.0}}
    rows = _rows(bench_record.results_markdown({}, live, 'dualpam bench record', 0.5))
    assert rows['live: recorded'].startswith('13 topics, 60,010 messages (6,001 msg/s')
    assert rows['recorder CPU'] == '11.0 % of one core'
    assert rows['published - recorded'] == '12 of 60,012'      # one per graph topic
    assert rows['published but not recorded (sequence gaps)'] == '1'   # graph topics only
    assert rows['publish -> receive latency'] == 'p50 0.25 ms, p99 1.50 ms, max 7.0 ms'
