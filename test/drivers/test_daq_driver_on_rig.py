"""The DAQ driver on the Contec backend (fake libcaio, free-running board clock): arming, trips.

The test sets the fake AI board's input volts directly (no plant) and a probe node answers
every pressure sample with a valve command of its own; the AO board's volts, the latched
``~/arming_state`` topic and ``/diagnostics`` are read back independently.

- the rig starts disarmed with the valves at safe_v whatever the loops command; ``~/arm``
  lets the commands through, ``~/disarm`` and ``~/estop`` vent again (estop latched, shown as
  an ERROR on diagnostics), and a late subscriber still gets the state;
- ``~/arm`` is refused, with the reason, for a broken pressure-sensor wire and for silent loops;
- each trip (overpressure, broken wire, angle out of range, the driver's watchdog, a FIFO
  overflow) vents at once, latches while its cause is gone, and is counted exactly once on
  diagnostics with its reason; the board fault blocks arming until restart.
"""
import itertools
import math
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from dualpam_drivers.nodes.daq_driver import DaqDriverNode
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.topics import DIAGNOSTICS, in_graph

AI, AO = 'AIO000', 'AIO001'
COMMAND_V = 7.0                          # what the probe commands on both valves, V
#: The sensors at rest: 0 kPa gauge on both (1 V), the angle at 10 deg (0.05 V/deg).
REST = {0: 1.0, 1: 1.0, 2: 0.5}
#: Each test's driver gets a namespace of its own, so no state, service or diagnostics of an
#: earlier test's driver (still known to DDS for a moment) can reach it.
_NAMESPACES = (f'/rig{n}' for n in itertools.count(1))


def driver_overrides(board):
    """Driver parameters: the fake board, the angle on AI channel 2 (0.05 V/deg), and bounds
    wide enough that a loaded machine never trips them by accident."""
    rig = {'library': str(board.library), 'guardian': False, 'angle_source': 'ai',
           'angle_cal_raw_2': 4.5, 'clock_timeout_samples': 1000, 'max_backlog_samples': 1000}
    return ([Parameter('backend', value='contec'), Parameter('watchdog_samples', value=250),
             Parameter('watchdog_timeout_ms', value=1000.0)]
            + [Parameter(f'rig.{k}', value=v) for k, v in rig.items()])


class Rig:
    """Driver + probe + independent readers on one executor, in a DDS domain of their own."""

    def __init__(self, board, domain_id):
        self.board = board
        board.set_ai(AI, REST)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.ex = make_executor('events', self.context)
        self.ns = next(_NAMESPACES)
        self.driver = DaqDriverNode(context=self.context, namespace=self.ns,
                                    parameter_overrides=driver_overrides(board))
        self.probe = rclpy.create_node('probe', context=self.context)
        self.answering = True
        self.pubs = [self.probe.create_publisher(
            JointState, in_graph(self.ns, wire.side_topic(s, wire.VALVE_COMMAND)), 10)
            for s in wire.SIDES]
        for i, side in enumerate(wire.SIDES):
            self.probe.create_subscription(
                FluidPressure, in_graph(self.ns, wire.side_topic(side, wire.PRESSURE)),
                lambda m, i=i: self._answer(i, m), wire.sample_sub_qos(False))
        self.diagnostics = []
        self.probe.create_subscription(DiagnosticArray, in_graph(self.ns, DIAGNOSTICS),
                                       self._on_diag, 10)
        self.clients = {name: self.probe.create_client(Trigger, f'{self.ns}/daq_driver/{name}')
                        for name in ('arm', 'disarm', 'estop')}
        for node in (self.driver, self.probe):
            self.ex.add_node(node)
        self.states = []
        self.subscribe_states()

    def subscribe_states(self):
        """A subscriber of the latched state (transient local, as the driver publishes)."""
        self.states = []
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.probe.create_subscription(String, f'{self.ns}/daq_driver/arming_state',
                                       lambda m: self.states.append(m.data), qos)

    def _answer(self, i, msg):
        if self.answering:
            self.pubs[i].publish(wire.joint_state(wire.stamp_ns(msg.header), ('valve',),
                                                  (COMMAND_V,), frame_id=self.driver.graph.id))

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == f'{self.ns}/daq_driver':
                self.diagnostics.append((st.level, st.message,
                                         {kv.key: kv.value for kv in st.values}))

    def spin_until(self, predicate, timeout_s=10.0):
        end = time.monotonic() + timeout_s
        while not predicate():
            assert time.monotonic() < end, 'timed out'
            self.ex.spin_once(timeout_sec=0.01)

    def call(self, name):
        assert self.clients[name].wait_for_service(timeout_sec=5.0)
        future = self.clients[name].call_async(Trigger.Request())
        self.spin_until(future.done)
        return future.result()

    def ao(self):
        return tuple(self.board.ao(AO)[:2])

    def next_diagnostics(self):
        """The driver's next ``/diagnostics`` report (published after now)."""
        n = len(self.diagnostics)
        self.spin_until(lambda: len(self.diagnostics) > n, 5.0)
        return self.diagnostics[-1]

    def wait_ao(self, volts):
        self.spin_until(lambda: self.ao() == pytest.approx(volts, abs=1e-3))

    def close(self):
        self.driver.close()
        self.ex.shutdown()
        destroy_nodes((self.driver, self.probe))
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def rig(board, quiet_domain_id):
    r = Rig(board, quiet_domain_id)
    yield r
    r.close()


def test_starts_disarmed_and_the_services_arm_disarm_and_estop(rig):
    rig.spin_until(lambda: rig.states == ['disarmed'])
    rig.spin_until(lambda: rig.driver.latency_summary()['answered'] > 50)
    assert rig.ao() == (0.0, 0.0)            # safe_v, whatever the probe commands
    reply = rig.call('arm')
    assert reply.success, reply.message
    rig.wait_ao((COMMAND_V, COMMAND_V))
    assert rig.states[-1] == 'armed'
    assert rig.call('arm').message == 'already armed'
    reply = rig.call('disarm')
    assert reply.success and 'disarmed' in reply.message
    rig.wait_ao((0.0, 0.0))
    assert rig.call('arm').success
    rig.wait_ao((COMMAND_V, COMMAND_V))
    reply = rig.call('estop')
    assert reply.success and 'estop' in reply.message
    rig.wait_ao((0.0, 0.0))
    level, message, values = rig.next_diagnostics()
    assert (level, message) == (DiagnosticStatus.ERROR, 'rig estop: estop requested')
    assert values['rig.arming'] == 'estop'
    rig.subscribe_states()                   # a late subscriber gets the newest state
    rig.spin_until(lambda: rig.states == ['estop'])
    assert rig.call('arm').success           # re-arming releases an estop
    rig.wait_ao((COMMAND_V, COMMAND_V))
    assert rig.states[-1] == 'armed'


def test_arming_is_refused_with_a_bad_sensor_or_silent_loops(rig):
    rig.spin_until(lambda: rig.driver.latency_summary()['answered'] > 20)
    rig.board.set_ai(AI, {1: 0.3})           # sensor B: broken wire (below 0.75 V)
    rig.spin_until(lambda: rig.driver.backend.reading.pressure_v[1] < 0.5)
    reply = rig.call('arm')
    assert not reply.success
    assert 'pressure sensor B reads 0.30' in reply.message
    rig.board.set_ai(AI, REST)
    rig.answering = False                    # the loops fall silent: the watchdog vents
    rig.spin_until(lambda: rig.driver.vented)
    rig.spin_until(lambda: rig.driver.backend.safety.problem is None)
    reply = rig.call('arm')
    assert not reply.success and 'no valve commands' in reply.message
    assert rig.states == ['disarmed']
    assert rig.ao() == (0.0, 0.0)


@pytest.mark.slow
@pytest.mark.parametrize('kind, cause', [
    ('overpressure', {0: 1.0 + 800.0 / 250.0}),                # PAM A at 800 kPa > 750
    ('pressure_sensor', {0: 0.2}),                             # sensor A wire broken
    ('angle_range', {2: 0.05 * 120.0}),                        # 120 deg > 100 deg
    ('watchdog', None),                                        # the loops fall silent
])
def test_each_trip_vents_latches_and_is_reported_once(rig, kind, cause):
    rig.spin_until(lambda: rig.driver.latency_summary()['answered'] > 20)
    assert rig.call('arm').success
    rig.wait_ao((COMMAND_V, COMMAND_V))
    if kind == 'watchdog':
        rig.answering = False
    else:
        rig.board.set_ai(AI, cause)
    rig.spin_until(lambda: rig.states[-1] == 'tripped')
    assert rig.ao() == (0.0, 0.0)
    if kind == 'watchdog':
        rig.answering = True
    else:
        rig.board.set_ai(AI, REST)
        rig.spin_until(lambda: rig.driver.backend.safety.problem is None)
    for _ in range(2):                       # latched, and counted once, report after report
        level, message, values = rig.next_diagnostics()
        assert level == DiagnosticStatus.ERROR and message.startswith(f'rig tripped: {kind}: ')
        assert values['rig.arming'] == 'tripped'
        assert values['rig.trip_reason'].startswith(f'{kind}: ')
        assert values[f'rig.trips.{kind}'] == '1'
        assert rig.ao() == (0.0, 0.0)
    assert rig.states.count('tripped') == 1
    if kind != 'watchdog':                   # (re-arming after it needs an on-time answer)
        assert rig.call('arm').success       # the cause is gone: re-arm
        rig.wait_ao((COMMAND_V, COMMAND_V))


def test_a_board_fault_latches_until_restart(rig):
    rig.spin_until(lambda: rig.driver.latency_summary()['answered'] > 20)
    assert rig.call('arm').success
    rig.board.overflow(AI)
    rig.spin_until(lambda: rig.states[-1] == 'tripped')
    assert rig.ao() == (0.0, 0.0)
    reply = rig.call('arm')
    assert not reply.success and 'fifo_overflow' in reply.message and 'restart' in reply.message
    level, message, values = rig.next_diagnostics()
    assert values['rig.trips.fifo_overflow'] == '1' and level == DiagnosticStatus.ERROR
    assert math.isfinite(float(values['rig.overrun']))
