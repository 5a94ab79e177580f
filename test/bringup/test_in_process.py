"""The in-process runner vents first however the run ends: its timeout, or an exception.

A probe node on the same executor records the analog outputs; the run is ended early (the
wall-clock limit, an exception raised from ``on_progress``) while the valves are powered, and
the last analog outputs the probe received must be the vent (0 V on both valves, the driver's
default ``vent_v``).
"""
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from dualpam_bringup.graph.in_process import run_in_process
from dualpam_bringup.sim_bringup import GraphOptions
from dualpam_drivers.ros import wire

VENT = [0.0, 0.0]
POWERED = 200                      # real commands before the run is ended


class _Stop(Exception):
    pass


def _probe(ao):
    def factory(context):
        node = rclpy.create_node('exit_probe', context=context)
        node.create_subscription(JointState, wire.ANALOG_OUTPUTS,
                                 lambda m: ao.append(list(m.position)),
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        return node
    return factory


def _powered(ao):
    return sum(v != VENT for v in ao) >= POWERED


def test_an_exception_during_the_run_vents_first():
    ao = []

    def on_progress(nodes, extra):
        if _powered(ao):
            raise _Stop

    with pytest.raises(_Stop):
        run_in_process(GraphOptions(lockstep=True, duration_s=60.0), extra_nodes=[_probe(ao)],
                       on_progress=on_progress, timeout_s=120)
    assert _powered(ao)
    assert ao[-1] == VENT


@pytest.mark.slow
def test_the_timeout_vents_first():
    ao = []
    with pytest.raises(TimeoutError):
        run_in_process(GraphOptions(lockstep=False, duration_s=600.0),
                       extra_nodes=[_probe(ao)], timeout_s=6.0)
    assert any(v != VENT for v in ao)
    assert ao[-1] == VENT
