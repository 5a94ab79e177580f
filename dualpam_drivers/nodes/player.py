"""The ``player`` node: replay a bag on its topics with the recorded timing (``ros2 bag play``).

``ros2 run dualpam player --ros-args -p bag:=runs/my_run -p rate:=2.0`` publishes every
recorded message on its topic, as the recorded serialized bytes, with the recorded QoS, at its
recorded receive time scaled by ``rate``; options: start offset, loop, topic filter, /clock.

Timing: message i is due at ``t0 + (log_time_i - bag_start - start_offset) / rate`` on the
monotonic clock; the loop sleeps until the next due time and then publishes everything due,
so a late wake-up publishes a burst rather than drifting.

Where it publishes: each recorded topic relative to the player's own namespace
(``/joint_states`` of the bag on ``/replay/joint_states`` with ``--ros-args -r
__ns:=/replay``; in the root namespace, the recorded names), after the node's remapping rules
(``-r /joint_states:=/replay/joint_states``).  A replay that would land on the topics of a
running graph (a DAQ driver in that namespace, found by discovery before the first message)
is refused with one line that names the graph and how to choose another namespace: a bag's
samples must never reach a live rig's loops.  What it replays is foreign to any live graph
all the same: every message with a ``std_msgs/Header`` carries the player's own identity
(``replay-<16 hex digits>``) in ``header.frame_id``, in place of the recording graph's
(`dualpam_drivers.sampling.graph_membership`).
"""
import dataclasses
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence

import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from dualpam_drivers.bags.reader import BagError, open_bag
from dualpam_drivers.bags.record_options import split_names
from dualpam_drivers.errors import CommandError
from dualpam_drivers.parameters import ParamSpec
from dualpam_drivers.ros.bag_messages import message_class
from dualpam_drivers.ros.graph_claim import DISCOVERY_WAIT_S, driver_namespaces, taken_line
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import run_self_looping_node
from dualpam_drivers.sampling.graph_membership import draw_graph_id
from dualpam_drivers.topics import PARAMETER_EVENTS, graph_topics_regex

__all__ = ['PLAY_PARAMS', 'PlayOptions', 'Player', 'PlayerNode', 'REPLAY_PREFIX', 'main', 'play',
           'playback_qos']

#: The start of a player's graph identity (a drawn one follows): never a live graph's.
REPLAY_PREFIX = 'replay-'

_SERVICE_PERIOD_S = 0.1
_COMPATIBILITY = ('reliability', 'durability', 'deadline', 'liveliness',
                  'liveliness_lease_duration')


@dataclasses.dataclass(frozen=True)
class PlayOptions:
    """What to play and how; validated on construction.

    Attributes
    ----------
    bag : str
        Bag directory or .mcap file.
    rate : float
        Playback speed factor (2.0 = twice as fast).
    start_offset_s : float
        Skip this much of the bag's beginning, s of bag time.
    loop : bool
        Start over at the end.
    topics : tuple of str
        Play only these topics (all when empty).
    clock_hz : float
        Publish ``clock`` (bag time; ``/clock`` in the root namespace) at this rate, Hz;
        0 = no clock.
    delay_s : float
        Wait this long after creating the publishers before the first message, s (lets
        subscribers connect).
    """

    bag: str = ''
    rate: float = 1.0
    start_offset_s: float = 0.0
    loop: bool = False
    topics: tuple = ()
    clock_hz: float = 0.0
    delay_s: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, 'topics', tuple(self.topics))
        if not self.bag:
            raise ValueError('bag is required (the bag directory or .mcap file to play)')
        for spec in PLAY_PARAMS:
            if spec.name not in ('topics',):
                spec.check(getattr(self, spec.name))

    def as_parameters(self) -> list[Parameter]:
        """These options as node parameter overrides."""
        values = dataclasses.asdict(self)
        values['topics'] = ','.join(self.topics)
        return [Parameter(s.name, value=values[s.name]) for s in PLAY_PARAMS]

    @classmethod
    def from_parameters(cls, values: Mapping[str, object]) -> 'PlayOptions':
        """Build from the node's parameter values (a comma separated string for topics)."""
        values = dict(values)
        values['topics'] = split_names(values['topics'])
        return cls(**values)


#: The player's parameters: read-only (they fix the playback at start-up).
PLAY_PARAMS = (
    ParamSpec('bag', '', 'bag directory or .mcap file to play', read_only=True),
    ParamSpec('rate', 1.0, 'playback speed factor (2.0 = twice as fast)', minimum=1e-3,
              maximum=1000.0, read_only=True),
    ParamSpec('start_offset_s', 0.0, "skip this much of the bag's start, s", minimum=0.0,
              maximum=1e7, read_only=True),
    ParamSpec('loop', False, 'start over at the end', read_only=True),
    ParamSpec('topics', '', "topics to play, comma separated ('' = all)", read_only=True),
    ParamSpec('clock_hz', 0.0, 'publish /clock with the bag time at this rate, Hz (0 = off)',
              minimum=0.0, maximum=10000.0, read_only=True),
    ParamSpec('delay_s', 0.5, 'wait after creating publishers before playing, s', minimum=0.0,
              maximum=60.0, read_only=True),
)


def _policy(enum: type, name: object, default: object) -> object:
    try:
        return enum[str(name).upper()]
    except KeyError:
        return default


def _duration(value: Mapping[str, int]) -> Duration:
    return Duration(seconds=int(value['sec']), nanoseconds=int(value['nsec']))


def playback_qos(offered: Sequence[Mapping]) -> QoSProfile:
    """Publisher QoS from the recorded offers (rosbag2's rule).

    If every recorded publisher offered the same compatibility policies (reliability,
    durability, deadline, liveliness), offer those with keep-last 10; otherwise rosbag2's
    default offer, reliable volatile keep-last 10.
    """
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10)
    if not all(isinstance(p, Mapping) for p in offered):
        return qos                # a foreign bag's offers that are not profiles
    if not offered or any(
            {k: p.get(k) for k in _COMPATIBILITY} != {k: offered[0].get(k) for k in _COMPATIBILITY}
            for p in offered):
        return qos
    first = offered[0]
    try:
        qos.reliability = _policy(ReliabilityPolicy, first['reliability'], qos.reliability)
        qos.durability = _policy(DurabilityPolicy, first['durability'], qos.durability)
        qos.liveliness = _policy(LivelinessPolicy, first['liveliness'], qos.liveliness)
        qos.deadline = _duration(first['deadline'])
        qos.liveliness_lease_duration = _duration(first['liveliness_lease_duration'])
    except (KeyError, TypeError, ValueError, OverflowError):
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10)
    return qos


class Player:
    """Publishes one bag's messages on a node; :meth:`play_once` plays it one time.

    Parameters
    ----------
    node : rclpy.node.Node
    options : PlayOptions
    idle : callable, optional
        Called without arguments at most every 0.1 s while waiting for a message with more
        than 2 ms to spare; the node serves its parameter services there.
    """

    def __init__(self, node: Node, options: PlayOptions,
                 idle: Callable[[], None] | None = None) -> None:
        self.node = node
        self.options = options
        self._idle = idle
        self.bag = open_bag(options.bag)
        wanted = set(options.topics) or set(self.bag.topics)
        missing = wanted - set(self.bag.topics)
        if missing:
            self.bag.close()
            raise BagError(f'{options.bag}: no topic {", ".join(sorted(missing))} in the bag')
        self.graph_id = REPLAY_PREFIX + draw_graph_id()
        self._publishers = {}
        self._restamped = {}             # topic -> message class, for those with a Header
        for name in sorted(wanted):
            topic = self.bag.topics[name]
            try:
                msg_type = message_class(topic.type)
            except BagError as exc:
                self.bag.close()
                raise BagError(f'{options.bag}: topic {name}: {exc}') from None
            self._publishers[name] = node.create_publisher(
                msg_type, name.lstrip('/'), playback_qos(list(topic.offered_qos_profiles)))
            if msg_type.get_fields_and_field_types().get('header') == 'std_msgs/Header':
                self._restamped[name] = msg_type
        self._clock_pub = (node.create_publisher(Clock, 'clock', 10)
                           if options.clock_hz > 0 else None)
        self.published = {name: 0 for name in self._publishers}
        self.skipped: dict[str, int] = {}    #: damaged messages not replayed, per topic
        self._next_idle_ns = 0

    def sleep_until(self, due_ns: int) -> None:
        """Sleep until monotonic time `due_ns` (ns), serving the node's services meanwhile."""
        while True:
            now = time.monotonic_ns()
            left = (due_ns - now) / 1e9
            if left <= 0:
                return
            if self._idle is not None and left > 0.002 and now >= self._next_idle_ns:
                self._next_idle_ns = now + int(_SERVICE_PERIOD_S * 1e9)
                self._idle()
                continue
            time.sleep(left)

    def _publish_clock(self, bag_ns: float) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self._clock_pub.publish(msg)

    def play_once(self, should_stop: Callable[[], bool] = lambda: False) -> bool:
        """Play the bag one time; returns False if stopped early."""
        opts = self.options
        offset_ns = int(round(opts.start_offset_s * 1e9))
        first_ns = self.bag.start_ns + offset_ns
        t0 = time.monotonic_ns()
        clock_step = int(1e9 / opts.clock_hz) if self._clock_pub else None
        next_clock = t0
        for raw in self.bag.messages(topics=list(self._publishers), start_ns=first_ns):
            due = t0 + int((raw.log_time_ns - first_ns) / opts.rate)
            while clock_step is not None and next_clock <= due:
                self.sleep_until(next_clock)
                self._publish_clock(first_ns + (next_clock - t0) * opts.rate)
                next_clock += clock_step
            self.sleep_until(due)
            if should_stop() or not self.node.context.ok():
                return False
            msg_type = self._restamped.get(raw.topic)
            if msg_type is None:
                self._publishers[raw.topic].publish(raw.data)
            else:                        # foreign to every live graph: the player's identity
                msg = self._decoded(raw, msg_type)
                if msg is None:
                    continue
                msg.header.frame_id = self.graph_id
                self._publishers[raw.topic].publish(msg)
            self.published[raw.topic] += 1
        return True

    def _decoded(self, raw, msg_type):
        """`raw`'s message, or None (counted in `skipped`, said once per topic) when its bytes
        do not deserialize as `msg_type`: a damaged record is not replayed."""
        try:
            return deserialize_message(raw.data, msg_type)
        except RuntimeError as exc:      # rclpy's RMWError: Fast CDR could not read it
            self.skipped[raw.topic] = self.skipped.get(raw.topic, 0) + 1
            if self.skipped[raw.topic] == 1:
                self.node.get_logger().warn(
                    f'{self.options.bag}: a message on {raw.topic} at log time '
                    f'{raw.log_time_ns} ns does not deserialize ({exc}): not replayed, nor is '
                    'any other such message of the topic')
            return None

    @property
    def destinations(self) -> dict[str, str]:
        """``{recorded topic: the topic it is published on}`` (namespace and remaps applied)."""
        return {name: pub.topic_name for name, pub in self._publishers.items()}

    def refuse_live_graphs(self) -> None:
        """Raise `CommandError` when a published topic lands among the topics of a running
        graph (a DAQ driver in its namespace, in the node's view of the graph now)."""
        live = driver_namespaces(self.node)
        for recorded, topic in sorted(self.destinations.items()):
            for ns, driver in sorted(live.items()):
                if topic != PARAMETER_EVENTS and re.search(graph_topics_regex(ns), topic):
                    raise CommandError(taken_line(
                        ns, f'a running graph (its driver {driver})',
                        f'a replay of {recorded} on {topic}',
                        'play into a namespace of its own (--ros-args -r __ns:=/replay) or '
                        'remap the topic (-r FROM:=TO)'))

    def play(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Play once, or until stopped with ``loop``."""
        while self.play_once(should_stop) and self.options.loop and not should_stop():
            pass

    def close(self) -> None:
        """Close the bag."""
        self.bag.close()


class PlayerNode(Node):
    """The ``player`` node: read-only parameters (``PLAY_PARAMS``) and the playback loop."""

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__('player', context=context, **kwargs)
        try:
            self._params = ValidatedParameters(self, PLAY_PARAMS, PlayOptions.from_parameters,
                                               lambda options: None)
            self.player = Player(self, self._params.config, idle=self._serve)
        except BaseException:
            self.destroy_node()
            raise
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)

    def _serve(self) -> None:
        self._executor.spin_once(timeout_sec=0)

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Wait for discovery (`DISCOVERY_WAIT_S`), refuse to play into a running graph, wait
        the rest of ``delay_s``, then play."""
        start = time.monotonic_ns()
        self.player.sleep_until(start + int(DISCOVERY_WAIT_S * 1e9))
        self.player.refuse_live_graphs()
        self.player.sleep_until(start + int(self.player.options.delay_s * 1e9))
        self.player.play(should_stop)

    def close(self) -> None:
        """Close bag and node."""
        try:
            self.player.close()
        finally:
            self._executor.remove_node(self)
            self._executor.shutdown(timeout_sec=0)
            self.destroy_node()


def play(options: PlayOptions, context: Context | None = None,
         should_stop: Callable[[], bool] = lambda: False, **node_options) -> dict[str, int]:
    """Play a bag in this thread with a node of its own; returns messages published per topic.
    `node_options` go to the node (``namespace``, ``cli_args`` with remapping rules)."""
    node = PlayerNode(context=context, parameter_overrides=options.as_parameters(),
                      **node_options)
    try:
        node.run(should_stop)
        return dict(node.player.published)
    finally:
        node.close()


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``ros2 run dualpam player``; `args` is a full argv (``args[0]`` the
    program name), ``sys.argv`` by default.  Exits with 0, or 2 with a one-line error."""
    raise SystemExit(_run(sys.argv if args is None else list(args)))


def _run(argv: list[str]) -> int:
    return run_self_looping_node(lambda context: PlayerNode(context=context), argv, 'player',
                                 (BagError, ValueError, rclpy.exceptions.ParameterException))

if __name__ == '__main__':
    main()
