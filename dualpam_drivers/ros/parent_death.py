"""A node process follows the death of the process that started it: SIGTERM from the kernel.

``ros2 run`` starts a node as its child and does not pass SIGTERM on (ros2/ros2cli#895): a
``ros2 run`` that is terminated leaves its node running with nothing supervising it, and an
orphaned DAQ driver keeps the valves where they were.  So a node started by ``ros2 run`` asks
the kernel to send it SIGTERM when its parent dies (Linux ``PR_SET_PDEATHSIG``), a stop
request like any other (`dualpam_drivers.ros.stop_signals`): the driver vents on its way out.
A node started any other way (a shell, ``nohup``, ``ros2 launch``) keeps its parent's
semantics; the supervising commands of dualpam set the same request on their children
(`dualpam_bringup.graph.child_processes`).

No rclpy here: this module is imported before rclpy is.
"""
import os
from collections.abc import Sequence

from dualpam_drivers.process_death import end_with_parent

__all__ = ['follow_ros2_run', 'is_ros2_run']


def is_ros2_run(argv: Sequence[str]) -> bool:
    """Whether the command line `argv` is ``ros2 run ...`` (``ros2`` itself, or an
    interpreter running a ``ros2`` script)."""
    argv = list(argv)
    return any(os.path.basename(a) == 'ros2' and argv[i + 1:i + 2] == ['run']
               for i, a in enumerate(argv))


def _command_line(pid: int) -> list[str]:
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            raw = f.read()
    except OSError:
        return []
    return [a.decode(errors='replace') for a in raw.split(b'\0') if a]


def follow_ros2_run() -> bool:
    """If ``ros2 run`` started this process, SIGTERM on its death; True if so.

    Call it once the stop signals are caught: a parent that died before the request was
    made is taken as dead now (this process signals itself).
    """
    parent = os.getppid()
    if not is_ros2_run(_command_line(parent)):
        return False
    end_with_parent(parent)
    return True
