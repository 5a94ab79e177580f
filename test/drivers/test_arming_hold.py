"""The loops hold at their start while the real rig is not armed, and start from it when it is.

Pure: `ArmingHold` from the driver's states.  The simulated graph's loops do not subscribe
(``hold_while_disarmed`` false by default); config/rig.yaml turns it on.  Nodes: side A's
position and pressure loops with it on, on one executor, fed samples with a 40 deg error and
the latched arming state of a stand-in driver; while disarmed every P_d is the start pressure
and every valve command the centre voltage, and the first answer once armed is the
compensator's first sample from its start (hand-computed from paper Sec. III's outer loop,
below).
"""
import time

import pytest
import rclpy
import yaml
from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import String

from dualpam_control.nodes.position_loop import PositionLoopNode
from dualpam_control.nodes.pressure_loop import PressureLoopNode
from dualpam_drivers import rig, units
from dualpam_drivers.daq.arming_hold import ArmingHold
from dualpam_drivers.daq.rig_safety import ARMED, DISARMED, ESTOP, TRIPPED
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes

from helpers import ROOT

KP0, KI, T = 0.08, 2e-5, 2e-3            # the paper's K_P(0), K_I (Table I) and period
THETA_D, THETA = 40.0, 0.0               # deg: an error the vented plate cannot follow
GRAPH_ID = 'g1'                          # the loops' graph, carried by the stand-in's samples


def test_the_simulated_graph_never_subscribes_and_the_rig_file_turns_it_on(context):
    pos = PositionLoopNode(context=context)          # the declared default: the simulation
    try:
        subscribed = {t for t, _ in pos.get_subscriber_names_and_types_by_node(
            pos.get_name(), pos.get_namespace())}
        assert wire.DRIVER_ARMING_STATE not in subscribed and wire.JOINT_STATES in subscribed
    finally:
        destroy_nodes([pos])
    rig_file = yaml.safe_load((ROOT / 'config' / 'rig.yaml').read_text())
    for exe in ('position_loop', 'pressure_loop'):
        assert rig_file[f'/**/{exe}']['ros__parameters']['hold_while_disarmed'] is True


def test_holding_follows_the_drivers_state():
    hold = ArmingHold()
    assert hold.holding                              # no state from the driver yet: fail safe
    for state, holding in ((DISARMED, True), (ARMED, False), (TRIPPED, True), (ARMED, False),
                           (ESTOP, True)):
        assert hold.update(state) is None
        assert hold.holding is holding, state
    problem = hold.update('armd')
    assert 'armd' in problem and hold.holding        # unknown: fail safe


@pytest.fixture
def loops():
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = make_executor('events', context)
    hold = [Parameter('hold_while_disarmed', value=True),      # as config/rig.yaml sets it
            Parameter('graph_id', value=GRAPH_ID)]
    pos = PositionLoopNode(context=context, namespace='/pam_a', parameter_overrides=hold)
    prs = PressureLoopNode(context=context, namespace='/pam_a', parameter_overrides=hold)
    io = rclpy.create_node('stand_in_driver', context=context)
    got = {'pd': {}, 'volts': {}}
    pubs = {
        'state': io.create_publisher(String, wire.DRIVER_ARMING_STATE, wire.ARMING_QOS),
        'angle': io.create_publisher(JointState, wire.JOINT_STATES, 10),
        'reference': io.create_publisher(JointState, wire.REFERENCE, 10),
        'pressure': io.create_publisher(FluidPressure, wire.side_topic('a', wire.PRESSURE), 10),
    }
    io.create_subscription(FluidPressure, wire.side_topic('a', wire.PRESSURE_REFERENCE),
                           lambda m: got['pd'].__setitem__(wire.stamp_ns(m.header), m), 10)
    io.create_subscription(JointState, wire.side_topic('a', wire.VALVE_COMMAND),
                           lambda m: got['volts'].__setitem__(wire.stamp_ns(m.header), m), 10)
    for node in (pos, prs, io):
        executor.add_node(node)

    def spin_until(predicate, timeout_s=10.0):
        end = time.monotonic() + timeout_s
        while not predicate() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        return predicate()

    def sample(k):
        """Sample k: angle, reference and pressure; returns (P_d [kPa gauge], volts)."""
        stamp = k * 2_000_000
        pubs['reference'].publish(wire.joint_state(stamp, ('theta_d',),
                                                   (units.deg_to_rad(THETA_D),),
                                                   frame_id=GRAPH_ID))
        pubs['angle'].publish(wire.joint_state(stamp, ('bend',), (units.deg_to_rad(THETA),),
                                               frame_id=GRAPH_ID))
        assert spin_until(lambda: stamp in got['pd']), f'no P_d for sample {k}'
        pubs['pressure'].publish(wire.fluid_pressure(stamp, rig.P_ATM_PA + 50e3,
                                                     frame_id=GRAPH_ID))
        assert spin_until(lambda: stamp in got['volts']), f'no valve command for sample {k}'
        return (units.pa_abs_to_kpa_gauge(got['pd'][stamp].fluid_pressure, rig.P_ATM_PA),
                got['volts'][stamp].position[0])

    def state(value):
        pubs['state'].publish(String(data=value))
        assert spin_until(lambda: pos._arming.state == value and prs._arming.state == value)

    def matched():
        return all(p.get_subscription_count() > 0 for p in pubs.values())

    assert spin_until(matched), 'the loops never subscribed'
    yield sample, state, pos
    executor.shutdown()
    destroy_nodes((pos, prs, io))
    rclpy.try_shutdown(context=context)


def test_loops_hold_at_the_start_until_armed_and_start_from_it(loops):
    sample, state, pos = loops
    start = pos.params.config.p_start_kpa
    assert sample(1) == (pytest.approx(start, abs=1e-6), rig.VALVE_CENTRE_V)  # no state yet
    state(DISARMED)
    for k in range(2, 40):
        p_kpa, volts = sample(k)
        assert p_kpa == pytest.approx(start, abs=1e-6), k    # no wind-up from the 40 deg
        assert volts == rig.VALVE_CENTRE_V, k
    state(ARMED)
    e = THETA_D - THETA
    first, _ = sample(40)                 # the first sample from the start: d1 = 0, K_P(0)
    assert first == pytest.approx(start + KP0 * e + KI * T * e, abs=1e-6)
    second, volts = sample(41)            # it accumulates from there (d1 = 0: the reference holds)
    assert second == pytest.approx(first + KP0 * e + KI * T * 2 * e, abs=1e-6)
    assert volts != rig.VALVE_CENTRE_V
    state(TRIPPED)                        # a trip holds again, at the start
    assert sample(42)[0] == pytest.approx(start, abs=1e-6)
