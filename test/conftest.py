"""Shared test set-up: ROS traffic stays on this machine, in a DDS domain of this run's own;
a test that starts a process carries the ``slow`` marker."""
import _posixsubprocess
import os
import signal
import subprocess

import pytest

# Before any rclpy import: localhost-only discovery and a domain id derived from the pid, so
# parallel or leftover runs on the same machine never see each other's topics.  Ids 1-99:
# above about 101, Fast DDS's ports (7400 + 250 * id + ...) reach Linux's ephemeral range.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 99))


@pytest.fixture(autouse=True)
def _processes_only_in_slow_tests(request, monkeypatch):
    """A test without the ``slow`` marker that starts a process (subprocess, multiprocessing,
    fork, posix_spawn; in its body or its function-scoped fixtures) fails, naming the call, so
    that ``-m "not slow"`` stays the fast pure subset (doc/testing.md)."""
    if request.node.get_closest_marker('slow'):
        yield
        return
    started = []

    def refuse(name):
        def call(*args, **kwargs):
            started.append(name)
            raise RuntimeError(f'{request.node.nodeid} starts a process ({name}) but is not '
                               'marked slow')
        return call
    monkeypatch.setattr(_posixsubprocess, 'fork_exec', refuse('fork_exec'))  # multiprocessing
    monkeypatch.setattr(subprocess, '_fork_exec', refuse('subprocess'))
    for name in ('fork', 'posix_spawn', 'posix_spawnp'):
        monkeypatch.setattr(os, name, refuse(name))
    yield
    if started:
        pytest.fail(f'starts a process ({", ".join(started)}) but is not marked slow: add '
                    '@pytest.mark.slow', pytrace=False)


@pytest.fixture
def node_process_signals():
    """A node entry point run in-process takes the stop signals for the process (its
    `stop_signals.stop_request`); give them back after the test."""
    from dualpam_drivers.ros.stop_signals import STOP_SIGNALS
    saved = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


@pytest.fixture
def quiet_domain_id():
    """Another domain id in 1-99 than the run's, for tests whose nodes need no other process:
    no node process that other tests started (or left dying) is in their graph."""
    return 1 + (int(os.environ['ROS_DOMAIN_ID']) + 48) % 99


@pytest.fixture
def context():
    """An rclpy context of the test's own, initialised, shut down afterwards."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture(scope='session')
def library(tmp_path_factory):
    """The fake libcaio.so, compiled once per run with the machine's cc."""
    from dualpam_sim.rig_emulator.fake_board import build_fake_caio
    return build_fake_caio(tmp_path_factory.mktemp('fake_caio'))


@pytest.fixture
def board(library, tmp_path, monkeypatch):
    """A fresh fake board (shared memory of its own) that the fake libcaio talks to."""
    from dualpam_sim.rig_emulator.fake_board import FakeBoard
    b = FakeBoard(library, tmp_path / 'board')
    monkeypatch.setenv('FAKE_CAIO_SHM', str(b.shm_path))
    yield b
    b.close()


@pytest.fixture
def one_row_problem():
    """Makes a `TableProblem` of one PID target row (20 deg / 2 s, every metric 1 deg) that
    fits the plate stiffness on one repeat, with the given extra terms (``gain_limit=``,
    ``trends=``); returns it, the same problem without extra terms, and its start values."""
    from dataclasses import replace

    from dualpam_control.core.compensator import Method
    from dualpam_sim.calibration import parameters
    from dualpam_sim.calibration.residuals import TableProblem
    from dualpam_sim.calibration.targets import TargetRow
    from dualpam_sim.physics.params import PlantParams

    def make(**terms):
        rows = parameters.parse_names(['plate_stiffness_nm_per_rad'])
        target = TargetRow('t', 20.0, 2.0, Method.PID, dict.fromkeys(
            ('mae_deg', 'rmse_deg', 'e_max_deg', 'e_min_deg'), 1.0))
        problem = TableProblem((target,), rows, PlantParams(), 1, **terms)
        plain = replace(problem, gain_limit=None, trends=None)
        return problem, plain, parameters.values_of(PlantParams(), rows)

    return make


@pytest.fixture
def calibrate_start(tmp_path):
    """``dualpam calibrate`` with no fit steps on one PID row (the paper's 20 deg / 2 s), one
    repeat, one worker, plus the given options: returns its output directory and the 'after'
    column of its residuals.csv by label."""
    import csv

    from dualpam_bringup import cli

    def run(*options):
        table = tmp_path / 't.csv'
        table.write_text('amplitude_deg,period_s,mae_deg,rmse_deg,e_max_deg,e_min_deg\n'
                         '20,2,9.1,12,24,-22\n')
        out = tmp_path / 'fit'
        assert cli.main(['calibrate', '--targets', str(table), '--method', 'pid', '--params',
                         'plate_stiffness_nm_per_rad', '--repeats', '1', '--cma-evals', '0',
                         '--lsq-steps', '0', '--workers', '1', *options, '--out',
                         str(out)]) == 0
        with open(out / 'residuals.csv', newline='') as f:
            return out, {r['residual']: float(r['after']) for r in csv.DictReader(f)}

    return run


@pytest.fixture
def fixed_gain_limit(monkeypatch):
    """``dualpam calibrate --gain-limit`` with a term that runs no sweep and gives its
    `RESIDUALS` whatever the twin (the sweep's own residuals: test/sim/test_gain_limit.py);
    yields the patched term class."""
    from dataclasses import dataclass

    import numpy as np

    from dualpam_sim.calibration import command
    from dualpam_sim.calibration.gain_limit import GainLimitTerm

    @dataclass(frozen=True)
    class FixedGainLimit(GainLimitTerm):
        RESIDUALS = (1.5, 0.25)

        def residuals(self, params):
            return np.array(self.RESIDUALS)

    monkeypatch.setattr(command, 'GainLimitTerm', FixedGainLimit)
    yield FixedGainLimit


@pytest.fixture
def fixed_trends(monkeypatch):
    """``dualpam calibrate --trends`` with a term whose twin misses two trends, whatever the
    twin: (a)'s top zones by 5 kPa (half a unit of 10 kPa) and the falling branches by 0.5 deg
    (two units of 0.25 deg); yields the patched term class (its `RESIDUALS` by hand)."""
    from dataclasses import dataclass

    from dualpam_sim.calibration import command
    from dualpam_sim.calibration.trends_term import TrendsTerm
    from dualpam_sim.experiments.hysteresis_trends import TREND_NAMES, Trend

    margins = (-5.0, 8.0, 0.01, 40.0, 35.0, 0.2, 0.03, -0.5)

    @dataclass(frozen=True)
    class FixedTrends(TrendsTerm):
        RESIDUALS = (0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0)

        def trends(self, params):
            return [Trend(n, m, '-') for n, m in zip(TREND_NAMES, margins)]

    monkeypatch.setattr(command, 'TrendsTerm', FixedTrends)
    yield FixedTrends
