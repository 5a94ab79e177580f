"""A node's membership of its graph on the wire: the ``graph_id`` parameter, the driver's
announcement, and the admission of every sampled message (`GraphMembership` on topics).

The policy is `dualpam_drivers.sampling.graph_membership`.  This class declares the read-only
``graph_id`` parameter, stamps the node's outgoing messages with the identity (their
``header.frame_id``), and filters what comes in: a sample of another graph is dropped, counted
as ``faults.foreign_message`` in the node's ``/diagnostics``, and reported once in a warning
line that names the topic and both identities.  The driver (`announce`) draws the identity
when none is given and publishes it, latched, on ``daq_driver/graph_id``; another node given
no identity adopts the first announcement and drops every sample until then.
"""
from collections.abc import Iterable

from rclpy.node import Node
from std_msgs.msg import String

from dualpam_drivers import topics
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.sampling.graph_membership import (
    SPECS,
    Admission,
    GraphConfig,
    GraphMembership,
    draw_graph_id,
)

__all__ = ['GraphIdentity']


class GraphIdentity:
    """`node`'s graph identity: declared, announced (driver) or adopted, and checked.

    Parameters
    ----------
    node : Node
        The node; its ``monitor`` (a `CycleMonitor`) counts the dropped messages.
    graph_ns : str
        The graph's namespace (`topics.graph_namespace`), where the announcement lives.
    announce : bool
        The DAQ driver: draw the identity if none is given, and announce it.
    outgoing : iterable
        The node's preallocated messages (rings' messages, reused messages): their
        ``header.frame_id`` is set to the identity, now and when it is adopted.
    """

    def __init__(self, node: Node, graph_ns: str, announce: bool = False,
                 outgoing: Iterable = ()) -> None:
        self._node = node
        self._params = ValidatedParameters(node, SPECS, GraphConfig.from_values)
        given = self._params.config.graph_id
        self.membership = GraphMembership(given or (draw_graph_id() if announce else ''))
        self._outgoing = list(outgoing)
        if announce:
            pub = node.create_publisher(String, topics.GRAPH_ID, wire.ARMING_QOS)
            pub.publish(String(data=self.membership.identity))
        elif not given:
            node.create_subscription(String, topics.in_graph(graph_ns, topics.DRIVER_GRAPH_ID),
                                     self._on_announcement, wire.ARMING_QOS)
        self._stamp_outgoing()

    @property
    def id(self) -> str:
        """The identity ('' until adopted)."""
        return self.membership.identity

    @property
    def known(self) -> bool:
        """The identity is known: the node may publish samples."""
        return self.membership.known

    def stamp(self, msg) -> None:
        """Give one more outgoing message (with a ``header``) the identity, now and later."""
        self._outgoing.append(msg)
        msg.header.frame_id = self.membership.identity

    def ours(self, msg, topic: str) -> bool:
        """True if `msg` (with a ``header``) carries this graph's identity; else it is dropped:
        counted, and reported once (`topic` names where it came from)."""
        frame_id = msg.header.frame_id
        admission = self.membership.admit(frame_id)
        if admission is Admission.OURS:
            return True
        self._drop(admission, frame_id, topic)
        return False

    def _drop(self, admission: Admission, frame_id: str, topic: str) -> None:
        if admission is Admission.WAITING:
            self._node.monitor.fault('before_graph_id')
            return
        self._node.monitor.fault('foreign_message')
        if admission is Admission.FIRST_FOREIGN:
            resolved = self._node.resolve_topic_name(topic)
            self._node.get_logger().warn(
                f'dropped a message of another graph on {resolved} (graph_id {frame_id!r}, '
                f'ours {self.membership.identity!r}); every such message is dropped and '
                'counted as faults.foreign_message in /diagnostics')

    def _on_announcement(self, msg: String) -> None:
        was_known = self.membership.known
        admission = self.membership.adopt(msg.data)
        if admission is Admission.OURS and not was_known:
            self._stamp_outgoing()
            self._node.get_logger().info(f'graph_id {self.membership.identity!r} adopted from '
                                         'the driver')
        elif admission is not Admission.OURS:
            self._drop(admission, msg.data, topics.DRIVER_GRAPH_ID)

    def _stamp_outgoing(self) -> None:
        for msg in self._outgoing:
            msg.header.frame_id = self.membership.identity
