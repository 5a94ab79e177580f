"""`run_nodes` tears a node executable down in the order rclpy needs: close, executor, nodes,
context.

An `EventsExecutor` holds each of its nodes' QoS event handlers "in use" until it lets go of
them. If it still holds them when the nodes are destroyed, it finalises the events itself when
it is collected, after the context is gone, and a node stopped by a signal then hung there
(seen twice in the suite's signal tests). So the executor must have let go of every node by the
time the first one is destroyed.
"""
import pytest
from rclpy.node import Node
from std_msgs.msg import Empty

from dualpam_drivers.ros.runtime import EXECUTORS, run_nodes


class _Probe(Node):
    """Records, when it is destroyed, which nodes its executor still has, and whether the
    context is still valid."""

    def __init__(self, context, seen):
        super().__init__('teardown_probe', context=context)
        self._seen = seen
        self.create_publisher(Empty, 'teardown_probe', 1)   # a QoS event handler to hold

    def destroy_node(self):
        executor = self.executor
        held = [] if executor is None else list(executor.get_nodes())
        self._seen.append((held, self.context.ok()))
        super().destroy_node()


@pytest.mark.parametrize('executor', EXECUTORS)
def test_the_executor_lets_go_of_the_nodes_before_they_are_destroyed(executor,
                                                                    node_process_signals):
    seen = []
    code = run_nodes([lambda ctx: _Probe(ctx, seen)], ['teardown'], executor=executor,
                     duration_s=0.2)
    assert code == 0
    assert seen == [([], True)]
