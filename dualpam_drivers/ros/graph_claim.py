"""One graph per DDS domain and namespace: a command claims them before it starts a graph.

Two graphs in one domain and namespace answer each other's samples and command each other's
valves (each driver then vents and resumes dozens of times a second).  Their identities keep a
foreign sample out of a loop (`dualpam_drivers.sampling.graph_membership`), but only one graph
can own the names.  So ``dualpam sim``, ``dualpam main`` and ``dualpam rig`` `claim` the
domain and namespace first, and refuse with one line naming them and the way out (another
``--namespace``, another ``ROS_DOMAIN_ID``) before they start anything:

- on this machine, a lock file per domain and namespace (`CLAIM_DIR`), held by the command for
  its whole run (the kernel lets go of it when the command ends, however it ends): a second
  command is refused at once, even while the first one's nodes are still starting;
- in the whole discovery range, `running_graph`: a probe node listens for `DISCOVERY_WAIT_S`
  for a DAQ driver in the namespace (its node, or its latched ``daq_driver/graph_id``), which
  also finds a graph started by hand (``ros2 run``, ``ros2 launch``) or on another machine.

The ``player`` asks `running_graph` before it publishes into a namespace.  Discovery reaches
as far as the process's discovery range (``ROS_AUTOMATIC_DISCOVERY_RANGE``): with
``LOCALHOST`` only this machine's graphs are seen, which is also all they can reach.
"""
import fcntl
import os
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from dualpam_drivers.errors import CommandError
from dualpam_drivers.ros import dds_transport, wire
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.topics import DRIVER_GRAPH_ID, in_graph

__all__ = ['CLAIM_DIR', 'DISCOVERY_WAIT_S', 'GraphClaim', 'RunningGraph', 'claim', 'domain_id',
           'driver_namespaces', 'running_graph', 'taken_line']

#: Where the claims of this machine's graphs are (one lock file per domain and namespace;
#: shared by every user, as the DDS domain is).
CLAIM_DIR = Path('/tmp/dualpam-graphs')

#: How long the probe listens for a running graph, s (participants on one machine meet
#: within about 0.1-0.5 s; a loaded machine is given more).
DISCOVERY_WAIT_S = 1.5
_DRIVER = 'daq_driver'


@dataclass(frozen=True)
class RunningGraph:
    """A graph found running: its driver's full name and its identity ('' if not heard)."""

    driver: str
    graph_id: str


def domain_id() -> int:
    """The DDS domain of this process (``ROS_DOMAIN_ID``, default 0)."""
    text = os.environ.get('ROS_DOMAIN_ID', '').strip()
    return int(text) if text.isdigit() else 0


def driver_namespaces(node: Node) -> dict[str, str]:
    """``{namespace: driver's full name}`` of every DAQ driver in `node`'s view of the graph
    (rmw's discovery cache: as complete as the time since `node` was made allows)."""
    return {ns: ns.rstrip('/') + '/' + _DRIVER
            for name, ns in node.get_node_names_and_namespaces() if name == _DRIVER}


def running_graph(namespace: str, wait_s: float = DISCOVERY_WAIT_S) -> RunningGraph | None:
    """The graph running in `namespace` of this domain, if any: a DAQ driver found there within
    `wait_s` [s] (its node in the graph, or its graph_id announcement), else None."""
    context = rclpy.Context()
    dds_transport.select()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = rclpy.create_node('dualpam_graph_probe', context=context,
                                 start_parameter_services=False, enable_rosout=False)
        heard = []
        node.create_subscription(String, in_graph(namespace, DRIVER_GRAPH_ID),
                                 lambda m: heard.append(m.data), wire.ARMING_QOS)
        driver = namespace.rstrip('/') + '/' + _DRIVER
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = time.monotonic() + wait_s
        try:
            while time.monotonic() < end and not heard:
                executor.spin_once(timeout_sec=0.05)
        finally:
            executor.shutdown(timeout_sec=0)
        if heard:
            return RunningGraph(driver, heard[0])
        if namespace in driver_namespaces(node):
            return RunningGraph(driver, '')
        return None
    finally:
        if node is not None:
            destroy_nodes([node])
        rclpy.try_shutdown(context=context)


def taken_line(namespace: str, holder: str, what: str,
               way_out: str = 'choose another namespace (--namespace NAME)') -> str:
    """The one line that refuses `what` in `namespace`, taken by `holder`; `way_out` says
    how to choose another namespace."""
    return (f"ROS_DOMAIN_ID {domain_id()}, namespace {namespace} is taken by {holder}; {what} "
            f"there would answer its samples: stop it, or {way_out} or domain "
            "(ROS_DOMAIN_ID=N)")


class GraphClaim:
    """This command's claim of a domain and namespace: a held lock file; `release` (or the
    command's end) lets go of it."""

    def __init__(self, fd: int) -> None:
        self._fd = fd

    def release(self) -> None:
        """Let go of the claim (idempotent)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> 'GraphClaim':
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _claim_file(namespace: str) -> Path:
    name = namespace.strip('/').replace('/', '.') or '_root'
    return CLAIM_DIR / f'domain{domain_id()}-{name}.lock'


def _lock(path: Path) -> int | None:
    """An fd holding `path`'s exclusive lock, or None if another process holds it."""
    try:
        CLAIM_DIR.mkdir()
        CLAIM_DIR.chmod(0o1777)          # every user's graphs share the domain
    except FileExistsError:
        pass
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    if os.fstat(fd).st_uid == os.getuid():
        os.fchmod(fd, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()}\n'.encode())
    return fd


def _holder(path: Path) -> str:
    try:
        pid = path.read_text(encoding='utf-8').strip()
    except OSError:
        pid = ''
    return f'a graph started on this machine (process {pid})' if pid else \
        'a graph started on this machine'


def claim(namespace: str, what: str = 'a graph',
          wait_s: float = DISCOVERY_WAIT_S) -> GraphClaim:
    """Claim `namespace` of this domain for a graph (`what` names it in the refusal).

    Raises
    ------
    CommandError
        One line (`taken_line`) when a command of this machine holds the claim, or a graph
        runs there (`running_graph`); nothing is left claimed.
    """
    path = _claim_file(namespace)
    try:
        fd = _lock(path)
    except OSError as exc:
        raise CommandError(f'cannot claim namespace {namespace} of ROS_DOMAIN_ID '
                           f'{domain_id()} in {CLAIM_DIR}: {exc.strerror}') from None
    if fd is None:
        raise CommandError(taken_line(namespace, _holder(path), what))
    held = GraphClaim(fd)
    try:
        found = running_graph(namespace, wait_s)
    except BaseException:
        held.release()
        raise
    if found is not None:
        held.release()
        ident = f', graph_id {found.graph_id}' if found.graph_id else ''
        raise CommandError(taken_line(namespace, f'a running graph (its driver '
                                                 f'{found.driver}{ident})', what))
    return held
