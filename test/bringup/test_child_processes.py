"""The supervisor's pieces without a graph: child processes and how a run's ending is coded.

- `child_processes.spawn`: a child is in a process group of its own (a terminal's Ctrl-C,
  sent to the foreground group, does not reach it), and gets SIGTERM when the process that
  started it dies (SIGKILLed here), so it never outlives its supervisor;
- `child_processes.stop_processes`: SIGINT first, SIGKILL only for what outlives the grace;
- `run_end`: the exit code of each way out, and exit codes in words.
"""
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from dualpam_bringup.graph.child_processes import spawn, stop_processes
from dualpam_bringup.graph.run_end import (
    RunEnd,
    exit_description,
    fault,
    finished,
    stopped_by,
    with_exit_codes,
)

#: A child that reports the signal that ends it, and otherwise sleeps.
REPORTER = '''
import signal, sys, time
def handler(signum, frame):
    print(signal.Signals(signum).name, flush=True)
    sys.exit(0)
signal.signal(signal.SIGTERM, handler)
signal.signal(signal.SIGINT, handler)
print('ready', flush=True)
time.sleep(60)
'''
#: A parent that spawns a REPORTER (its stdout to argv[1]), prints its pid and sleeps.
PARENT = '''
import sys, time
from dualpam_bringup.graph.child_processes import spawn
child = spawn([sys.executable, '-c', sys.argv[2]], stdout=open(sys.argv[1], 'w'))
print(child.pid, flush=True)
time.sleep(60)
'''


def _wait_for(pred, timeout_s=30.0):
    end = time.monotonic() + timeout_s
    while not pred() and time.monotonic() < end:
        time.sleep(0.01)
    return pred()


@pytest.mark.slow
def test_a_child_has_a_process_group_of_its_own(tmp_path):
    out = tmp_path / 'out'
    child = spawn([sys.executable, '-c', REPORTER], stdout=open(out, 'w'))
    try:
        assert os.getpgid(child.pid) == child.pid != os.getpgid(0)
    finally:
        child.kill()
        child.wait()


@pytest.mark.slow
def test_a_child_gets_sigterm_when_its_supervisor_is_killed(tmp_path):
    out = tmp_path / 'out'
    parent = subprocess.Popen([sys.executable, '-c', PARENT, str(out), REPORTER],
                              stdout=subprocess.PIPE, text=True)
    child_pid = int(parent.stdout.readline())
    try:
        assert _wait_for(lambda: out.exists() and 'ready' in out.read_text())
        parent.kill()
        parent.wait()
        assert _wait_for(lambda: not psutil.pid_exists(child_pid)
                         or psutil.Process(child_pid).status() == psutil.STATUS_ZOMBIE)
        assert out.read_text().split() == ['ready', 'SIGTERM']
    finally:
        if psutil.pid_exists(child_pid):
            os.kill(child_pid, signal.SIGKILL)


@pytest.mark.slow
def test_stop_processes_asks_first_and_kills_only_what_outlives_the_grace(tmp_path):
    polite = spawn([sys.executable, '-c', REPORTER], stdout=open(tmp_path / 'polite', 'w'))
    deaf = spawn([sys.executable, '-c',
                  'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
                  'print("ready", flush=True); time.sleep(60)'],
                 stdout=open(tmp_path / 'deaf', 'w'))
    assert _wait_for(lambda: all('ready' in (tmp_path / n).read_text()
                                 for n in ('polite', 'deaf')))
    killed = stop_processes([polite, deaf], grace_s=2.0)
    assert killed == [deaf]
    assert polite.returncode == 0 and deaf.returncode == -signal.SIGKILL
    assert (tmp_path / 'polite').read_text().split() == ['ready', 'SIGINT']


def test_each_way_out_has_its_exit_code():
    assert finished() == RunEnd(0) and finished().finished
    assert stopped_by(signal.SIGINT) == RunEnd(130, 'stopped by SIGINT')
    assert stopped_by(signal.SIGTERM) == RunEnd(143, 'stopped by SIGTERM')
    assert fault('x died') == RunEnd(1, 'x died') and not fault('x died').finished


def test_exit_codes_in_words():
    assert exit_description(0) == 'exit code 0'
    assert exit_description(2) == 'exit code 2'
    assert exit_description(-9) == 'killed by SIGKILL'
    assert exit_description(-15) == 'killed by SIGTERM'


def test_a_finished_run_whose_nodes_failed_is_a_fault():
    clean = {'plant': 0, 'daq_driver': 0}
    assert with_exit_codes(finished(), clean) == finished()
    assert with_exit_codes(finished(), {'plant': 0, 'daq_driver': 3, 'reference': -9}) == RunEnd(
        1, 'nodes exited with errors: daq_driver (exit code 3), reference (killed by SIGKILL)')
    # a run a signal or a fault ended keeps its ending, whatever its nodes' codes
    assert with_exit_codes(stopped_by(signal.SIGINT), {'plant': -2}) == RunEnd(
        130, 'stopped by SIGINT')
    assert with_exit_codes(fault('the plant died'), {'plant': 1}) == fault('the plant died')
