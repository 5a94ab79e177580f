"""Child processes of a supervising command (`dualpam sim`, `dualpam main`): start and stop.

A child runs in a process group of its own, so a terminal's Ctrl-C (sent to the foreground
process group) reaches only the supervising command, which then stops its children in the
vent-first order (`dualpam_bringup.sim_bringup.ProcessGraph.stop`): the driver, then the other
nodes, then the recorder.  Should the supervising command die without stopping them
(SIGKILL, say), the kernel sends each child SIGTERM (Linux ``PR_SET_PDEATHSIG``): the
driver then vents both PAMs and the recorder closes its bag, as on any SIGTERM.
"""
import signal
import subprocess
import time
from collections.abc import Sequence

from dualpam_drivers.process_death import sigterm_on_parent_death

__all__ = ['spawn', 'stop_processes']


def spawn(argv: Sequence[str], **popen_kwargs) -> subprocess.Popen:
    """Start `argv` as a child: its own process group, SIGTERM if this process dies.

    `popen_kwargs` go to `subprocess.Popen` (``env``, ``stdout``, ``stderr``, ``cwd``).  Call
    it from the thread that stays for the child's whole life (the main thread): the kernel
    signals the child when that thread ends.
    """
    return subprocess.Popen(list(argv), process_group=0,
                            preexec_fn=sigterm_on_parent_death, **popen_kwargs)


def stop_processes(procs: Sequence[subprocess.Popen], grace_s: float,
                   sig: int = signal.SIGINT) -> list[subprocess.Popen]:
    """Send `sig` to each running process of `procs`, wait up to `grace_s` [s] for all, then
    SIGKILL those still running; returns the killed ones."""
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(sig)
    deadline = time.monotonic() + grace_s
    killed = []
    for proc in procs:
        try:
            proc.wait(timeout=max(deadline - time.monotonic(), 0.0))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            killed.append(proc)
    return killed
