"""The ``foxglove_bridge`` node: the running graph over the Foxglove WebSocket protocol.

``ros2 run dualpam foxglove_bridge --ros-args -p port:=8765`` serves, on a foxglove-sdk
WebSocket server (``foxglove.websocket.v1``), every topic of the graph of its namespace
(`dualpam_drivers.foxglove_view.bridged_topics_regex`) as it comes: the CDR bytes unchanged,
with the type's ``ros2msg`` schema (`dualpam_drivers.bags.definitions.message_definition`),
so Foxglove decodes them natively.  It adds the tracking error in deg
(`dualpam_drivers.foxglove_view.ERROR_CHANNEL`, a JointState).  Subscriptions are raw and
drained in one pass every ``drain_period_s``, as the recorder's are
(`dualpam_drivers.ros.bag_recorder`), so the view costs the graph no callbacks, and only
while a client watches the topic.  A latched topic's last message (the arming state, the
graph identity) reaches each new subscriber, as the WebSocket protocol has no latching.

Parameters capability: the parameters of the loops (`foxglove_view.tuned_nodes`) are served as
``<node>.<name>``.  A value set from Foxglove goes to the node's own SetParametersAtomically
service, so the node's validation decides (the reason of a refusal is sent back as an error
status, nothing of the batch is applied), and its read-only parameters stay read-only.
"""
import collections
import dataclasses
import functools
import re
import sys
import threading
import time
from collections.abc import Callable, Sequence

import foxglove
import rclpy
from foxglove.websocket import Capability, StatusLevel
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters, ListParameters, SetParametersAtomically
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from dualpam_drivers.bags.definitions import DefinitionNotFound, message_definition
from dualpam_drivers.bags.qos_choice import subscription_qos
from dualpam_drivers.bags.reader import BagError
from dualpam_drivers.foxglove_view import (
    BRIDGE_PARAMS,
    ERROR_CHANNEL,
    BridgeOptions,
    TrackingError,
    bridged_topics_regex,
    error_message,
    parameter_key,
    split_parameter_key,
    tuned_nodes,
)
from dualpam_drivers.ros.bag_messages import message_class
from dualpam_drivers.ros.bag_qos import qos_to_dict, subscription_profile
from dualpam_drivers.ros.bag_recorder import NeverDispatched, take_waiting
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import run_self_looping_node
from dualpam_drivers.topics import PARAMETER_EVENTS, in_graph

__all__ = ['FoxgloveBridgeNode', 'main']

#: Messages a subscription holds between two drain passes (1 s at 500 Hz).
_QUEUE_DEPTH = 500
_JOINT_STATE = 'sensor_msgs/msg/JointState'


def _schema(type_name: str) -> foxglove.Schema:
    return foxglove.Schema(name=type_name, encoding='ros2msg',
                           data=message_definition(type_name).encode())


def _foxglove_parameter(name: str, value: object) -> foxglove.Parameter:
    if isinstance(value, float):
        return foxglove.Parameter(name, value=value, type=foxglove.ParameterType.Float64)
    return foxglove.Parameter(name, value=value)


class _Parameters:
    """The Foxglove server's view of the loops' parameters: a cache of their values, kept
    current by ``/parameter_events``, and sets forwarded to the owning node's service."""

    def __init__(self, node: Node, nodes: Sequence[str], timeout_s: float) -> None:
        self._node = node
        self._nodes = tuple(nodes)
        self._timeout_s = timeout_s
        self.values = {}                 # '<node>.<name>' -> value
        self._lock = threading.Lock()    # values: written by the node's loop, read by the server
        self._asked = set()
        self._clients = {}
        self.server = None               # set once the server runs (for status messages)
        node.create_subscription(ParameterEvent, PARAMETER_EVENTS, self._event, 100)

    def poll(self) -> None:
        """Read the parameters of the served nodes that have appeared since the last call."""
        present = {(ns.rstrip('/') + '/' + n) for n, ns in
                   self._node.get_node_names_and_namespaces()}
        for name in sorted(set(self._nodes) & present - self._asked):
            client = self._client(ListParameters, name, 'list_parameters')
            if client.service_is_ready():
                self._asked.add(name)
                self._client(SetParametersAtomically, name, 'set_parameters_atomically')
                client.call_async(ListParameters.Request()).add_done_callback(
                    functools.partial(self._listed, name))

    def _client(self, kind: type, node: str, service: str):
        """The client of `node`'s `service`, made once (in the node's loop)."""
        key = (node, service)
        if key not in self._clients:
            self._clients[key] = self._node.create_client(kind, f'{node}/{service}')
        return self._clients[key]

    def _listed(self, node: str, future) -> None:
        names = list(future.result().result.names)
        self._client(GetParameters, node, 'get_parameters').call_async(
            GetParameters.Request(names=names)).add_done_callback(
            functools.partial(self._got, node, names))

    def _got(self, node: str, names: list, future) -> None:
        with self._lock:
            for name, value in zip(names, future.result().values):
                self.values[parameter_key(node, name)] = parameter_value_to_python(value)
        self._node.get_logger().info(f'serving the parameters of {node}')

    def _event(self, event: ParameterEvent) -> None:
        if event.node not in self._nodes:
            return
        changed = []
        with self._lock:
            for p in (*event.new_parameters, *event.changed_parameters):
                key = parameter_key(event.node, p.name)
                self.values[key] = parameter_value_to_python(p.value)
                changed.append(_foxglove_parameter(key, self.values[key]))
        if changed and self.server is not None:
            self.server.publish_parameter_values(changed)

    def get(self, names: Sequence[str]) -> list:
        """The served parameters named (all of them for none)."""
        with self._lock:
            keys = names or sorted(self.values)
            return [_foxglove_parameter(k, self.values[k]) for k in keys if k in self.values]

    def set(self, params: Sequence, request_id: str | None) -> list:
        """Set `params` (foxglove.Parameter) on their node, all or none; returns their values
        after it.  A refusal (the node's reason) goes to the clients as an error status."""
        keys = [p.name for p in params]
        try:
            owners = {split_parameter_key(k, self._nodes)[0] for k in keys}
            if len(owners) != 1:
                raise ValueError('one set names parameters of one node only, got '
                                 f'{", ".join(sorted(owners))}')
            node = owners.pop()
            request = SetParametersAtomically.Request(parameters=[
                Parameter(split_parameter_key(p.name, self._nodes)[1],
                          value=p.get_value()).to_parameter_msg() for p in params])
            client = self._clients.get((node, 'set_parameters_atomically'))
            if client is None:
                raise TimeoutError(f'{node} has not been seen yet')
            result = self._call(client, request).result
            if not result.successful:
                raise ValueError(f'{node}: {result.reason}')
        except (ValueError, TypeError, TimeoutError) as exc:
            self._refused(str(exc), request_id)
            return self.get(keys)
        with self._lock:
            for p in params:             # as the node took it: an integer for a float as float
                old, new = self.values.get(p.name), p.get_value()
                self.values[p.name] = float(new) if isinstance(old, float) else new
        return self.get(keys)

    def _call(self, client, request):
        """Call `client` from the server's thread; the node's loop spins the answer in."""
        if not client.wait_for_service(timeout_sec=self._timeout_s):
            raise TimeoutError(f'{client.srv_name} is not available')
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(self._timeout_s):
            client.remove_pending_request(future)
            raise TimeoutError(f'{client.srv_name} did not answer within {self._timeout_s:g} s')
        return future.result()

    def _refused(self, reason: str, request_id: str | None) -> None:
        self._node.get_logger().warning(f'parameter set refused: {reason}')
        if self.server is not None:
            self.server.publish_status(reason, StatusLevel.Error, request_id)


class _Listener(foxglove.websocket.ServerListener):
    def __init__(self, parameters: _Parameters, watch: Callable[[str, int], None]) -> None:
        self._parameters = parameters
        self._watch = watch

    def on_subscribe(self, client, channel):
        self._watch(channel.topic, 1)

    def on_unsubscribe(self, client, channel):
        self._watch(channel.topic, -1)

    def on_get_parameters(self, client, param_names, request_id=None):
        return self._parameters.get(param_names)

    def on_set_parameters(self, client, parameters, request_id=None):
        return self._parameters.set(parameters, request_id)


@dataclasses.dataclass
class _Forward:
    """One topic of the graph and its Foxglove channel; subscribed while someone watches."""

    msg_type: type
    channel: foxglove.Channel
    slot: int | None                 # `TrackingError` input, or None
    subscription: object = None
    last: tuple | None = None        # a latched topic's last (data, log time ns)


class FoxgloveBridgeNode(Node):
    """The ``foxglove_bridge`` node: the WebSocket server, its channels and their forwarding.

    Every topic of the graph is advertised once it has a publisher, and subscribed to only
    while a client subscribes to its channel (the angle and the reference also while one
    watches the tracking error), so an unwatched topic costs nothing, and the loops publish
    ``kp`` only while it is watched.
    """

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__('foxglove_bridge', context=context, **kwargs)
        self.server = None
        try:
            self._params = ValidatedParameters(self, BRIDGE_PARAMS, BridgeOptions.from_parameters)
            self.options = self._params.config
            self._graph_ns = self.get_namespace()
            self._wanted = re.compile(bridged_topics_regex(self._graph_ns))
            self._group = NeverDispatched()
            self._forwards = {}          # topic -> _Forward, or None if it cannot be forwarded
            self._watchers = collections.Counter()   # topic -> clients subscribed
            self._watch_lock = threading.Lock()
            self._error = TrackingError()
            self._error_topic = in_graph(self._graph_ns, ERROR_CHANNEL)
            self._error_channel = foxglove.Channel(self._error_topic, message_encoding='cdr',
                                                   schema=_schema(_JOINT_STATE))
            self.parameters = _Parameters(self, tuned_nodes(self._graph_ns),
                                          self.options.request_timeout_s)
            self.server = foxglove.start_server(
                name='dualpam', host=self.options.host, port=self.options.port,
                capabilities=[Capability.Parameters], supported_encodings=['cdr'],
                server_listener=_Listener(self.parameters, self._watch))
        except BaseException:
            self.destroy_node()
            raise
        self.parameters.server = self.server
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        self.get_logger().info(f'Foxglove WebSocket server on ws://{self.options.host}:'
                               f'{self.server.port}')

    def discover(self) -> None:
        """Advertise the graph's topics that have publishers and are not advertised yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._forwards or len(types) != 1 or not self._wanted.search(topic):
                continue
            if not self.get_publishers_info_by_topic(topic):
                continue
            try:
                self._forwards[topic] = _Forward(
                    message_class(types[0]),
                    foxglove.Channel(topic, message_encoding='cdr', schema=_schema(types[0])),
                    TrackingError.slot(topic, self._graph_ns))
            except (BagError, DefinitionNotFound) as exc:
                self._forwards[topic] = None
                self.get_logger().warning(f'not forwarding {topic}: {exc}')
                continue
            self.get_logger().info(f'serving {topic} [{types[0]}]')

    def _watch(self, topic: str, change: int) -> None:
        """A client subscribed to (`change` 1) or left (-1) channel `topic` (the server's
        thread).  A latched topic already followed sends its last message again: the
        WebSocket protocol has no latching, and such a topic changes seldom."""
        with self._watch_lock:
            self._watchers[topic] += change
        forward = self._forwards.get(topic)
        if change > 0 and forward is not None and forward.last:
            forward.channel.log(forward.last[0], log_time=forward.last[1])

    def follow(self) -> None:
        """Subscribe to the topics someone watches, and let go of those no one does."""
        with self._watch_lock:
            watched = {t for t, n in self._watchers.items() if n > 0}
        for topic, forward in self._forwards.items():
            if forward is None:
                continue
            wanted = topic in watched or (forward.slot is not None
                                          and self._error_topic in watched)
            if wanted and forward.subscription is None:
                qos = subscription_qos([qos_to_dict(p.qos_profile) for p in
                                        self.get_publishers_info_by_topic(topic)], _QUEUE_DEPTH)
                forward.subscription = self.create_subscription(
                    forward.msg_type, topic, lambda _: None, subscription_profile(qos),
                    callback_group=self._group, raw=True)
                if qos.durability == 'transient_local':
                    forward.last = ()        # keep the last message (empty: none yet)
            elif not wanted and forward.subscription is not None:
                self.destroy_subscription(forward.subscription)
                forward.subscription = None
                forward.last = None

    def drain(self) -> int:
        """Forward every waiting message; returns how many."""
        n = 0
        for forward in self._forwards.values():
            if forward is None or forward.subscription is None:
                continue
            for data, info in take_waiting(forward.subscription, forward.msg_type):
                log_time = info.get('received_timestamp') or time.time_ns()
                forward.channel.log(data, log_time=log_time)
                if forward.last is not None:
                    forward.last = (data, log_time)
                if forward.slot is not None:
                    self._track(forward.slot, data)
                n += 1
        return n

    def _track(self, slot: int, data: bytes) -> None:
        msg = deserialize_message(data, JointState)
        if not msg.position:
            return
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        error_deg = self._error.put(slot, stamp_ns, msg.position[0])
        if error_deg is not None:
            self._error_channel.log(error_message(stamp_ns, msg.header.frame_id, error_deg),
                                    log_time=time.time_ns())

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Serve until the context shuts down or ``should_stop()``."""
        next_discovery = time.monotonic()
        while self.context.ok() and not should_stop():
            now = time.monotonic()
            if now >= next_discovery:
                self.discover()
                self.parameters.poll()
                next_discovery = now + self.options.discovery_period_s
            self.follow()
            self.drain()
            for _ in range(20):      # services answers, parameter events: a few per pass
                self._executor.spin_once(timeout_sec=0)
            time.sleep(max(0.0, self.options.drain_period_s - (time.monotonic() - now)))

    def close(self) -> None:
        """Stop the server, then the node."""
        try:
            if self.server is not None:
                self.server.stop()
        finally:
            self._executor.remove_node(self)
            self._executor.shutdown(timeout_sec=0)
            self.destroy_node()


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``ros2 run dualpam foxglove_bridge``; exits with 0, or 2 with one line
    (invalid parameters, a port that cannot be listened on)."""
    argv = sys.argv if args is None else list(args)
    raise SystemExit(run_self_looping_node(
        lambda context: FoxgloveBridgeNode(context=context), argv, 'foxglove_bridge',
        (ValueError, OSError, RuntimeError, rclpy.exceptions.ParameterException)))


if __name__ == '__main__':
    main()
