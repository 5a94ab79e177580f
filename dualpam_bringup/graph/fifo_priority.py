"""SCHED_FIFO priorities of the ``--rt-priority`` options: their range, and the right to them.

`rt_priority` is the options' argparse type (0, normal scheduling, or the kernel's SCHED_FIFO
range, 1-99 on Linux); `check_fifo_permitted` asks ``chrt`` (util-linux, which starts the
graph's critical processes at that priority) whether this user may have it, before anything
starts.  Standard library only: `rig_critical` uses it too.
"""
import argparse
import os
import subprocess

from dualpam_drivers.errors import CommandError

__all__ = ['FIFO_MAX', 'FIFO_MIN', 'check_fifo_permitted', 'rt_priority']

#: The kernel's SCHED_FIFO priority range (1 and 99 on Linux).
FIFO_MIN = os.sched_get_priority_min(os.SCHED_FIFO)
FIFO_MAX = os.sched_get_priority_max(os.SCHED_FIFO)


def rt_priority(text: str) -> int:
    """``--rt-priority`` `text` as an int: 0 (normal scheduling) or `FIFO_MIN`-`FIFO_MAX`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value != 0 and not FIFO_MIN <= value <= FIFO_MAX:
        raise argparse.ArgumentTypeError(f'{value} is neither 0 (normal scheduling) nor a '
                                         f'SCHED_FIFO priority ({FIFO_MIN}-{FIFO_MAX})')
    return value


def check_fifo_permitted(priority: int) -> None:
    """Refuse (`CommandError`) a SCHED_FIFO `priority` this user may not run a process at
    (it needs root, CAP_SYS_NICE or an rtprio limit, ``ulimit -r``, of at least `priority`)."""
    try:
        done = subprocess.run(['chrt', '--fifo', str(priority), 'true'], capture_output=True,
                              text=True, check=False)
    except OSError as exc:
        raise CommandError(f'--rt-priority {priority}: cannot run chrt (util-linux): '
                           f'{exc.strerror}') from None
    if done.returncode != 0:
        why = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else \
            f'chrt exit code {done.returncode}'
        raise CommandError(f'--rt-priority {priority}: not permitted here ({why}); it needs '
                           "root, CAP_SYS_NICE or an rtprio limit ('ulimit -r') of at least "
                           f'{priority}; 0 runs with normal scheduling')
