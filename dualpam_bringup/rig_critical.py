"""The rig's critical process: the DAQ driver and both pressure loops composed on one executor.

The 500 Hz path sample -> pressure loop -> valve command stays in one process (no DDS hop
between processes on it).  Before rclpy is imported, the process asks for SCHED_FIFO at
``--rt-priority`` and locks its memory (``mlockall``); where that is not permitted it says so
in one warning line and runs with normal scheduling (doc/rig.md, "Real-time scheduling").
Every thread started later (the executor's, DDS's, libcaio's callback thread) inherits the
policy.  ``--rt-priority 0`` asks for neither.

Memory is locked only when the locked-memory limit is unlimited (or the process is root):
with a finite limit, ``MCL_FUTURE`` would make a later allocation beyond it fail inside the
loop instead of at the start.

Run by `dualpam rig` (`rig_bringup`) as::

    python -m dualpam_drivers.ros.executable dualpam_bringup.rig_critical \\
        [--rt-priority N] [--namespace NS] --ros-args --params-file ... -p ...

The nodes close in reverse start order: the driver, started last, vents first.  At import
this module loads only the standard library and `fifo_priority` (a launch file imports
`MODULE`).
"""
import argparse
import ctypes
import os
import resource
import sys

from dualpam_bringup.graph.fifo_priority import rt_priority

__all__ = ['DEFAULT_RT_PRIORITY', 'MCL_CURRENT', 'MCL_FUTURE', 'MODULE', 'PROG',
           'SWITCH_INTERVAL_S', 'main', 'realtime']

PROG = 'dualpam rig'
#: This module (what the bring-up and launch/rig.launch.py run with ``python -m``).
MODULE = 'dualpam_bringup.rig_critical'
#: SCHED_FIFO priority of this process by default: below the kernel's interrupt threads (50).
DEFAULT_RT_PRIORITY = 40
#: The interpreter's thread switch interval here, s (Python's default: 5 ms).  libcaio's
#: callback thread and the executor's share the GIL: with the default, a sample could wait
#: up to 5 ms for the GIL while the executor runs, more than two sample periods.
SWITCH_INTERVAL_S = 2e-4
#: ``mlockall`` flags (Linux).
MCL_CURRENT = 1
MCL_FUTURE = 2


def realtime(priority: int) -> str | None:
    """Ask for SCHED_FIFO at `priority` (1-99) and lock all memory; None when both were
    granted (or `priority` is 0: neither asked for), else the one warning line saying what was
    not (and the process goes on)."""
    if priority <= 0:
        return None
    missing = []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, ValueError) as exc:
        missing.append(f'SCHED_FIFO {priority} ({getattr(exc, "strerror", None) or exc})')
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft != resource.RLIM_INFINITY and os.geteuid() != 0:
        missing.append(f'mlockall (locked-memory limit {soft // 1024} KiB, not unlimited)')
    else:
        libc = ctypes.CDLL(None, use_errno=True)   # libc's symbols, loaded already
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            missing.append(f'mlockall ({os.strerror(ctypes.get_errno())})')
    if not missing:
        return None
    return (f'{PROG}: warning: not permitted: {", ".join(missing)}; the driver and pressure '
            'loops run with normal scheduling (doc/rig.md, "Real-time scheduling")')


def main(argv: list[str] | None = None) -> int:
    """Run the driver and both pressure loops (``argv[0]`` the program, then the options and
    ``--ros-args ...``); returns the exit code."""
    argv = list(sys.argv if argv is None else argv)
    cut = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    parser = argparse.ArgumentParser(prog='rig_critical')
    parser.add_argument('--rt-priority', type=rt_priority, default=0, metavar='N',
                        help='SCHED_FIFO priority 1-99, with mlockall (0: neither)')
    parser.add_argument('--namespace', default='/', metavar='NS',
                        help="the graph's namespace (absolute), pushed onto every node")
    args = parser.parse_args(argv[1:cut])
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    warning = realtime(args.rt_priority)
    if warning is not None:
        print(warning, file=sys.stderr, flush=True)
    # only now: rclpy and the middleware start their threads under the policy just set
    from dualpam_control.nodes.pressure_loop import PressureLoopNode
    from dualpam_drivers.nodes.daq_driver import DaqDriverNode
    from dualpam_drivers.ros.runtime import run_nodes
    from dualpam_drivers.topics import check_namespace, push_namespace
    try:
        graph_ns = check_namespace(args.namespace)
    except ValueError as exc:
        parser.error(str(exc))
    factories = [lambda ctx, ns=push_namespace(graph_ns, ns): PressureLoopNode(context=ctx,
                                                                              namespace=ns)
                 for ns in ('/pam_a', '/pam_b')]
    factories.append(lambda ctx: DaqDriverNode(context=ctx, namespace=graph_ns))
    return run_nodes(factories, [argv[0]] + argv[cut:], prog=PROG)
