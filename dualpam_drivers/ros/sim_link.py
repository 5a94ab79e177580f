"""The simulated DAQ link: the plant node's analog I/O topics as a `DaqBackend`.

The plant node publishes the AI volts of each sample on `wire.ANALOG_INPUTS` and applies the
AO volts it receives on `wire.ANALOG_OUTPUTS`; both are `sensor_msgs/JointState` with the
channel names of `wire.AI_CHANNELS` / `wire.AO_CHANNELS` and volts in ``position``.  Each AO
message carries the stamp of the sample it answers, which is what the lockstep plant waits for.
"""
import math
from collections.abc import Callable

from rclpy.node import Node
from sensor_msgs.msg import JointState

from dualpam_drivers.daq.backend import DaqBackend
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.graph_identity import GraphIdentity
from dualpam_drivers.topics import in_graph

__all__ = ['SimBackend']

_NAN3 = (math.nan, math.nan, math.nan)


class SimBackend(DaqBackend):
    """`DaqBackend` over the plant node's topics.

    Parameters
    ----------
    vent_volts : (float, float)
        Vent outputs, V.
    lockstep : bool
        Reliable subscription (lockstep) instead of sensor-data QoS (real time).
    graph : GraphIdentity
        The driver's graph identity: its outputs carry it, and only samples that carry it are
        taken (a second plant in the domain, a replayed bag, are dropped and counted).
    """

    def __init__(self, vent_volts: tuple[float, float], lockstep: bool,
                 graph: GraphIdentity) -> None:
        super().__init__(vent_volts)
        self._lockstep = lockstep
        self._graph = graph
        self._latest = None
        self._pub = None
        self._sub = None
        self._out = JointState(name=list(wire.AO_CHANNELS), position=[0.0, 0.0])
        graph.stamp(self._out)

    def open(self, node: Node, on_sample: Callable[[], None]) -> None:
        self._node = node
        self._on_sample = on_sample
        graph_ns = node.get_namespace()
        self._pub = node.create_publisher(JointState, in_graph(graph_ns, wire.ANALOG_OUTPUTS),
                                          wire.sample_pub_qos(self._lockstep))
        self._inputs = in_graph(graph_ns, wire.ANALOG_INPUTS)
        self._sub = node.create_subscription(JointState, self._inputs, self._on_msg,
                                             wire.sample_sub_qos(self._lockstep))

    def _on_msg(self, msg):
        if not self._graph.ours(msg, self._inputs):
            return
        volts = tuple(msg.position) if len(msg.position) == 3 else _NAN3
        self._latest = (wire.stamp_ns(msg.header), volts)
        self._on_sample()

    def read_inputs(self) -> tuple[int, tuple[float, float, float]] | None:
        return self._latest

    def write_outputs(self, stamp_ns: int, volts: tuple[float, float]) -> None:
        msg = self._out
        wire.set_stamp(msg.header, stamp_ns)
        position = msg.position          # array('d'): written in place, no setter checks
        position[0], position[1] = volts
        self._pub.publish(msg)

    def close(self) -> None:
        if self._sub is not None:
            self._node.destroy_subscription(self._sub)
            self._sub = None
