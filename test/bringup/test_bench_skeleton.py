"""The graph's skeleton of ``dualpam bench graph``: the real graph's wiring without its work.

The wiring test reads the endpoints the nodes created themselves (no discovery involved) and
then waits for the benchmark's own reader, `DiagnosticsProbe.wiring`, to see the same.  No
timing is asserted: a short run only has to answer samples with well-formed statistics.
"""
import math
import os
import time

import pytest
import rclpy
from sensor_msgs.msg import JointState

from dualpam_bringup.bench import skeleton as bench_skeleton
from dualpam_bringup.bench.graph import _NOT_SAMPLED, DiagnosticsProbe, process_usage
from dualpam_bringup.node_table import GRAPH, graph_name
from dualpam_bringup.sim_bringup import GraphOptions, node_factories
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.sampling.latency import LatencyHistogram

#: Topics that are not part of a sample's traffic in real time.
_SKIP = _NOT_SAMPLED + ('/clock',)


def _endpoints(nodes, names, prefix=''):
    """``{graph name: ({(topic, type)} subscribed, {(topic, type)} published)}`` of the nodes'
    own endpoints on the topics that carry the samples' traffic, `prefix` taken off the topic
    names: not `_SKIP`, and both published and subscribed to within the graph (so not ``kp``
    without a listener, nor the rig's arming state, which the simulated driver never sends)."""
    def own(entities):
        return {(e.topic_name.removeprefix(prefix), e.msg_type) for e in entities
                if e.topic_name not in _SKIP}
    ends = {name: (own(n.subscriptions), own(n.publishers)) for name, n in zip(names, nodes)}
    published = {t for _, pubs in ends.values() for t, _ in pubs}
    subscribed = {t for subs, _ in ends.values() for t, _ in subs}
    carried = published & subscribed
    return {name: ({e for e in subs if e[0] in carried}, {e for e in pubs if e[0] in carried})
            for name, (subs, pubs) in ends.items()}


def _wiring(endpoints):
    """``{graph name: (received, published)}`` from `_endpoints`: one message per sample on
    each topic a node subscribes to or publishes."""
    return {name: (len(subs), len(pubs)) for name, (subs, pubs) in endpoints.items()}


#: A ROS domain of this test's own (the suite's is 1-99: test/conftest.py), so that nodes other
#: tests left behind in this process or in others cannot add to the endpoint counts.
OWN_DOMAIN = '100'


@pytest.mark.slow
def test_skeleton_has_the_real_graphs_wiring(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', OWN_DOMAIN)
    names = [graph_name(exe, ns) for exe, ns in GRAPH]
    probe = DiagnosticsProbe()
    contexts = [rclpy.Context(), rclpy.Context()]
    real, skeleton = [], []
    try:
        for ctx in contexts:
            rclpy.init(context=ctx)
        # built, never spun: only their endpoints count
        real = [f(contexts[0]) for f in node_factories(GraphOptions())]
        skeleton = [f(contexts[1]) for f in bench_skeleton.skeleton_factories(500.0)]
        real_ends = _endpoints(real, names)
        skeleton_ends = _endpoints(skeleton, names, bench_skeleton.PREFIX)
        # the same topics with the same types per node, and so the same messages per sample
        assert skeleton_ends == real_ends
        wiring = _wiring(real_ends)
        assert wiring == _wiring(skeleton_ends)
        assert sum(r + p for r, p in wiring.values()) == 23      # doc/benchmarks.md
        assert wiring['pam_a/position_loop'] == (2, 1)           # not kp: no subscriber
        # what the benchmark reads from the running graph, once discovery is complete
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            seen = probe.wiring(False), probe.wiring(False, bench_skeleton.NODES)
            if seen == (wiring, wiring):
                break
            time.sleep(0.2)
        assert seen == (wiring, wiring)
    finally:
        destroy_nodes(real)
        destroy_nodes(skeleton)
        for ctx in contexts:
            rclpy.try_shutdown(context=ctx)
        probe.close()


def test_skeleton_nodes_keep_to_their_own_names_and_topics():
    names = {graph_name(exe, ns) for exe, ns in GRAPH}
    assert set(bench_skeleton.NODES) == names
    for node_name, ns in bench_skeleton.NODES.values():
        assert ns.startswith(bench_skeleton.PREFIX) and node_name.startswith('skeleton_')
    assert bench_skeleton.topic('/joint_states') == '/bench_skeleton/joint_states'


@pytest.mark.slow
@pytest.mark.parametrize('single', [True, False], ids=['one process', 'separate processes'])
def test_a_short_run_answers_samples(single):
    rate, seconds = 500.0, 1.0
    res = bench_skeleton.measure_skeleton(rate, seconds, 0.5, single,
                                          lambda pid: process_usage(pid)[0])
    assert res.single is single
    # the window is 500 samples; answers may run a few samples past its last count
    assert 0 < res.answered <= rate * seconds + 10
    assert 0.0 <= res.share <= 1.0
    top = len(LatencyHistogram().counts) * LatencyHistogram.BIN_S      # its last bin's edge
    assert 0.0 < res.p50_s <= res.p99_s <= top
    assert math.isfinite(res.cpu_share) and 0.0 < res.cpu_share <= (os.cpu_count() or 1)


class _Sent:
    """Stands in for a publisher: keeps the stamps of what is published, ns."""

    def __init__(self):
        self.stamps = []

    def publish(self, msg):
        self.stamps.append(wire.stamp_ns(msg.header))


def _stamped(msg, ns):
    wire.set_stamp(msg.header, ns)
    return msg


def test_callbacks_answer_each_sample_once_paired_by_stamp():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    nodes = []
    try:
        nodes = [f(ctx) for f in bench_skeleton.skeleton_factories(
            500.0, ('daq_driver', 'pam_a/position_loop'))]
        driver, loop = nodes
        driver._pub_p = [_Sent(), _Sent()]
        driver._pub_angle, driver._pub_ao, loop._pub = _Sent(), _Sent(), _Sent()
        driver._on_sample(_stamped(JointState(position=[0.0] * 3), 2_000_000))
        assert [p.stamps for p in driver._pub_p] == [[2_000_000], [2_000_000]]
        assert driver._pub_angle.stamps == [2_000_000]
        driver._on_command(0, _stamped(JointState(position=[5.0]), 2_000_000))
        assert driver._pub_ao.stamps == []                        # side B still to come
        driver._on_command(1, _stamped(JointState(position=[5.0]), 2_000_000))
        driver._on_command(1, _stamped(JointState(position=[5.0]), 2_000_000))
        assert driver._pub_ao.stamps == [2_000_000]               # once, with its stamp
        assert driver.stats.answered == 1
        for slot, ns in ((0, 2), (1, 2), (1, 2), (1, 4), (0, 4)):  # reference 0, angle 1
            loop._on_input(slot, _stamped(JointState(position=[0.0]), ns))
        assert loop._pub.stamps == [2, 4]
    finally:
        destroy_nodes(nodes)
        rclpy.try_shutdown(context=ctx)
