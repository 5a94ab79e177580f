"""The benchmarks' own worker processes (`multiprocessing`, spawn): quiet, and stopped cleanly.

`dualpam bench graph` runs rclpy's floor, the graph's skeleton and the single-process graph
each in processes of its own, so that their CPU is measured apart from the benchmark's.  A
worker ends with the benchmark: stopped by it (`stop_workers`), or sent SIGTERM by the kernel
when the benchmark dies without stopping it (SIGKILL).
"""
import multiprocessing
import os
import signal
from collections.abc import Iterable

from dualpam_drivers.process_death import end_with_parent

__all__ = ['start_worker', 'stop_workers']


def start_worker() -> None:
    """In a worker, first: SIGTERM when the benchmark dies, and stdout and stderr to
    /dev/null (the benchmark prints alone)."""
    end_with_parent(multiprocessing.parent_process().pid)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)


def stop_workers(procs: Iterable[multiprocessing.Process], grace_s: float = 5.0) -> None:
    """SIGINT to each running worker (its nodes end cleanly, a driver vents), wait up to
    `grace_s` [s] for each, then SIGKILL those still running."""
    procs = list(procs)
    for p in procs:
        if p.is_alive():
            os.kill(p.pid, signal.SIGINT)
    for p in procs:
        p.join(grace_s)
        if p.is_alive():
            p.kill()
            p.join()
