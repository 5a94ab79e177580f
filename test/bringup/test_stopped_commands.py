"""A command that starts processes leaves none behind when it is stopped: SIGTERM (one line,
exit code 143, nothing written) or SIGKILL (the kernel sends each child SIGTERM).

Before, ``dualpam calibrate`` and ``tune`` left their evaluation workers blocked on their
queues for good, and ``bench record`` and ``bench graph`` their recorder, publishers and
rclpy processes.  Every process a command starts carries a mark in its environment, so one
left behind is found wherever it was reparented to.
"""
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from helpers import DATA

TABLE = str(DATA / 'paper_pid_baseline.csv')
#: name -> command line.  Each is signalled once its first ``multiprocessing`` child runs: an
#: evaluation worker, bench record's publishers (after the recorder), bench graph's floor.
COMMANDS = {
    'calibrate': ['calibrate', '--targets', TABLE, '--method', 'pid', '--workers', '2'],
    'tune': ['tune', '--method', 'pid_af', '--workers', '2'],
    'bench record': ['bench', 'record', '--duration-s', '60', '--offline-messages', '0'],
    'bench graph': ['bench', 'graph', '--duration', '60'],
}


def _marked(mark):
    """The processes whose environment holds ``DUALPAM_TEST_MARK=<mark>``."""
    found = []
    for p in psutil.process_iter():
        try:
            if p.environ().get('DUALPAM_TEST_MARK') == mark:
                found.append(p)
        except psutil.Error:
            pass
    return found


def _has_spawned_child(pid):
    return any('spawn_main' in ' '.join(c.cmdline()) for c in psutil.Process(pid).children())


@pytest.mark.slow
@pytest.mark.parametrize('name, sig', [
    ('calibrate', signal.SIGTERM), ('calibrate', signal.SIGKILL), ('tune', signal.SIGTERM),
    ('bench record', signal.SIGTERM), ('bench record', signal.SIGKILL),
    ('bench graph', signal.SIGTERM), ('bench graph', signal.SIGKILL)])
def test_a_stopped_command_leaves_no_process_behind(name, sig, tmp_path):
    argv = COMMANDS[name]
    out = ['--out', str(tmp_path / 'o')] if name in ('calibrate', 'tune') else []
    mark = f'{os.getpid()}-{name}-{int(sig)}'
    proc = subprocess.Popen([sys.executable, '-m', 'dualpam_bringup.cli', *argv, *out],
                            env=dict(os.environ, DUALPAM_TEST_MARK=mark),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120.0
        while not _has_spawned_child(proc.pid):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.2)
        proc.send_signal(sig)
        err = proc.communicate(timeout=90)[1]
    finally:
        proc.kill()
    _, alive = psutil.wait_procs([p for p in _marked(mark) if p.pid != proc.pid], timeout=30)
    assert alive == [], [' '.join(p.cmdline()) for p in alive]
    if sig == signal.SIGTERM:
        left = 'no output written' if out else 'nothing measured'
        assert proc.returncode == 143, err
        assert err.splitlines()[-1] == f'dualpam {name}: interrupted by SIGTERM; {left}'
    assert list(tmp_path.iterdir()) == []
