"""The dead-man guardian against the fake board: SIGKILL a process that holds the backend and
the safe volts appear, written by the guardian; a clean stop leaves the board alone; a dead
guardian trips the rig.

The vent delay is a bound that protects hardware, so it is tested with a wide margin (1 s);
the measured figure is printed (``pytest -s``) and belongs in the benchmarks.
"""
import os
import signal
import subprocess
import sys
import time

import pytest

from dualpam_drivers.daq import rig_safety as rs
from dualpam_drivers.daq.contec.backend import ContecBackend
from dualpam_drivers.daq.rig_config import SPECS, RigConfig
from dualpam_drivers.parameters import defaults

from helpers import ROOT

AO = 'AIO001'
#: Bound on the time from SIGKILL to the safe volts on the board, s.
VENT_BOUND_S = 1.0

_HOLDER = r'''
import sys, time
from dualpam_drivers.daq.contec.backend import ContecBackend
from dualpam_drivers.daq.rig_config import SPECS, RigConfig
from dualpam_drivers.parameters import defaults
v = defaults(SPECS)
v.update({'rig.library': sys.argv[1], 'rig.angle_source': 'ai', 'rig.angle_cal_raw_2': 4.5,
          'rig.clock_timeout_samples': 10000, 'rig.max_backlog_samples': 1000,
          'rig.valve_b_reversed': True})
backend = ContecBackend(RigConfig.from_values(v), 500.0, report=print)
def on_sample():
    stamp, _ = backend.read_inputs()
    if not backend.safety.live:
        backend.arm()
    backend.write_outputs(stamp, (7.0, 6.0))
backend.open(None, on_sample)
print('guardian', backend._guardian.pid, flush=True)
if sys.argv[2] == 'close':
    time.sleep(0.3)
    backend.close()
    print('closed', flush=True)
else:
    time.sleep(600)
'''


@pytest.fixture
def board(board):
    """The fake board with every sensor reading in range."""
    board.set_ai('AIO000', {0: 1.4, 1: 1.2, 2: 1.5})
    return board


def holder(board, mode):
    proc = subprocess.Popen([sys.executable, '-c', _HOLDER, str(board.library), mode],
                            cwd=ROOT, env={**os.environ, **board.env},
                            stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline().split()
    assert line and line[0] == 'guardian', line
    return proc, int(line[1])


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.slow
def test_sigkill_of_the_driver_process_vents_through_the_guardian(board):
    proc, guardian = holder(board, 'hold')
    try:
        # armed and writing: A 7 V, B (reversed) 10 - 6 = 4 V
        assert board.wait(lambda: board.ao(AO)[:2] == pytest.approx((7.0, 4.0), abs=4e-4),
                          timeout_s=20.0)
        assert board.dev(AO).ao_write_pid == proc.pid
        t_kill = time.monotonic_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert board.wait(lambda: board.dev(AO).ao_write_pid == guardian, timeout_s=10.0)
        vent_s = (board.dev(AO).ao_write_ns - t_kill) * 1e-9     # both CLOCK_MONOTONIC
        assert board.ao(AO)[:2] == pytest.approx((0.0, 10.0), abs=4e-4)   # B vents at 10 V
        print(f'\nguardian: safe volts on the board {vent_s * 1e3:.1f} ms after SIGKILL')
        assert 0.0 < vent_s < VENT_BOUND_S
        assert board.wait(lambda: not alive(guardian))            # and it exited
        assert board.dev(AO).open_count == 1     # the dead driver's; the guardian closed its own
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_a_clean_stop_leaves_the_board_to_the_driver(board):
    proc, guardian = holder(board, 'close')
    assert proc.stdout.readline().strip() == 'closed'
    assert proc.wait(timeout=20) == 0
    assert not alive(guardian)
    assert board.dev(AO).ao_write_pid == proc.pid                 # the driver's own vent
    assert board.ao(AO)[:2] == pytest.approx((0.0, 10.0), abs=4e-4)


@pytest.mark.slow
def test_a_dead_guardian_trips_the_rig(board):
    values = defaults(SPECS)
    values.update({'rig.library': str(board.library), 'rig.angle_source': 'ai',
                   'rig.angle_cal_raw_2': 4.5, 'rig.clock_timeout_samples': 10000,
                   'rig.max_backlog_samples': 1000})
    reports = []
    backend = ContecBackend(RigConfig.from_values(values), 500.0, report=reports.append)
    backend.open(None, lambda: None)
    try:
        assert board.wait(lambda: backend.reading is not None)
        assert backend.arm()[0] and backend.diagnostics()['guardian']
        os.kill(backend._guardian.pid, signal.SIGKILL)
        assert board.wait(lambda: reports)
        assert reports[0].startswith('rig trip guardian_lost: exit code -9')
        assert backend.safety.state == rs.TRIPPED and not backend.arm()[0]
    finally:
        backend.close()
