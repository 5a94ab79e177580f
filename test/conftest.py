"""Shared test set-up: ROS traffic stays on this machine, in a DDS domain of this run's own."""
import os
import signal

import pytest

# Before any rclpy import: localhost-only discovery and a domain id derived from the pid, so
# parallel or leftover runs on the same machine never see each other's topics.  Ids 1-99:
# above about 101, Fast DDS's ports (7400 + 250 * id + ...) reach Linux's ephemeral range.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 99))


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
def short_gain_limit(monkeypatch):
    """``dualpam calibrate --gain-limit`` with its sweep at 3 periods per run (7 in the
    command), to keep the command's tests short; yields the patched term class."""
    from dataclasses import dataclass

    from dualpam_sim.calibration import command
    from dualpam_sim.calibration.gain_limit import GainLimitTerm

    @dataclass(frozen=True)
    class ShortTerm(GainLimitTerm):
        cycles: int = 3

    monkeypatch.setattr(command, 'GainLimitTerm', ShortTerm)
    yield ShortTerm
