"""What the Foxglove live view serves beside the graph's topics, and its settings (pure).

The ``foxglove_bridge`` node (`dualpam_drivers.nodes.foxglove_bridge`) forwards the graph's
topics unchanged (CDR bytes, ``ros2msg`` schemas) and adds what is no topic of the graph: the
tracking error e = theta_d - theta in deg (`TrackingError`, the angle and its reference paired
by stamp) on `ERROR_CHANNEL`.  K_P(k)/K_P(0) is the ``kp_amplification`` entry of
``/pam_{a,b}/kp``, which the loops publish while someone subscribes (the bridge does).

Live tuning names a parameter ``<node>.<name>`` (``/pam_a/position_loop.kp0_kpa_per_deg``),
as ROS's own foxglove_bridge does; `TUNED_NODES` are the nodes whose parameters are served.
This module also parses ``--foxglove [HOST:]PORT`` and checks that the port is free.
"""
import errno
import math
import re
import socket
import struct
from collections import OrderedDict
from dataclasses import dataclass

from dualpam_drivers.parameters import ParamSpec
from dualpam_drivers.topics import (
    ANALOG_INPUTS,
    DOMAIN_TOPICS,
    JOINT_STATES,
    REFERENCE,
    SIDES,
    graph_topics_regex,
    in_graph,
    namespace,
)

__all__ = ['BRIDGE_PARAMS', 'BridgeOptions', 'DEFAULT_HOST', 'ERROR_CHANNEL', 'ERROR_NAME',
           'TUNED_NODES', 'TrackingError', 'bridged_topics_regex', 'check_port_free', 'endpoint',
           'error_message', 'parameter_key', 'split_parameter_key', 'tuned_nodes']

#: The host the server binds to unless the user names another (this machine only).
DEFAULT_HOST = '127.0.0.1'
#: The Foxglove channel of the tracking error, in the graph's namespace (JointState
#: ``tracking_error_deg``: e = theta_d - theta in deg, stamped with the sample).
ERROR_CHANNEL = '/foxglove/tracking_error'
#: The one joint name of an `ERROR_CHANNEL` message.
ERROR_NAME = 'tracking_error_deg'
#: The nodes whose parameters the view serves, relative to the graph's namespace.
TUNED_NODES = tuple(f'{namespace(side)}/{loop}' for side in SIDES
                    for loop in ('position_loop', 'pressure_loop'))
#: How many samples of one input wait for the other one's (2 s at 500 Hz).
_PENDING = 1000

#: The bridge node's parameters (read-only: fixed for the node's life).
BRIDGE_PARAMS = (
    ParamSpec('host', DEFAULT_HOST, 'address the Foxglove WebSocket server binds to',
              read_only=True),
    ParamSpec('port', 8765, 'TCP port of the Foxglove WebSocket server (0: a free one)',
              minimum=0, maximum=65535, read_only=True),
    ParamSpec('discovery_period_s', 0.5, 'period of the search for new topics and nodes, s',
              minimum=0.05, maximum=10.0, read_only=True),
    ParamSpec('drain_period_s', 0.01, 'period of the pass that forwards waiting messages, s',
              minimum=0.001, maximum=0.5, read_only=True),
    ParamSpec('request_timeout_s', 2.0, "longest wait for a node's parameter service, s",
              minimum=0.1, maximum=30.0, read_only=True),
)


@dataclass(frozen=True)
class BridgeOptions:
    """The bridge node's settings (`BRIDGE_PARAMS`)."""

    host: str = DEFAULT_HOST
    port: int = 8765
    discovery_period_s: float = 0.5
    drain_period_s: float = 0.01
    request_timeout_s: float = 2.0

    def __post_init__(self):
        if not self.host:
            raise ValueError('host must not be empty')

    @classmethod
    def from_parameters(cls, values: dict) -> 'BridgeOptions':
        return cls(**{s.name: values[s.name] for s in BRIDGE_PARAMS})


def endpoint(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` as ``(host, port)`` (host `DEFAULT_HOST` if not given); ValueError with
    the reason for anything else (a port outside 1-65535, an empty host)."""
    host, sep, port = text.rpartition(':')
    if sep and not host:
        raise ValueError(f'{text!r}: the host before ":" is empty (give [HOST:]PORT)')
    host = host.strip('[]') if sep else DEFAULT_HOST
    if not re.fullmatch(r'[0-9]+', port) or not 1 <= int(port) <= 65535:
        raise ValueError(f'{text!r}: the port must be a number from 1 to 65535 '
                         '(give [HOST:]PORT)')
    return host, int(port)


def check_port_free(host: str, port: int) -> None:
    """Raise OSError with a one-line reason if a server cannot listen on `host`:`port` (in
    use, or an address this machine does not have)."""
    family = socket.AF_INET6 if ':' in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)    # as the server binds
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise OSError(f'port {port} on {host} is in use (choose another, or stop '
                              'what listens there)') from exc
            raise OSError(f'cannot listen on {host}:{port}: {exc.strerror or exc}') from exc


def bridged_topics_regex(graph_ns: str) -> str:
    """``re.search`` pattern of the topics the view forwards: the graph's own (what its
    recorder records), without the domain's `DOMAIN_TOPICS` and without the simulated
    `ANALOG_INPUTS`: the plant counts that topic's subscribers to start (the driver and the
    recorder), and its volts are /joint_states and the pressures in SI."""
    pattern = graph_topics_regex(graph_ns)
    for topic in DOMAIN_TOPICS:
        pattern = pattern.replace('|' + re.escape(topic), '')
    return f'(?!{re.escape(in_graph(graph_ns, ANALOG_INPUTS))}$){pattern}'



def tuned_nodes(graph_ns: str) -> tuple[str, ...]:
    """Full names of the nodes whose parameters the view serves, in graph `graph_ns`."""
    return tuple(in_graph(graph_ns, node) for node in TUNED_NODES)


def parameter_key(node: str, name: str) -> str:
    """The view's name of parameter `name` of node `node`: ``<node>.<name>``."""
    return f'{node}.{name}'


def split_parameter_key(key: str, nodes: tuple[str, ...]) -> tuple[str, str]:
    """``(node, name)`` of a view's parameter name; ValueError if it names none of `nodes`."""
    node, dot, name = key.partition('.')
    if not dot or not name or node not in nodes:
        raise ValueError(f'{key!r} is no parameter of {", ".join(nodes)} '
                         '(names are <node>.<parameter>)')
    return node, name


class TrackingError:
    """e = theta_d - theta in deg, sample by sample: the angle and its reference (rad) paired
    by stamp (ns), whichever comes first; an input without its partner waits for up to
    `_PENDING` samples."""

    def __init__(self) -> None:
        self._waiting = (OrderedDict(), OrderedDict())    # theta, theta_d by stamp

    def put(self, slot: int, stamp_ns: int, value_rad: float) -> float | None:
        """Store theta (`slot` 0) or theta_d (1) of sample `stamp_ns`; returns e in deg once
        both are there, else None."""
        other = self._waiting[1 - slot]
        partner = other.pop(stamp_ns, None)
        if partner is None:
            mine = self._waiting[slot]
            mine[stamp_ns] = value_rad
            if len(mine) > _PENDING:
                mine.popitem(last=False)
            return None
        theta, theta_d = (value_rad, partner) if slot == 0 else (partner, value_rad)
        return math.degrees(theta_d - theta)

    @staticmethod
    def slot(topic: str, graph_ns: str) -> int | None:
        """0 for the graph's angle topic, 1 for its reference, None for any other."""
        return {in_graph(graph_ns, JOINT_STATES): 0,
                in_graph(graph_ns, REFERENCE): 1}.get(topic)


def _align(buf: bytearray, n: int) -> None:
    buf += b'\0' * (-len(buf) % n)


def _string(buf: bytearray, text: str) -> None:
    data = text.encode()
    _align(buf, 4)
    buf += struct.pack('<I', len(data) + 1) + data + b'\0'


def error_message(stamp_ns: int, frame_id: str, error_deg: float) -> bytes:
    """The CDR bytes (little endian) of the `ERROR_CHANNEL` message of one sample: a
    sensor_msgs/JointState stamped `stamp_ns` [ns], one joint `ERROR_NAME` whose position is
    `error_deg` [deg], no velocity or effort."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    body = bytearray(struct.pack('<iI', sec, nanosec))
    _string(body, frame_id)
    _align(body, 4)
    body += struct.pack('<I', 1)
    _string(body, ERROR_NAME)
    _align(body, 4)
    body += struct.pack('<I', 1)
    _align(body, 8)
    body += struct.pack('<d', error_deg)
    body += struct.pack('<II', 0, 0)             # velocity, effort: empty
    return b'\x00\x01\x00\x00' + bytes(body)
