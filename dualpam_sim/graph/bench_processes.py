"""The benchmarks' own worker processes (`multiprocessing`, spawn): quiet, and stopped cleanly.

`dualpam bench graph` runs rclpy's floor, the graph's skeleton and the single-process graph
each in processes of its own, so that their CPU is measured apart from the benchmark's.
"""
import multiprocessing
import os
import signal
from collections.abc import Iterable

__all__ = ['discard_output', 'stop_workers']


def discard_output() -> None:
    """In a worker: send its stdout and stderr to /dev/null (the benchmark prints alone)."""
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
