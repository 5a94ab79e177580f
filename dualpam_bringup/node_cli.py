"""Run one dualpam node in this environment, as ``ros2 run dualpam <exe>`` does on a ROS install.

``dualpam node <exe> [--ros-args ...]``: `exe` is one of the package's node executables (the
node table, `dualpam_bringup.node_table.NODES`: plant, daq_driver, reference, position_loop,
pressure_loop, recorder, player); everything after it goes to the node unchanged
(``--ros-args -r __ns:=/pam_a --params-file config/dualpam.yaml -p method:=pid``).  The node
runs until SIGINT/SIGTERM.
"""
import argparse

from dualpam_bringup.node_table import NODES
from dualpam_drivers.errors import CommandError
from dualpam_drivers.ros.executable import run_module

__all__ = ['run_node']


def run_node(exe: str, ros_args: list) -> int:
    """Run node executable `exe` with `ros_args` (``--ros-args ...``); returns its exit code."""
    if exe not in NODES:
        raise CommandError(f"unknown executable '{exe}' (known: {', '.join(sorted(NODES))})")
    try:
        return int(run_module(NODES[exe][0], [exe, *ros_args]) or 0)
    except SystemExit as exc:
        return int(exc.code or 0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam node``."""
    parser.add_argument('exe', help=f"node executable ({', '.join(NODES)})")
    parser.add_argument('ros_args', nargs=argparse.REMAINDER,
                        help='passed to the node unchanged, e.g. --ros-args -p seed:=3')


def run(args) -> int:
    """``dualpam node``."""
    return run_node(args.exe, list(args.ros_args))
