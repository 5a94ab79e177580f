"""The README's main job end to end, on a short reference: graph, recorder, bag, score, the
console's own lines and the nodes' logs in the run's directory."""
import csv
import subprocess
import sys

import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

pytestmark = pytest.mark.slow

PERIOD_S, CYCLES = 1.0, 3


def _main_job(tmp_path, *options, period_s=PERIOD_S):
    params = tmp_path / 'short.yaml'
    params.write_text('/reference:\n  ros__parameters:\n'
                      f'    kind: sinusoid\n    period_s: {period_s}\n    cycles: {CYCLES}\n')
    out = tmp_path / 'run'
    done = subprocess.run([sys.executable, '-m', 'dualpam_bringup.cli', 'main', '--out', str(out),
                           '--params-file', str(params), *options], capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    return out, done


def _log_lines(out):
    return [line for path in sorted((out / 'log').glob('*.log'))
            for line in path.read_text().splitlines()]


def test_main_job_records_the_whole_run_and_scores_it(tmp_path):
    figure = tmp_path / 'tracking.png'
    out, done = _main_job(tmp_path, '--figure', str(figure))
    assert f'bag {out / "bag"}' in done.stdout

    # The console holds the job's own lines only; the nodes' log lines are in out/log, the
    # recorder's (its own process) and the in-process driver's both.
    console = done.stdout + done.stderr
    assert '[INFO]' not in console, console
    assert f'node logs in {out / "log"} (no warnings)' in done.stderr
    logs = _log_lines(out)
    assert any('[recorder]: recording /reference' in line for line in logs), logs
    assert any('[daq_driver]: driver stopping: both PAMs vented' in line for line in logs), logs
    assert figure.read_bytes() == (out / 'score' / 'score_tracking.png').read_bytes()
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

    # Read back with an independent reader: every sample of the reference is in the bag,
    # from the first (stamp 0 in lockstep) to the last.
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(out / 'bag') as reader:
        conns = [c for c in reader.connections if c.topic == '/reference']
        stamps = [typestore.deserialize_cdr(raw, c.msgtype).header.stamp
                  for c, _, raw in reader.messages(connections=conns)]
    ns = [s.sec * 10**9 + s.nanosec for s in stamps]
    n_samples = round(PERIOD_S * CYCLES * 500)
    assert ns[0] == 0
    assert len(set(ns)) == n_samples
    assert max(ns) == (n_samples - 1) * 2_000_000

    with open(out / 'score' / 'score.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    mae = float(rows[0]['mae_deg'])
    assert 0.0 < mae < 20.0          # a tracking run (20 deg amplitude), not a runaway
    for name in ('score.md', 'score_tracking.png', 'score_error.png', 'score_gain.png'):
        assert (out / 'score' / name).is_file()


def test_verbose_shows_the_nodes_logs_on_the_console_and_still_writes_them(tmp_path):
    out, done = _main_job(tmp_path, '--verbose', period_s=0.2)
    assert '[recorder]: recording /reference' in done.stderr
    assert '[daq_driver]: driver stopping: both PAMs vented' in done.stderr
    assert any('[daq_driver]: driver stopping' in line for line in _log_lines(out))


def test_a_figure_path_that_cannot_be_written_is_refused_before_the_run(tmp_path):
    done = subprocess.run([sys.executable, '-m', 'dualpam_bringup.cli', 'main', '--out',
                           str(tmp_path / 'run'), '--figure', str(tmp_path / 'no' / 'f.png')],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == (f"dualpam main: error: --figure must name a .png file in an "
                                   f"existing directory, got '{tmp_path / 'no' / 'f.png'}'")
    assert not (tmp_path / 'run').exists()
