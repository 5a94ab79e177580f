"""Evaluating many parameter sets at once: local worker processes, or a Ray cluster.

An evaluation is one call of ``problem.residuals(values)``: an independent batch of the
vectorised runner, so a population (CMA-ES) or a finite-difference Jacobian (least squares)
is evaluated in parallel. `LocalEvaluator` uses worker processes on this machine (default:
one per core; one worker evaluates in this process). `RayEvaluator` sends the evaluations to
a Ray cluster through Ray's standard client (``ray.init(address=...)``): start one locally with
``ray get-auth-token --generate`` (once) and ``ray start --head --num-cpus 2``, and pass
``--ray auto`` (or the head's ``ray://HOST:10001`` or ``HOST:6379`` address; ``local`` starts a
Ray instance in this process for the run); dualpam must be installed on every node.

Local workers never outlive the command: SIGINT is the command's to handle (a Ctrl-C reaches
the whole process group), a command that leaves the evaluator's block by an exception (an
interruption, `dualpam_drivers.interrupts`) stops them at once, and a command killed outright
takes them with it (SIGTERM on the parent's death): a worker left behind would wait on its
queue for good.
"""
import argparse
import multiprocessing
import os
import signal
import socket
from concurrent.futures import ProcessPoolExecutor
from typing import Sequence

import numba
import numpy as np

from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import deferred
from dualpam_drivers.process_death import end_with_parent
from dualpam_sim.tools.arguments import positive_int

__all__ = ['CONNECT_TIMEOUT_S', 'LocalEvaluator', 'RayEvaluator', 'add_evaluator_options',
           'default_workers', 'make_evaluator']


def default_workers() -> int:
    """Worker processes by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                       # not on Linux
        return max(1, os.cpu_count() or 1)


def add_evaluator_options(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` and ``--ray ADDRESS``: where the evaluations run (`make_evaluator`)."""
    parser.add_argument('--workers', type=positive_int, default=default_workers(),
                        help='local worker processes for the evaluations (default: one per '
                             'core)')
    parser.add_argument('--ray', metavar='ADDRESS', default=None,
                        help="evaluate on a Ray cluster instead (ray.init address: 'auto', "
                             "'HOST:6379' or 'ray://HOST:10001'; 'local' starts a Ray instance "
                             "on this machine for the run)")


def _evaluate(problem, values):
    return np.asarray(problem.residuals(values), dtype=float)


def _worker_init() -> None:
    """A local worker: SIGINT ignored, SIGTERM when the command dies, and one thread for the
    runner's compiled loop (the workers already share the cores out between them)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with_parent(multiprocessing.parent_process().pid)
    numba.set_num_threads(1)


class LocalEvaluator:
    """Evaluate in `workers` local processes (in this process when `workers` is 1).

    The workers are spawned, not forked: a fork copies the locks that other threads of this
    process hold (rclpy's and the DDS middleware's, in a node or a test run), and a worker
    that needs one of them waits forever.
    """

    def __init__(self, problem, workers: int = 1) -> None:
        if int(workers) != workers or workers < 1:
            raise CommandError(f'--workers must be a positive integer, got {workers!r}')
        self.problem = problem
        self.workers = int(workers)
        self._pool = (ProcessPoolExecutor(self.workers,
                                          mp_context=multiprocessing.get_context('spawn'),
                                          initializer=_worker_init)
                      if self.workers > 1 else None)

    def map(self, value_sets: Sequence[Sequence[float]]) -> list[np.ndarray]:
        """Residuals of each parameter set, in order."""
        if self._pool is None:
            return [_evaluate(self.problem, v) for v in value_sets]
        with deferred():     # a signal must not cut a worker's start or the pool's thread
            futures = [self._pool.submit(_evaluate, self.problem, list(v)) for v in value_sets]
        return [f.result() for f in futures]

    def close(self, now: bool = False) -> None:
        """Stop the worker processes: after their running evaluations, or with `now` at once
        (SIGTERM to each)."""
        if self._pool is not None:
            if now:       # Python 3.14 has ProcessPoolExecutor.terminate_workers() for this
                for process in list(self._pool._processes.values()):
                    process.terminate()
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *_exc):
        self.close(now=exc_type is not None)


#: How long `RayEvaluator` waits for a TCP connection to a cluster address, s.
CONNECT_TIMEOUT_S = 5.0


def _check_reachable(address: str) -> None:
    """Refuse a ``HOST:PORT`` or ``ray://HOST:PORT`` address nothing listens on, at once (Ray
    itself retries such an address for minutes); ``auto`` and ``local`` are Ray's to resolve."""
    hostport = address[len('ray://'):] if address.startswith('ray://') else address
    host, sep, port = hostport.rpartition(':')
    if not sep or not port.isdigit():
        if address in ('auto', 'local'):
            return
        raise CommandError(f"--ray: expected 'auto', 'local', HOST:PORT or ray://HOST:PORT, "
                           f'got {address!r}')
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise CommandError(f'cannot reach the Ray cluster at {address}: '
                           f'{exc.strerror or type(exc).__name__}') from None


class RayEvaluator:
    """Evaluate on the Ray cluster at `address` (``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``)."""

    def __init__(self, problem, address: str) -> None:
        try:
            import ray
        except ImportError:
            raise CommandError('--ray needs the ray package (pip install ray)') from None
        self._ray = ray
        _check_reachable(address)
        try:
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise CommandError(f'cannot reach the Ray cluster at {address}: '
                               f'{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}'
                               ) from None
        self._remote = ray.remote(_evaluate)
        self._problem = ray.put(problem)
        self.workers = max(1, int(ray.cluster_resources().get('CPU', 1)))

    def map(self, value_sets: Sequence[Sequence[float]]) -> list[np.ndarray]:
        """Residuals of each parameter set, in order."""
        refs = [self._remote.remote(self._problem, list(v)) for v in value_sets]
        return [np.asarray(r) for r in self._ray.get(refs)]

    def close(self) -> None:
        """Disconnect from the cluster."""
        self._ray.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def make_evaluator(problem, workers: int, ray_address: 'str | None' = None):
    """`RayEvaluator` when `ray_address` is given, else `LocalEvaluator` with `workers`."""
    if ray_address:
        return RayEvaluator(problem, ray_address)
    return LocalEvaluator(problem, workers)
