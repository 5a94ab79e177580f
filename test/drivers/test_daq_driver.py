"""The DAQ driver: sample checks, command clamping, the watchdog and venting.

The driver runs on a fake backend (samples pushed by the test, writes recorded); valve commands
reach it over its real topics from a test publisher, its outputs are read back by subscribers,
and its ``/diagnostics`` too.
"""
import math
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure, JointState

from dualpam_control.nodes.pressure_loop import PressureLoopNode
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.daq.backend import DaqBackend
from dualpam_drivers.nodes.daq_driver import DaqDriverNode
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes

T_NS = 2_000_000
WATCHDOG = 4


class FakeBackend(DaqBackend):
    def __init__(self):
        super().__init__((0.0, 0.0))
        self.writes = []
        self.latest = None
        self.closed = False

    def open(self, node, on_sample):
        self.on_sample = on_sample

    def read_inputs(self):
        return self.latest

    def push(self, stamp, volts):
        self.latest = (stamp, volts)
        self.on_sample()

    def write_outputs(self, stamp_ns, volts):
        self.writes.append((stamp_ns, tuple(volts)))

    def close(self):
        self.closed = True


def volts(angle_deg=10.0, p_a=100.0, p_b=50.0):
    return (float(scaling.angle_deg_to_volts(angle_deg)),
            float(scaling.pressure_kpa_to_volts(p_a)), float(scaling.pressure_kpa_to_volts(p_b)))


def make_rig(lockstep, timeout_ms=20.0):
    """Driver on a fake backend, a probe publishing commands and reading the outputs."""
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor('events', context)
    backend = FakeBackend()
    driver = DaqDriverNode(backend=backend, context=context, parameter_overrides=[
        Parameter('watchdog_samples', value=WATCHDOG), Parameter('lockstep', value=lockstep),
        Parameter('watchdog_timeout_ms', value=timeout_ms)])
    probe = rclpy.create_node('probe', context=context)
    seen = {'a': [], 'b': [], 'angle': [], 'diagnostics': []}
    probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen['diagnostics'].extend(
        st for st in m.status if st.name == '/daq_driver'), 10)
    qos = wire.sample_sub_qos(True)
    for side in wire.SIDES:
        probe.create_subscription(FluidPressure, wire.side_topic(side, wire.PRESSURE),
                                  lambda m, s=side: seen[s].append(
                                      (wire.stamp_ns(m.header), m.fluid_pressure)), qos)
    probe.create_subscription(JointState, wire.JOINT_STATES, lambda m: seen['angle'].append(
        (wire.stamp_ns(m.header), m.position[0])), qos)
    cmd = {s: probe.create_publisher(JointState, wire.side_topic(s, wire.VALVE_COMMAND),
                                     wire.SAMPLE_PUB_QOS) for s in wire.SIDES}
    for n in (driver, probe):
        ex.add_node(n)

    def spin(seconds=0.1):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)

    def wait(pred, timeout_s=5.0):
        end = time.monotonic() + timeout_s
        while not pred() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        return pred()

    def command(side, stamp, v):
        cmd[side].publish(wire.joint_state(stamp, (f'valve_{side}',), (v,),
                                           frame_id=driver.graph.id))

    assert wait(lambda: driver.count_subscribers(wire.JOINT_STATES) >= 1
                and all(p.get_subscription_count() >= 1 for p in cmd.values()))
    yield driver, backend, seen, command, spin, wait, context
    ex.shutdown()
    destroy_nodes((driver, probe))
    rclpy.try_shutdown(context=context)


#: The real-time rig's sample timeout, ms: long beside this test's own spin jitter.
TIMEOUT_MS = 200.0


@pytest.fixture
def rig():
    yield from make_rig(lockstep=True)


@pytest.fixture
def realtime_rig():
    yield from make_rig(lockstep=False, timeout_ms=TIMEOUT_MS)


def test_samples_converted_to_si_and_stamped(rig):
    driver, backend, seen, command, spin, wait, _ = rig
    backend.push(5 * T_NS, volts(12.0, 200.0, 30.0))
    assert wait(lambda: seen['a'] and seen['b'] and seen['angle'])
    assert seen['a'] == [(5 * T_NS, pytest.approx(200e3 + 101325.0))]
    assert seen['b'] == [(5 * T_NS, pytest.approx(30e3 + 101325.0))]
    assert seen['angle'] == [(5 * T_NS, pytest.approx(math.radians(12.0)))]


def test_bad_samples_are_rejected_and_never_published(rig):
    driver, backend, seen, command, spin, wait, _ = rig
    bad = [(math.nan, 1.4, 1.2),                      # not finite
           (10.0, 1.4, 1.2),                          # AI board saturated
           (0.5, 0.1, 1.2),                           # pressure sensor A below its range
           (0.5, 1.4, 7.0),                           # pressure sensor B above its range
           (float(scaling.angle_deg_to_volts(150.0)), 1.4, 1.2)]   # angle out of range
    for k, v in enumerate(bad, start=1):
        backend.push(k * T_NS, v)
    backend.push(10 * T_NS, volts())
    assert wait(lambda: len(seen['angle']) == 1)
    spin(0.1)
    assert [s for s, _ in seen['a']] == [s for s, _ in seen['angle']] == [10 * T_NS]
    faults = driver.monitor.total_faults
    assert faults['nonfinite_sample'] == 1 and faults['saturated_sample'] == 1
    assert faults['pressure_out_of_range'] == 2 and faults['angle_out_of_range'] == 1
    # nothing but venting answered: 6 samples without a command exceed the watchdog (4)
    assert backend.writes and all(v == (0.0, 0.0) for _, v in backend.writes)
    assert driver.vented


def test_commands_matched_by_stamp_clamped_and_nan_dropped(rig):
    driver, backend, seen, command, spin, wait, _ = rig
    backend.push(1 * T_NS, volts())
    command('a', 1 * T_NS, 12.5)                      # above the AO range: clamped to 10 V
    command('b', 1 * T_NS, -3.0)                      # below: clamped to 0 V
    assert wait(lambda: len(backend.writes) == 1)
    assert backend.writes[0] == (1 * T_NS, (10.0, 0.0))
    backend.push(2 * T_NS, volts())
    command('a', 2 * T_NS, math.nan)                  # dropped, never written
    command('b', 2 * T_NS, 6.0)
    command('a', 99 * T_NS, 7.0)                      # answers no sample: dropped
    spin(0.2)
    assert driver.monitor.total_faults['nonfinite_command'] == 1
    assert driver.monitor.total_faults['unmatched_command'] == 1
    assert driver.monitor.total_faults['clamped_command'] == 2
    assert all(math.isfinite(v) for _, vs in backend.writes for v in vs)
    assert len(backend.writes) == 1                   # side a never answered sample 2
    command('a', 2 * T_NS, 4.0)
    assert wait(lambda: len(backend.writes) == 2)
    assert backend.writes[1] == (2 * T_NS, (4.0, 6.0))


def test_watchdog_vents_after_its_bound_and_resumes(rig):
    driver, backend, seen, command, spin, wait, _ = rig
    backend.push(T_NS, volts())
    command('a', T_NS, 6.0)
    command('b', T_NS, 4.0)
    assert wait(lambda: len(backend.writes) == 1)
    for k in range(2, 2 + WATCHDOG):                  # WATCHDOG samples without commands
        backend.push(k * T_NS, volts())
    spin(0.05)
    assert not driver.vented and len(backend.writes) == 1
    k = 2 + WATCHDOG                                  # one more: stale for WATCHDOG + 1
    backend.push(k * T_NS, volts())
    assert driver.vented
    assert backend.writes[-1] == (k * T_NS, (0.0, 0.0))
    backend.push((k + 1) * T_NS, volts())             # still vented, every sample
    assert backend.writes[-1] == ((k + 1) * T_NS, (0.0, 0.0))
    command('a', (k + 2) * T_NS, 5.5)
    backend.push((k + 2) * T_NS, volts())
    command('a', (k + 2) * T_NS, 5.5)
    command('b', (k + 2) * T_NS, 5.2)
    assert wait(lambda: backend.writes[-1] == ((k + 2) * T_NS, (5.5, 5.2)))
    assert not driver.vented


@pytest.mark.slow
def test_clock_watchdog_vents_a_silent_sample_stream_and_reports_why(realtime_rig):
    """Real time: no sample for watchdog_timeout_ms vents both PAMs, without waiting for a
    sample, and /diagnostics says ERROR with the reason; fresh samples answered by both sides
    resume the commands, and the level returns to OK."""
    driver, backend, seen, command, spin, wait, _ = realtime_rig
    backend.push(T_NS, volts())
    t_last = time.monotonic()
    command('a', T_NS, 6.0)
    command('b', T_NS, 4.0)
    assert wait(lambda: len(backend.writes) == 1)
    assert backend.writes[0] == (T_NS, (6.0, 4.0)) and not driver.vented
    assert wait(lambda: driver.vented, timeout_s=10)
    assert time.monotonic() - t_last > TIMEOUT_MS * 1e-3     # not before the bound
    assert backend.writes[1] == (T_NS, (0.0, 0.0))           # the newest sample, vented
    assert driver.vent_reason.startswith('no samples for ')
    assert int(driver.vent_reason.split()[3]) >= TIMEOUT_MS
    assert wait(lambda: any(st.level == DiagnosticStatus.ERROR for st in seen['diagnostics']))
    error = next(st for st in seen['diagnostics'] if st.level == DiagnosticStatus.ERROR)
    assert error.message.startswith('vented by the watchdog: no samples for ')
    assert int(error.message.split()[-2]) >= TIMEOUT_MS
    # the samples come back: vented until both sides answer the newest
    backend.push(2 * T_NS, volts())
    command('a', 2 * T_NS, 5.5)
    spin(0.05)
    assert driver.vented and backend.writes[-1][1] == (0.0, 0.0)
    command('b', 2 * T_NS, 5.2)
    assert wait(lambda: backend.writes[-1] == (2 * T_NS, (5.5, 5.2)))
    assert not driver.vented and driver.vent_reason is None
    assert driver.monitor.total_faults['watchdog_vent'] == 1
    n_vent_writes = sum(v == (0.0, 0.0) for _, v in backend.writes)
    seen['diagnostics'].clear()
    end = time.monotonic() + 5           # keep it fed (less than the timeout apart)
    while time.monotonic() < end and not any(st.level == DiagnosticStatus.OK
                                             for st in seen['diagnostics']):
        k = backend.writes[-1][0] // T_NS + 1
        backend.push(k * T_NS, volts())
        command('a', k * T_NS, 5.5)
        command('b', k * T_NS, 5.2)
        wait(lambda: backend.writes[-1][0] == k * T_NS, timeout_s=TIMEOUT_MS * 1e-3 / 2)
    assert any(st.level == DiagnosticStatus.OK and st.message == 'ok'
               for st in seen['diagnostics'])
    assert sum(v == (0.0, 0.0) for _, v in backend.writes) == n_vent_writes


def test_close_vents_both_pams(rig):
    driver, backend, seen, command, spin, wait, _ = rig
    backend.push(T_NS, volts())
    command('a', T_NS, 9.0)
    command('b', T_NS, 9.0)
    assert wait(lambda: len(backend.writes) == 1)
    driver.close()
    assert backend.writes[-1] == (T_NS, (0.0, 0.0)) and backend.closed


def test_pressure_loop_does_not_answer_a_nan_sample():
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor('events', context)
    nodes = []
    try:
        loop = PressureLoopNode(context=context, namespace='/pam_a', parameter_overrides=[
            Parameter('graph_id', value='g1')])
        probe = rclpy.create_node('probe', context=context)
        nodes = [loop, probe]
        got = []
        probe.create_subscription(JointState, wire.side_topic('a', wire.VALVE_COMMAND),
                                  lambda m: got.append((wire.stamp_ns(m.header), m.position[0])),
                                  10)
        pub = probe.create_publisher(FluidPressure, wire.side_topic('a', wire.PRESSURE), 10)
        for n in (loop, probe):
            ex.add_node(n)
        end = time.monotonic() + 5
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        # first sample uses p_start = 0 kPa; the second is NaN; the third again finite
        for k, p in ((1, 101325.0 + 20e3), (2, math.nan), (3, 101325.0 + 20e3)):
            pub.publish(wire.fluid_pressure(k * T_NS, p, frame_id='g1'))
        end = time.monotonic() + 1
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        assert [s for s, _ in got] == [T_NS]          # k=3 has no P_d(2): no answer either
        assert math.isfinite(got[0][1]) and got[0][1] < 5.0   # 20 kPa above 0 kPa: exhaust
        assert loop.monitor.total_faults['nonfinite_sample'] == 1
    finally:
        ex.shutdown()
        destroy_nodes(nodes)
        rclpy.try_shutdown(context=context)
