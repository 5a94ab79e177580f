"""The ``recorder`` node: record the graph's topics to a rosbag2-compatible MCAP bag.

``ros2 run dualpam recorder --ros-args -p output:=runs/my_run`` records every topic (or a list,
or a regular expression) until SIGINT or SIGTERM, then closes a complete bag; with
``-p graph_only:=true`` only the dualpam graph of its own namespace (``-r __ns:=/arm1``).
``recorder --reindex BAG`` rebuilds the summary and ``metadata.yaml`` of a damaged bag, and
says so and changes nothing for an intact one (`dualpam_drivers.bags.reader.recover_bag`).

Design (why not one callback per message): at 500 Hz on ~12 topics the graph produces about
6,000 messages/s, and rclpy costs 80-300 us per executor callback, most of a core.  The
recorder therefore has no subscription callbacks at all.  Its subscriptions are raw
(serialized bytes, never deserialised) and sit in a callback group that no executor ever
dispatches; a plain loop wakes every ``drain_period_s`` (10 ms), takes every waiting message of
every subscription with repeated ``take_message(raw=True)`` in one pass and appends them to the
bag writer's in-memory chunk.  The subscription queue (``queue_depth``, 500 = 1 s at 500 Hz)
holds what arrives between passes.  Receive and publish times come from the message info the
middleware stamps on arrival, so batching does not blur them.  Graph discovery (new topics)
runs every ``discovery_period_s``; parameter services are served by a SingleThreadedExecutor
spun for zero time ten times a second.
"""
import argparse
import dataclasses
import functools
import os
import re
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence

import rclpy
from rcl_interfaces.msg import Log, ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.callback_groups import CallbackGroup
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.task import Future

from dualpam_drivers.bags.definitions import DefinitionNotFound
from dualpam_drivers.bags.reader import BagError, recover_bag
from dualpam_drivers.bags.writer import BagWriter, qos_profile
from dualpam_drivers.errors import EXIT_USAGE
from dualpam_drivers.parameters import ParamSpec
from dualpam_drivers.ros.bag_messages import message_class
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import CycleMonitor, run_self_looping_node
from dualpam_drivers.topics import (
    DOMAIN_TOPICS,
    PARAMETER_EVENTS,
    graph_topics_regex,
    node_in_graph,
    push_namespace,
)

__all__ = ['RECORD_PARAMS', 'RecordOptions', 'Recorder', 'RecorderNode', 'ParameterSnapshot',
           'default_bag_name', 'main', 'qos_to_dict', 'record', 'request_qos']

_SERVICE_PERIOD_S = 0.1


def _split(text: str) -> tuple[str, ...]:
    return tuple(t for t in re.split(r'[,\s]+', text) if t)


def _parse_custom_data(text: str) -> dict[str, str]:
    pairs = {}
    for item in _split(text):
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise ValueError(f"custom_data items are key=value, got '{item}'")
        pairs[key] = value
    return pairs


@dataclasses.dataclass(frozen=True)
class RecordOptions:
    """What and where to record; validated on construction.

    Attributes
    ----------
    output : str
        Bag directory to create ('' = ``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the cwd).
    topics : tuple of str
        Topics to record; with ``regex`` empty too, every (non-hidden) topic.
    regex : str
        Also record topics matching this Python regular expression (``re.search``).
    exclude_regex : str
        Never record topics matching this.
    duration_s : float
        Stop after this many seconds (0 = until SIGINT/SIGTERM).
    drain_period_s : float
        Period of the take-everything pass, s.
    discovery_period_s : float
        Period of graph introspection for new topics, s.
    flush_period_s : float
        Longest time data stays in memory before it is in the file, s (the crash loss bound).
    queue_depth : int
        Keep-last depth of each subscription (500 = 1 s at 500 Hz).
    compression : str
        MCAP chunk compression, 'zstd' or 'none'.
    custom_data : tuple of (str, str)
        metadata.yaml ``custom_data`` entries.
    parameters_of : tuple of str
        Nodes whose parameters are copied into ``custom_data`` (as ``<node>.<name>``) when
        they appear in the graph; ``/parameter_events`` (recorded) then carries changes.
    graph_only : bool
        Record the dualpam graph of the recorder's own namespace and nothing of a graph beside
        it: its topics (`topics.graph_topics_regex`) in place of `topics` and `regex`, of
        ``/parameter_events`` and ``/rosout`` the entries of its own nodes only
        (`topics.node_in_graph`), and its reference's parameters (`for_graph`).
    """

    output: str = ''
    topics: tuple = ()
    regex: str = ''
    exclude_regex: str = ''
    duration_s: float = 0.0
    drain_period_s: float = 0.01
    discovery_period_s: float = 0.25
    flush_period_s: float = 0.5
    queue_depth: int = 500
    compression: str = 'zstd'
    custom_data: tuple = ()
    parameters_of: tuple = ('/reference',)
    graph_only: bool = False

    def for_graph(self, namespace: str) -> 'RecordOptions':
        """These options with ``graph_only`` applied for the graph in `namespace`."""
        if not self.graph_only:
            return self
        return dataclasses.replace(self, topics=(), regex=graph_topics_regex(namespace),
                                   parameters_of=(push_namespace(namespace, '/reference'),))

    def __post_init__(self) -> None:
        for name in ('regex', 'exclude_regex'):
            try:
                re.compile(getattr(self, name))
            except re.error as exc:
                raise ValueError(f'{name} is not a valid regular expression: {exc}') from None
        object.__setattr__(self, 'topics', tuple(self.topics))
        object.__setattr__(self, 'parameters_of', tuple(
            n if n.startswith('/') else '/' + n for n in self.parameters_of))
        object.__setattr__(self, 'custom_data', tuple(dict(self.custom_data).items()))
        for spec in RECORD_PARAMS:
            if spec.name not in ('topics', 'custom_data', 'parameters_of'):
                spec.check(getattr(self, spec.name))

    def as_parameters(self) -> list[Parameter]:
        """These options as node parameter overrides."""
        values = dataclasses.asdict(self)
        values['topics'] = ','.join(self.topics)
        values['custom_data'] = ','.join(f'{k}={v}' for k, v in self.custom_data)
        values['parameters_of'] = ','.join(self.parameters_of)
        return [Parameter(name, value=values[name]) for name in (s.name for s in RECORD_PARAMS)]

    @classmethod
    def from_parameters(cls, values: Mapping[str, object]) -> 'RecordOptions':
        """Build from the node's parameter values (strings for lists)."""
        values = dict(values)
        values['topics'] = _split(values['topics'])
        values['custom_data'] = tuple(_parse_custom_data(values['custom_data']).items())
        values['parameters_of'] = _split(values['parameters_of'])
        return cls(**values)


#: The recorder's parameters: all read-only (they fix the bag at start-up).
RECORD_PARAMS = (
    ParamSpec('output', '', "bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS",
              read_only=True),
    ParamSpec('topics', '', "topics to record, comma separated; '' with regex '' = all",
              read_only=True),
    ParamSpec('regex', '', 'also record topics matching this regular expression (re.search)',
              read_only=True),
    ParamSpec('exclude_regex', '', 'never record topics matching this regular expression',
              read_only=True),
    ParamSpec('duration_s', 0.0, 'stop after this long, s (0 = until SIGINT/SIGTERM)',
              minimum=0.0, maximum=1e7, read_only=True),
    ParamSpec('drain_period_s', 0.01, 'period of the pass that takes all waiting messages, s',
              minimum=0.001, maximum=0.5, read_only=True),
    ParamSpec('discovery_period_s', 0.25, 'period of the search for new topics, s',
              minimum=0.05, maximum=60.0, read_only=True),
    ParamSpec('flush_period_s', 0.5, 'longest time data waits in memory before the file, s '
              '(what a crash can lose)', minimum=0.05, maximum=60.0, read_only=True),
    ParamSpec('queue_depth', 500, 'keep-last depth of each subscription, messages',
              minimum=1, maximum=100000, read_only=True),
    ParamSpec('compression', 'zstd', 'MCAP chunk compression', choices=('zstd', 'none'),
              read_only=True),
    ParamSpec('custom_data', '', 'metadata.yaml custom_data, comma separated key=value',
              read_only=True),
    ParamSpec('parameters_of', '/reference', 'nodes whose parameters are copied into '
              'custom_data when they appear, comma separated', read_only=True),
    ParamSpec('graph_only', False, "record the dualpam graph of the recorder's namespace "
              'only (its topics, its nodes\' /parameter_events and /rosout, its reference '
              'parameters), in place of topics, regex and parameters_of', read_only=True),
)


class _NeverDispatched(CallbackGroup):
    """A callback group rclpy's wait-set executors never run: the recorder's loop takes these
    messages itself.  (An EventsExecutor ignores callback groups; should the node be added to
    one anyway, the callback still records the message, stamped on dispatch.)"""

    def can_execute(self, entity: object) -> bool:
        return False

    def beginning_execution(self, entity: object) -> bool:
        return False

    def ending_execution(self, entity: object) -> None:
        pass


def _duration_dict(duration: Duration) -> dict[str, int]:
    sec, nsec = divmod(int(duration.nanoseconds), 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def qos_to_dict(profile: QoSProfile) -> dict:
    """An rclpy QoSProfile as the rosbag2 (metadata v9) mapping
    :func:`dualpam_drivers.bags.writer.qos_profile`."""
    return qos_profile(
        history=profile.history.name.lower(), depth=profile.depth,
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline=_duration_dict(profile.deadline), lifespan=_duration_dict(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=_duration_dict(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def request_qos(offered: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """Subscription QoS that connects to every offering publisher (rosbag2's adaptation).

    Reliable only if every publisher is reliable, transient-local only if every publisher is;
    keep-last ``depth``.
    """
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _hidden(name: str) -> bool:
    return any(part.startswith('_') for part in name.split('/') if part)


def default_bag_name(now: float | None = None) -> str:
    """rosbag2's default bag directory name, ``rosbag2_YYYY_MM_DD-HH_MM_SS`` (local time)."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))


@dataclasses.dataclass
class _Capture:
    subscription: object
    msg_type: type
    channel_id: int
    taken: int = 0
    keep: Callable[[bytes], bool] | None = None   # None: every message


def _source_node(topic: str, data: bytes) -> str:
    """The full name of the node a `DOMAIN_TOPICS` message comes from."""
    if topic == PARAMETER_EVENTS:
        return deserialize_message(data, ParameterEvent).node
    return '/' + deserialize_message(data, Log).name.replace('.', '/')   # a logger's name


def _of_graph(topic: str, graph_ns: str) -> Callable[[bytes], bool]:
    """Whether a message of domain topic `topic` comes from a node of the graph `graph_ns`."""
    def keep(data: bytes) -> bool:
        try:
            return node_in_graph(_source_node(topic, data), graph_ns)
        except RuntimeError:             # it does not deserialize: record it as it came
            return True
    return keep


class Recorder:
    """Raw subscriptions of one node drained into a :class:`BagWriter`.

    Parameters
    ----------
    node : rclpy.node.Node
        Node to subscribe and introspect the graph with.
    options : RecordOptions
        What and where to record.
    clock : callable
        Wall clock in ns for messages without a middleware receive stamp.
    """

    def __init__(self, node: Node | None, options: RecordOptions,
                 clock: Callable[[], int] = time.time_ns) -> None:
        self.node = node
        self.options = options
        self._clock = clock
        self._regex = re.compile(options.regex) if options.regex else None
        self._exclude = re.compile(options.exclude_regex) if options.exclude_regex else None
        self._listed = {self._absolute(t) for t in options.topics}
        # graph_only: the domain's topics keep this graph's entries only
        self._graph_ns = node.get_namespace() if options.graph_only and node else None
        self._group = _NeverDispatched()
        self._captures = {}
        self._skipped = set()
        self.writer = BagWriter(
            options.output, compression=options.compression,
            flush_period_s=options.flush_period_s, custom_data=dict(options.custom_data))

    def _absolute(self, name: str) -> str:
        return name if name.startswith('/') else '/' + name

    def wants(self, topic: str) -> bool:
        """Whether ``topic`` is selected by the list, the regex and the exclusion regex."""
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if self._listed or self._regex is not None:
            return topic in self._listed or bool(
                self._regex is not None and self._regex.search(topic))
        return not _hidden(topic)

    @property
    def topic_count(self) -> int:
        """Topics subscribed so far."""
        return len(self._captures)

    @property
    def taken(self) -> dict[str, int]:
        """Messages taken per topic."""
        return {topic: c.taken for topic, c in self._captures.items()}

    def discover(self) -> None:
        """Subscribe to selected topics that have publishers and are not recorded yet."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._captures or topic in self._skipped or not self.wants(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f'it has {len(types)} types ({", ".join(types)})')
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # subscribers only, so far: look again at the next discovery
            try:
                msg_type = message_class(types[0])
            except BagError as exc:
                self._skip(topic, str(exc))
                continue
            offered = [p.qos_profile for p in publishers]
            try:
                channel_id = self.writer.add_topic(
                    topic, types[0], offered_qos_profiles=[qos_to_dict(q) for q in offered],
                    type_description_hash=str(publishers[0].topic_type_hash or '') or None)
            except DefinitionNotFound as exc:
                self._skip(topic, str(exc))
                continue
            capture = _Capture(None, msg_type, channel_id, keep=(
                _of_graph(topic, self._graph_ns)
                if self._graph_ns is not None and topic in DOMAIN_TOPICS else None))
            capture.subscription = self.node.create_subscription(
                msg_type, topic, functools.partial(self._dispatched, capture),
                request_qos(offered, self.options.queue_depth), callback_group=self._group,
                raw=True)
            self._captures[topic] = capture
            self.node.get_logger().info(f'recording {topic} [{types[0]}]')

    def _dispatched(self, capture: _Capture, data: bytes) -> None:
        if capture.keep is not None and not capture.keep(data):
            return
        now = self._clock()
        self.writer.write(capture.channel_id, data, now, now)
        capture.taken += 1

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped.add(topic)
        self.node.get_logger().warning(f'not recording {topic}: {reason}')

    def drain(self) -> int:
        """Take every waiting message of every subscription into the bag; returns the count."""
        write = self.writer.write
        total = 0
        for capture in self._captures.values():
            handle = capture.subscription.handle
            msg_type = capture.msg_type
            channel_id = capture.channel_id
            keep = capture.keep
            n = 0
            with handle:
                take = handle.take_message
                while True:
                    taken = take(msg_type, True)
                    if taken is None:
                        break
                    data, info = taken
                    if keep is not None and not keep(data):
                        continue
                    received = info.get('received_timestamp') or self._clock()
                    write(channel_id, data, received, info.get('source_timestamp') or received,
                          info.get('publication_sequence_number') or 0)
                    n += 1
            capture.taken += n
            total += n
        self.writer.poll()
        return total

    def close(self) -> None:
        """Take what is left and close the bag (idempotent)."""
        if not self.writer.closed:
            try:
                self.drain()
            finally:
                self.writer.close()


class ParameterSnapshot:
    """Copies the parameters of some nodes into the bag's ``custom_data`` once they appear.

    Uses the nodes' standard ListParameters and GetParameters services asynchronously; the
    responses arrive when the recorder node's executor spins.  Keys are ``<node>.<name>``,
    values the parameter value as text.
    """

    def __init__(self, node: Node, writer: BagWriter, node_names: Iterable[str]) -> None:
        self._node = node
        self._writer = writer
        self._waiting = set(node_names)   # not asked yet
        self._clients = {}
        self.done = set()

    def poll(self) -> None:
        """Ask the nodes whose parameter services have appeared since the last call."""
        if not self._waiting:
            return
        present = {(ns.rstrip('/') + '/' + n) for n, ns in
                   self._node.get_node_names_and_namespaces()}
        for name in sorted(self._waiting & present):
            client = self._clients.get(name)
            if client is None:
                client = self._clients[name] = self._node.create_client(
                    ListParameters, f'{name}/list_parameters')
            if client.service_is_ready():
                self._waiting.discard(name)
                future = client.call_async(ListParameters.Request())
                future.add_done_callback(functools.partial(self._listed, name))

    def _listed(self, name: str, future: Future) -> None:
        names = list(future.result().result.names)
        client = self._clients[name + '/get'] = self._node.create_client(
            GetParameters, f'{name}/get_parameters')
        get = client.call_async(GetParameters.Request(names=names))
        get.add_done_callback(functools.partial(self._got, name, names))

    def _got(self, name: str, names: list[str], future: Future) -> None:
        for param_name, value in zip(names, future.result().values):
            text = _parameter_text(value)
            if text is not None:
                self._writer.custom_data[f'{name}.{param_name}'] = text
        self.done.add(name)
        self._node.get_logger().info(f'parameters of {name} copied into custom_data')


def _parameter_text(value: ParameterValue) -> str | None:
    """A ParameterValue as text (scalars only), or None."""
    kind = value.type
    if kind == ParameterType.PARAMETER_BOOL:
        return 'true' if value.bool_value else 'false'
    if kind == ParameterType.PARAMETER_INTEGER:
        return str(value.integer_value)
    if kind == ParameterType.PARAMETER_DOUBLE:
        return repr(value.double_value)
    if kind == ParameterType.PARAMETER_STRING:
        return value.string_value
    return None


class RecorderNode(Node):
    """The ``recorder`` node: read-only parameters (``RECORD_PARAMS``) and the record loop."""

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__('recorder', context=context, **kwargs)
        try:
            self._params = ValidatedParameters(self, RECORD_PARAMS,
                                               RecordOptions.from_parameters, lambda o: None)
            options = self._params.config.for_graph(self.get_namespace())
            if not options.output:
                options = dataclasses.replace(options, output=default_bag_name())
            self.recorder = Recorder(self, options)
        except BaseException:
            self.destroy_node()
            raise
        self._snapshot = ParameterSnapshot(self, self.recorder.writer, options.parameters_of)
        self._monitor = CycleMonitor(self, self.get_namespace(), extra=self._diagnostics)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        self.get_logger().info(f'bag: {os.path.abspath(options.output)}')

    def _diagnostics(self) -> dict:
        return {'topics': self.recorder.topic_count,
                'messages': sum(self.recorder.taken.values()),
                'bag': os.path.abspath(self.recorder.options.output)}

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Record until the context shuts down, ``duration_s`` passes or ``should_stop()``."""
        options = self.recorder.options
        t0 = time.monotonic()
        next_discovery = next_service = t0
        while self.context.ok() and not should_stop():
            now = time.monotonic()
            if options.duration_s and now - t0 >= options.duration_s:
                break
            if now >= next_discovery:
                self.recorder.discover()
                self._snapshot.poll()
                next_discovery = now + options.discovery_period_s
            t_cycle = self._monitor.begin()
            self.recorder.drain()
            self._monitor.end(t_cycle)
            if now >= next_service:
                self._executor.spin_once(timeout_sec=0)
                next_service = now + _SERVICE_PERIOD_S
            time.sleep(max(0.0, options.drain_period_s - (time.monotonic() - now)))

    def close(self) -> None:
        """Close the bag, then the node."""
        try:
            self.recorder.close()
        finally:
            self._executor.remove_node(self)
            self._executor.shutdown(timeout_sec=0)
            self.destroy_node()


def record(options: RecordOptions, context: Context | None = None,
           should_stop: Callable[[], bool] = lambda: False, **node_options) -> str:
    """Record in this thread with a node of its own; returns the closed bag's path.

    Parameters
    ----------
    options : RecordOptions
        ``output`` is required here.
    context : rclpy.context.Context, optional
        An initialised context (the default one when omitted).
    should_stop : callable
        Polled every drain period; recording ends when it returns True (or after
        ``options.duration_s``, or when the context shuts down).
    node_options
        Further arguments of the node (``namespace``: the graph of ``graph_only``).
    """
    if not options.output:
        raise ValueError('record(): options.output (the bag directory) is required')
    node = RecorderNode(context=context, parameter_overrides=options.as_parameters(),
                        **node_options)
    try:
        node.run(should_stop)
    finally:
        node.close()
    return options.output


def _reindex(path: str) -> int:
    try:
        done = recover_bag(path)
    except BagError as exc:
        print(f'recorder: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    if done.intact:
        print(f'{path}: intact ({done.messages} messages); left untouched')
    elif done.backup is None:
        print(f'{path}: MCAP file intact ({done.messages} messages); metadata.yaml rewritten')
    else:
        skipped = (f'; not kept: {", ".join(done.skipped_topics)} (type not writable)'
                   if done.skipped_topics else '')
        print(f'{path}: rebuilt with {done.messages} messages (damaged file kept as '
              f'{os.path.basename(done.backup)}){skipped}')
    return 0


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``ros2 run dualpam recorder``; `args` is a full argv (``args[0]`` the
    program name), ``sys.argv`` by default.  Exits with 0, or 2 with a one-line error."""
    raise SystemExit(_run(sys.argv if args is None else list(args)))


def _run(argv: list[str]) -> int:
    plain = rclpy.utilities.remove_ros_args(argv)[1:]
    parser = argparse.ArgumentParser(
        prog='recorder', description='Record topics to a rosbag2 MCAP bag. Options are ROS '
        'parameters: --ros-args -p output:=DIR -p topics:=/a,/b -p regex:=... '
        '(see doc/recording.md).')
    parser.add_argument('--reindex', metavar='BAG',
                        help='rebuild summary and metadata.yaml of a damaged bag, then exit')
    parsed = parser.parse_args(plain)
    if parsed.reindex:
        return _reindex(parsed.reindex)
    # SIGINT/SIGTERM end the loop; the bag is then closed
    return run_self_looping_node(
        lambda context: RecorderNode(context=context), argv, 'recorder',
        (ValueError, FileExistsError, rclpy.exceptions.ParameterException))

if __name__ == '__main__':
    main()
