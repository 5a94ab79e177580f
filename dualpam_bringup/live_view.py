"""``--foxglove [HOST:]PORT`` of ``dualpam sim``, ``main`` and ``rig``: the Foxglove live view.

The view is the ``foxglove_bridge`` node (`dualpam_drivers.nodes.foxglove_bridge`) in a process
of its own beside the graph, off its critical path: at a lower priority (`NICENESS`), started
before the graph, stopped after it, and the run goes on should it die.  The port is checked
before anything starts: one line and exit code 2 when it is taken (doc/foxglove.md).
"""
import argparse
import contextlib
import os
import sys
from collections.abc import Iterator, Sequence

from dualpam_bringup.graph.child_processes import spawn, stop_processes
from dualpam_bringup.node_table import NODES
from dualpam_drivers.errors import CommandError
from dualpam_drivers.foxglove_view import check_port_free, endpoint

__all__ = ['NICENESS', 'STOP_GRACE_S', 'add_foxglove_option', 'bridge_command', 'check_foxglove',
           'live_view']

#: How long the bridge gets to stop after SIGINT before it is killed, s.
STOP_GRACE_S = 5.0
#: The bridge's nice value: on a loaded machine the graph's nodes get the CPU first.
NICENESS = 10


def _endpoint(text: str) -> tuple[str, int]:
    try:
        return endpoint(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc


def add_foxglove_option(parser: argparse.ArgumentParser) -> None:
    """``--foxglove [HOST:]PORT`` (default: no live view)."""
    parser.add_argument('--foxglove', type=_endpoint, default=None, metavar='[HOST:]PORT',
                        help='serve the running graph to Foxglove over WebSocket on PORT '
                             '(host 127.0.0.1 unless given; 0.0.0.0 opens it to the network): '
                             'topics, tracking error, live tuning (doc/foxglove.md)')


def check_foxglove(where: tuple[str, int] | None) -> None:
    """Refuse (`CommandError`) a ``--foxglove`` endpoint a server cannot listen on."""
    if where is None:
        return
    try:
        check_port_free(*where)
    except OSError as exc:
        raise CommandError(f'--foxglove: {exc}') from exc


def bridge_command(where: tuple[str, int], namespace: str, log_args: Sequence[str] = ()) -> list:
    """argv of the bridge of the graph in `namespace`, serving on `where` (host, port)."""
    host, port = where
    ns = [] if namespace == '/' else ['-r', f'__ns:={namespace}']
    return ['nice', '-n', str(NICENESS), sys.executable, '-m', 'dualpam_drivers.ros.executable',
            NODES['foxglove_bridge'][0], '--ros-args', '-p', f'host:={host}', '-p',
            f'port:={port}', *ns, *log_args]


@contextlib.contextmanager
def live_view(where: tuple[str, int] | None, namespace: str, log_args: Sequence[str] = (),
              env: dict | None = None) -> Iterator[None]:
    """The bridge's process for the block (none for `where` None), stopped after it."""
    if where is None:
        yield
        return
    proc = spawn(bridge_command(where, namespace, log_args),
                 env={**os.environ, **(env or {})})
    try:
        yield
    finally:
        stop_processes([proc], STOP_GRACE_S)
