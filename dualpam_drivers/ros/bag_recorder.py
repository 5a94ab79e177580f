"""Raw subscriptions of one node drained into a bag: the recorder's take-everything pass.

Why not one callback per message: at 500 Hz on ~12 topics the graph produces about 6,000
messages/s, and rclpy costs 80-300 us per executor callback, most of a core.  The recorder
therefore has no subscription callbacks at all.  Its subscriptions are raw (serialized bytes,
never deserialised) and sit in a callback group that no executor ever dispatches; a plain loop
(`dualpam_drivers.nodes.recorder`) calls `Recorder.drain` every ``drain_period_s`` (10 ms),
which takes every waiting message of every subscription with repeated
``take_message(raw=True)`` in one pass and appends them to the bag writer's in-memory chunk.
The subscription queue (``queue_depth``, 500 = 1 s at 500 Hz) holds what arrives between
passes.  Receive and publish times come from the message info the middleware stamps on
arrival, so batching does not blur them.

`Recorder.discover` subscribes to the topics `dualpam_drivers.bags.topic_selection` selects
once they have publishers, with the QoS of `dualpam_drivers.bags.qos_choice`; a topic with
more than one type, or a type that is not installed, is not recorded (said once).
"""
import dataclasses
import functools
import time
from collections.abc import Callable

from rcl_interfaces.msg import Log, ParameterEvent
from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from dualpam_drivers.bags.definitions import DefinitionNotFound
from dualpam_drivers.bags.qos_choice import subscription_qos
from dualpam_drivers.bags.reader import BagError
from dualpam_drivers.bags.record_options import RecordOptions
from dualpam_drivers.bags.topic_selection import TopicSelection
from dualpam_drivers.bags.writer import BagWriter
from dualpam_drivers.ros.bag_messages import message_class
from dualpam_drivers.ros.bag_qos import qos_to_dict, subscription_profile
from dualpam_drivers.topics import PARAMETER_EVENTS

__all__ = ['NeverDispatched', 'Recorder', 'take_waiting']


class NeverDispatched(CallbackGroup):
    """A callback group rclpy's wait-set executors never run: the recorder's loop takes these
    messages itself.  (An EventsExecutor ignores callback groups; should the node be added to
    one anyway, the callback still records the message, stamped on dispatch.)"""

    def can_execute(self, entity: object) -> bool:
        return False

    def beginning_execution(self, entity: object) -> bool:
        return False


def take_waiting(subscription, msg_type: type):
    """Every message waiting on the raw `subscription` (of `msg_type`), oldest first, as
    ``(serialized bytes, message info)``, taken under the subscription's handle."""
    handle = subscription.handle
    with handle:
        take = handle.take_message
        while (taken := take(msg_type, True)) is not None:
            yield taken

    def ending_execution(self, entity: object) -> None:
        pass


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


def _by_source(topic: str, selection: TopicSelection) -> Callable[[bytes], bool]:
    """Whether `selection` keeps a message of domain topic `topic`, by its source node."""
    def keep(data: bytes) -> bool:
        try:
            return selection.keeps_source(_source_node(topic, data))
        except RuntimeError:             # it does not deserialize: record it as it came
            return True
    return keep


class Recorder:
    """Raw subscriptions of one node drained into a :class:`BagWriter`.

    Parameters
    ----------
    node : rclpy.node.Node
        Node to subscribe and introspect the graph with; its namespace is the graph of
        ``graph_only``.
    options : RecordOptions
        What and where to record (``output`` set).
    clock : callable
        Wall clock in ns for messages without a middleware receive stamp.
    """

    def __init__(self, node: Node, options: RecordOptions,
                 clock: Callable[[], int] = time.time_ns) -> None:
        self.node = node
        self.options = options
        self.selection = TopicSelection.of(options, node.get_namespace())
        self._clock = clock
        self._group = NeverDispatched()
        self._captures = {}
        self._skipped = set()
        self.writer = BagWriter(
            options.output, compression=options.compression,
            flush_period_s=options.flush_period_s, custom_data=dict(options.custom_data))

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
            if topic in self._captures or topic in self._skipped or not self.selection.wants(topic):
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
            offered = [qos_to_dict(p.qos_profile) for p in publishers]
            try:
                channel_id = self.writer.add_topic(
                    topic, types[0], offered_qos_profiles=offered,
                    type_description_hash=str(publishers[0].topic_type_hash or '') or None)
            except DefinitionNotFound as exc:
                self._skip(topic, str(exc))
                continue
            capture = _Capture(None, msg_type, channel_id, keep=(
                _by_source(topic, self.selection) if self.selection.filters_sources(topic)
                else None))
            capture.subscription = self.node.create_subscription(
                msg_type, topic, functools.partial(self._dispatched, capture),
                subscription_profile(subscription_qos(offered, self.options.queue_depth)),
                callback_group=self._group, raw=True)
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
            channel_id = capture.channel_id
            keep = capture.keep
            n = 0
            for data, info in take_waiting(capture.subscription, capture.msg_type):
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
