"""The parallel evaluations of a calibration give what one evaluation in this process gives:
two local worker processes, and a Ray instance started on this machine (``--ray local``).
An interruption stops the local workers at once (a command killed outright:
test/bringup/test_stopped_commands.py)."""
import os
import signal
import threading
import time

import numpy as np
import psutil
import pytest

from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import Interrupted, interruptible
from dualpam_sim.calibration import parameters
from dualpam_sim.calibration.bag_runs import RecordedRun
from dualpam_sim.calibration.evaluators import LocalEvaluator, make_evaluator
from dualpam_sim.calibration.residuals import BagProblem
from dualpam_sim.physics.params import PlantParams


@pytest.fixture(scope='module')
def problem_and_sets():
    """A bag problem on one short synthetic run (1 s: valve A opening, B closing), two sets."""
    t = np.arange(500) * 0.002
    valves = np.stack([5.0 + 2.0 * np.sin(2 * np.pi * t), 5.0 - 2.0 * np.sin(2 * np.pi * t)], 1)
    run = RecordedRun('synthetic', 0.002, valves, np.zeros(500), np.zeros((500, 2)))
    rows = parameters.parse_names(['plate_stiffness_nm_per_rad'])
    problem = BagProblem((run,), rows, PlantParams(), stride=5, skip_s=0.0)
    start = parameters.values_of(PlantParams(), rows)[0]
    sets = [[start], [1.2 * start]]
    return problem, sets, [problem.residuals(v) for v in sets]


@pytest.mark.slow
def test_two_local_workers_give_the_residuals_of_this_process(problem_and_sets):
    problem, sets, expected = problem_and_sets
    with LocalEvaluator(problem, workers=2) as evaluator:
        got = evaluator.map(sets)
    for g, e in zip(got, expected):
        np.testing.assert_array_equal(g, e)
    assert not np.allclose(expected[0], expected[1])          # the sets differ in effect


#: Held by this process's main thread in the test below; a forked worker would inherit it held.
_LOCK = threading.Lock()


class _NeedsTheLock:
    """A problem whose evaluation takes `_LOCK` (as the middleware's locks would be taken)."""

    def residuals(self, values):
        if not _LOCK.acquire(timeout=5.0):
            raise RuntimeError('the worker inherited a held lock')
        _LOCK.release()
        return [float(v) for v in values]


@pytest.mark.slow
def test_workers_do_not_inherit_the_locks_this_process_holds():
    with _LOCK, LocalEvaluator(_NeedsTheLock(), workers=2) as evaluator:
        got = evaluator.map([[1.0], [2.0]])
    assert [list(g) for g in got] == [[1.0], [2.0]]


@pytest.mark.slow
def test_a_local_ray_instance_gives_the_same_residuals(problem_and_sets):
    problem, sets, expected = problem_and_sets
    with make_evaluator(problem, workers=1, ray_address='local') as evaluator:
        got = evaluator.map(sets)
    for g, e in zip(got, expected):
        np.testing.assert_array_equal(g, e)


def test_bad_workers_are_one_line(problem_and_sets):
    with pytest.raises(CommandError, match='--workers must be a positive integer'):
        LocalEvaluator(problem_and_sets[0], workers=0)


@pytest.mark.parametrize('address, reason', [
    ('127.0.0.1:1', 'cannot reach the Ray cluster at 127.0.0.1:1: Connection refused'),
    ('ray://127.0.0.1:1', 'cannot reach the Ray cluster at ray://127.0.0.1:1'),
    ('somewhere', "--ray: expected 'auto', 'local', HOST:PORT or ray://HOST:PORT")])
def test_an_address_nothing_listens_on_is_refused_at_once(problem_and_sets, address, reason):
    with pytest.raises(CommandError, match=reason.replace('.', r'\.')):
        make_evaluator(problem_and_sets[0], workers=1, ray_address=address)


class _Slow:
    """A problem whose evaluation takes a minute (a fit's evaluation still running)."""

    def residuals(self, values):
        time.sleep(60.0)
        return [float(v) for v in values]


def _workers(pid):
    """The pool's worker processes among the children of process `pid`."""
    return [c for c in psutil.Process(pid).children()
            if any('spawn_main' in a for a in c.cmdline())]


@pytest.mark.slow
def test_an_interruption_stops_the_workers_at_once():
    """SIGTERM while two evaluations run: the block ends without waiting for them."""
    timer = threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGTERM))
    t0 = time.monotonic()
    with pytest.raises(Interrupted):
        with interruptible(), LocalEvaluator(_Slow(), workers=2) as evaluator:
            timer.start()
            evaluator.map([[1.0], [2.0]])
    assert time.monotonic() - t0 < 45.0              # not the evaluations' 60 s
    assert _workers(os.getpid()) == []
