"""Vent the simulated DAQ link for a DAQ driver that died: the supervisor writes the vent volts.

A driver that dies without closing (SIGKILL, a crash) cannot vent, and an analog-output board
holds its last output: the valves would stay where the last command left them.  On the
simulated plant the supervising command (`dualpam_bringup.sim_bringup.ProcessGraph`) then writes
the driver's vent volts itself, on the link the plant reads (`wire.ANALOG_OUTPUTS`), answering
the newest sample as the driver would have.  On the rig this is the hardware's job (doc/graph.md,
"Starting and stopping the graph").

The supervisor's publisher is made when the graph starts, so that every reader of the link (the
plant, a recorder) has long matched it when a driver dies: discovering a new participant takes
seconds on a loaded 2-core machine, longer than a vent may wait.
"""
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from dualpam_drivers.ros import wire
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.topics import in_graph

__all__ = ['LINK_VENT_HOLD_S', 'LINK_VENT_PERIOD_S', 'LINK_VENT_WAIT_S', 'SimLinkVent']

#: Longest wait for the plant's subscription and a sample to answer, s.
LINK_VENT_WAIT_S = 3.0
#: How long the vent is written again and again, s: the plant reads the link best effort in
#: real time, and one lost message must not leave the valves powered.
LINK_VENT_HOLD_S = 1.0
#: Period of those writes, s.
LINK_VENT_PERIOD_S = 0.02


class SimLinkVent:
    """A publisher on the simulated link's analog outputs, ready to vent for a dead driver.

    Make it when the graph starts; call `vent` when the driver died, `close` at the end
    (idempotent).  It uses a ROS context of its own and installs no signal handlers.

    Parameters
    ----------
    graph_ns : str
        The graph's namespace: the link is ``plant/analog_outputs`` in it.
    graph_id : str
        The graph's identity: the vent carries it, so that the plant takes it as its driver's.
    """

    def __init__(self, graph_ns: str, graph_id: str):
        self._graph_ns, self._graph_id = graph_ns, graph_id
        self._context = rclpy.Context()
        rclpy.init(args=[], context=self._context,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self._node = rclpy.create_node('graph_supervisor', context=self._context)
            self._pub = self._node.create_publisher(
                JointState, in_graph(graph_ns, wire.ANALOG_OUTPUTS), wire.SAMPLE_PUB_QOS)
        except BaseException:
            rclpy.try_shutdown(context=self._context)
            raise

    def vent(self, vent_v: float, wait_s: float = LINK_VENT_WAIT_S) -> bool:
        """Write `vent_v` [V] on both valves of the link; True if the plant was there.

        Waits up to `wait_s` [s] for a subscriber of the analog outputs and for one
        analog-input sample, whose stamp the vent answers (stamp 0 if none came), writes the
        vent every `LINK_VENT_PERIOD_S` for `LINK_VENT_HOLD_S` and waits for reliable readers
        (a recorder, a lockstep plant) to acknowledge it.
        """
        newest = []
        sub = self._node.create_subscription(
            JointState, in_graph(self._graph_ns, wire.ANALOG_INPUTS),
            lambda m: newest.append(wire.stamp_ns(m.header)),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        executor = SingleThreadedExecutor(context=self._context)
        executor.add_node(self._node)
        try:
            end = time.monotonic() + wait_s
            while time.monotonic() < end and not (newest and self._pub.get_subscription_count()):
                executor.spin_once(timeout_sec=0.01)
            matched = self._pub.get_subscription_count() > 0
            msg = wire.joint_state(newest[-1] if newest else 0, wire.AO_CHANNELS,
                                   (vent_v, vent_v), frame_id=self._graph_id)
            hold = time.monotonic() + LINK_VENT_HOLD_S
            while time.monotonic() < hold:
                self._pub.publish(msg)
                executor.spin_once(timeout_sec=LINK_VENT_PERIOD_S)
            self._pub.wait_for_all_acked(Duration(seconds=LINK_VENT_HOLD_S))
            return matched
        finally:
            executor.shutdown(timeout_sec=0)
            self._node.destroy_subscription(sub)

    def close(self) -> None:
        """Destroy the node and shut its context down (idempotent)."""
        if self._context.ok():
            destroy_nodes([self._node])
            rclpy.try_shutdown(context=self._context)
