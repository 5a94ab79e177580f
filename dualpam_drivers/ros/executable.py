"""Run a node executable so that SIGINT, SIGTERM and SIGHUP end it cleanly at any moment.

`run_module` catches the stop signals (`stop_signals.stop_request`) before it imports the node
module (rclpy and numpy take a few hundred ms to import: a signal then used to end the process
with a traceback or a -2/-15 exit code), runs the module's ``main(argv)``, and ignores them
once that has returned, so a late second signal cannot kill the finalising interpreter.
Started by ``ros2 run``, the process also gets SIGTERM when ``ros2 run`` dies
(`parent_death.follow_ros2_run`).

Only the interpreter's own start-up (about 25 ms from exec here, before the console script's
first line runs) is left to the default dispositions: no Python code can act earlier.

The console scripts of the package call it (`dualpam_bringup.node_table`); from a shell::

    python -m dualpam_drivers.ros.executable dualpam_control.nodes.reference --ros-args ...

No rclpy here: this module is imported before rclpy is.
"""
import importlib
import sys
from collections.abc import Callable, Sequence

from dualpam_drivers.ros.parent_death import follow_ros2_run
from dualpam_drivers.ros.stop_signals import ignore_stop_signals, stop_request

__all__ = ['run_main', 'run_module']


def run_main(main: Callable[[list | None], object], argv: Sequence[str] | None = None) -> object:
    """Call ``main(argv)`` with the stop signals caught, then ignore them; returns its result.

    `argv` is a full command line (``argv[0]`` the program); None: ``sys.argv``.  A
    ``SystemExit`` raised by `main` passes through (after the signals are ignored).
    """
    stop_request()
    follow_ros2_run()
    try:
        return main(None if argv is None else list(argv))
    finally:
        ignore_stop_signals()


def run_module(module: str, argv: Sequence[str] | None = None) -> object:
    """Catch the stop signals, import node module `module` and run its ``main(argv)``."""
    stop_request()
    return run_main(lambda args: importlib.import_module(module).main(args), argv)


if __name__ == '__main__':
    if len(sys.argv) < 2 or sys.argv[1].startswith('-'):
        print('usage: python -m dualpam_drivers.ros.executable MODULE [--ros-args ...]',
              file=sys.stderr)
        raise SystemExit(2)
    raise SystemExit(run_module(sys.argv[1], sys.argv[1:]))
