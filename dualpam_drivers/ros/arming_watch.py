"""A loop node's view of the DAQ driver's latched arming state (`ArmingHold` on a topic).

Both control loops hold at their start while the real rig is not armed
(`dualpam_drivers.daq.arming_hold`); this is the subscription that feeds the policy, in one
place for both.  Disabled (the simulated graph, which has no arming), it subscribes to nothing
and never holds.
"""
from rclpy.node import Node
from std_msgs.msg import String

from dualpam_drivers.daq.arming_hold import ArmingHold
from dualpam_drivers.ros import wire
from dualpam_drivers.topics import in_graph

__all__ = ['ArmingWatch']


class ArmingWatch:
    """Subscribes `node` to ``daq_driver/arming_state`` of its graph (namespace `graph_ns`)
    when `enabled`; `holding` says
    whether the node's loop should hold at its start now.  An unknown state is logged as an
    error (and holds)."""

    def __init__(self, node: Node, enabled: bool, graph_ns: str) -> None:
        self._hold = ArmingHold() if enabled else None
        self._logger = node.get_logger()
        if enabled:
            node.create_subscription(String, in_graph(graph_ns, wire.DRIVER_ARMING_STATE),
                                     self._on_state, wire.ARMING_QOS)

    @property
    def holding(self) -> bool:
        """True while enabled and the rig is not (yet) armed."""
        return self._hold is not None and self._hold.holding

    @property
    def state(self) -> str | None:
        """The newest state received (None before the first, or when disabled)."""
        return None if self._hold is None else self._hold.state

    def _on_state(self, msg: String) -> None:
        problem = self._hold.update(msg.data)
        if problem is not None:
            self._logger.error(problem)
