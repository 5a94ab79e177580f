"""A child process that ends with its parent: SIGTERM from the kernel (Linux ``PR_SET_PDEATHSIG``).

A process that a dualpam command starts must not outlive the command when the command dies
without stopping it (SIGKILL, a crash): an orphaned DAQ driver keeps the valves where they
were (`dualpam_drivers.ros.parent_death`, `dualpam_bringup.graph.child_processes`), and an
orphaned evaluation worker of a fit keeps a core busy (`dualpam_sim.calibration.evaluators`).
"""
import ctypes
import os
import signal

__all__ = ['end_with_parent', 'sigterm_on_parent_death']

_PR_SET_PDEATHSIG = 1
#: The C library, through the symbols already loaded into this process (no ldconfig run).
_LIBC = ctypes.CDLL(None, use_errno=True)


def sigterm_on_parent_death() -> None:
    """Have the kernel send this process SIGTERM when its parent (thread) dies.

    Safe between fork and exec (a ``preexec_fn``): one system call, no allocation.
    """
    _LIBC.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)


def end_with_parent(parent_pid: int) -> None:
    """In a child that is already running Python (a worker process): SIGTERM when its parent
    `parent_pid` dies, and now if it died before the request took effect (the child was
    orphaned while it started)."""
    sigterm_on_parent_death()
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), signal.SIGTERM)
