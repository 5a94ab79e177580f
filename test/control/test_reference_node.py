"""The reference node: one value per sample at the sample's time, started at launch or by
``~/start``; and the 1 Hz diagnostics every node publishes."""
import math
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from dualpam_control.nodes.reference import ReferenceNode
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import diagnostic_values, make_executor
from dualpam_drivers.ros.teardown import destroy_nodes

T_NS = 2_000_000


def test_reference_holds_until_start_then_follows_the_sinusoid():
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor('events', context)
    nodes = []
    try:
        ref = ReferenceNode(context=context, parameter_overrides=[
            Parameter('autostart', value=False), Parameter('period_s', value=1.0),
            Parameter('lockstep', value=True), Parameter('graph_id', value='g1')])
        probe = rclpy.create_node('probe', context=context)
        nodes = [ref, probe]
        got, diags = {}, []
        probe.create_subscription(JointState, wire.REFERENCE, lambda m: got.__setitem__(
            wire.stamp_ns(m.header), m.position[0]), wire.sample_sub_qos(True))
        probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
        samples = probe.create_publisher(JointState, wire.JOINT_STATES, wire.SAMPLE_PUB_QOS)
        start = probe.create_client(Trigger, '/reference/start')
        for n in (ref, probe):
            ex.add_node(n)

        def spin_until(pred, timeout_s=5.0):
            end = time.monotonic() + timeout_s
            while not pred() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            return pred()

        assert spin_until(lambda: samples.get_subscription_count() >= 1
                          and start.service_is_ready())

        def sample(k):
            samples.publish(wire.joint_state(k * T_NS, ('bend',), (0.0,), frame_id='g1'))
            assert spin_until(lambda: k * T_NS in got)

        for k in range(3):                      # not started: the t = 0 value, 30 deg
            sample(k)
            assert math.isclose(got[k * T_NS], math.radians(30.0))
        future = start.call_async(Trigger.Request())
        assert spin_until(future.done) and future.result().success
        for k in (3, 4, 3 + 125):               # started at sample 3: t = (k - 3) * 2 ms
            sample(k)
            t = (k - 3) * 0.002
            expected = 30.0 + 20.0 * math.sin(2 * math.pi * t / 1.0)
            assert math.isclose(got[k * T_NS], math.radians(expected), rel_tol=1e-12)
        assert math.isclose(got[128 * T_NS], math.radians(50.0), rel_tol=1e-9)  # quarter period
        def reports():
            return [diagnostic_values(s) for d in diags for s in d.status if s.name == '/reference']
        assert spin_until(lambda: any(v['cycles'] == 6 for v in reports()), timeout_s=3.0)
        for key in ('rate_hz', 'compute_mean_us', 'compute_max_us', 'input_age_mean_ms'):
            assert key in reports()[-1]
    finally:
        ex.shutdown()
        destroy_nodes(nodes)
        rclpy.try_shutdown(context=context)


def test_reference_beyond_the_rig_is_refused_live_and_nothing_changes(tmp_path):
    """Each value within its descriptor, the reference they make beyond the rig's angle range:
    refused with the reason; the generator and the values stay as they were."""
    table = tmp_path / 'far.csv'
    table.write_text('time_s,angle_deg\n0,10\n10,1e6\n')
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        ref = ReferenceNode(context=context)
        (ok,) = ref.set_parameters([Parameter('center_deg', value=90.0)])     # 70 .. 110 deg
        assert ok.successful, ok.reason
        (res,) = ref.set_parameters([Parameter('amplitude_deg', value=90.0)])
        accepted = ref.params.config
        assert not res.successful and 'spans 0 .. 180 deg' in res.reason
        assert ref.params.values['amplitude_deg'] == 20.0 and ref.params.config is accepted
        (ok,) = ref.set_parameters([Parameter('table_csv', value=str(table))])  # kind sinusoid
        assert ok.successful, ok.reason
        (res,) = ref.set_parameters([Parameter('kind', value='table')])
        assert not res.successful and res.reason.startswith(f'table_csv {table}: the reference '
                                                            'spans 10 .. 1e+06 deg')
        assert ref.params.values['kind'] == 'sinusoid'
        assert ref.params.config.generator.bounds == (70.0, 110.0)
        destroy_nodes([ref])
    finally:
        rclpy.try_shutdown(context=context)
