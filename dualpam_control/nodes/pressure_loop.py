"""`pressure_loop` node, one per PAM: pressure and pressure reference -> valve command.

The inner loop of the core (`PressureLoop`: PID around the valve centre, clamped to the valve
range; one compiled step per sample, `PressureLoop.update_one`) runs once per
pressure sample (``pressure``, `sensor_msgs/FluidPressure`, Pa absolute)
and publishes ``valve_command`` (`sensor_msgs/JointState`, ``valve_<side>``, V) stamped with
the sample it answers.  This is the graph's critical path: sample -> driver -> here -> driver.

Which P_d (``pressure_reference``) answers sample k, in lockstep and in real time, is the
core's reference-delay policy (`dualpam_control.core.reference_delay`, parameters
``reference_delay_samples`` and ``reference_timeout_samples``).  A repeated sample is answered
by repeating the answer (`StampGate`).

With ``hold_while_disarmed`` (config/rig.yaml) the loop holds (cleared, the centre voltage)
while the driver's latched ``/daq_driver/arming_state`` is not ``armed``, and until it first
arrives (`ArmingWatch`).

Only samples and references of the loop's own graph are taken (`GraphIdentity`); the graph is
the namespace above the loop's (``/pam_a`` -> ``/``, ``/arm1/pam_a`` -> ``/arm1``).
"""
import math

from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, JointState

from dualpam_control.core.pressure_loop import PressureLoop
from dualpam_control.core.pressure_loop_config import SPECS, PressureLoopConfig
from dualpam_control.core.reference_delay import ReferenceDelay
from dualpam_drivers import units
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.arming_watch import ArmingWatch
from dualpam_drivers.ros.executable import run_main
from dualpam_drivers.ros.graph_identity import GraphIdentity
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import CycleMonitor, run_nodes
from dualpam_drivers.sampling.stamp_gate import Arrival, StampGate
from dualpam_drivers.topics import graph_namespace

__all__ = ['PressureLoopNode', 'main']


class PressureLoopNode(Node):
    """One PAM's inner loop over the core `PressureLoop`."""

    def __init__(self, **kwargs) -> None:
        super().__init__('pressure_loop', **kwargs)
        self._loop = None
        self.params = ValidatedParameters(self, SPECS, PressureLoopConfig.from_values,
                                          self._apply)
        cfg = self.params.config
        # answers are refilled in turn: the gate keeps the newest, the delay may hold one
        self._answers = wire.JointStateRing((f'valve_{cfg.side}',))
        graph_ns = graph_namespace(self.get_namespace(), per_pam=True)
        self.monitor = CycleMonitor(self, graph_ns, extra=lambda: {
            'holding_disarmed': self._arming.holding})
        self.graph = GraphIdentity(self, graph_ns, outgoing=self._answers.messages)
        qos = wire.sample_sub_qos(cfg.lockstep)
        self._pub = self.create_publisher(JointState, wire.VALVE_COMMAND,
                                          wire.sample_pub_qos(cfg.lockstep))
        self.create_subscription(FluidPressure, wire.PRESSURE, self._on_pressure, qos)
        self.create_subscription(FluidPressure, wire.PRESSURE_REFERENCE, self._on_reference,
                                 qos)
        # the rig (config/rig.yaml); the simulation has no arming
        self._arming = ArmingWatch(self, cfg.hold_while_disarmed, graph_ns)
        self._gate = StampGate()         # answers: the newest published command
        self._delay = ReferenceDelay(cfg.delay, cfg.p_start_kpa, cfg.timeout_samples,
                                     cfg.lockstep)

    def _apply(self, cfg: PressureLoopConfig):
        if self._loop is None:
            self._loop = PressureLoop(cfg.gains, cfg.centre_v, cfg.v_min, cfg.v_max)
            PressureLoop.compile_now()
        else:
            self._loop.gains = cfg.gains
        # read per sample: kept as plain attributes (a parameter change comes through here)
        self._p_atm_pa, self._dt_s = cfg.p_atm_pa, cfg.sample_period_s

    def _on_pressure(self, msg):
        t0 = CycleMonitor.begin()
        if not self.graph.ours(msg, wire.PRESSURE):
            return
        stamp = wire.stamp_ns(msg.header)
        arrival = self._gate.arrive(stamp)
        if arrival is Arrival.REPEAT:    # a retransmission: repeat the answer
            for answer in self._gate.answers:
                self._pub.publish(answer)
            return
        if arrival is Arrival.OUT_OF_ORDER:
            self.monitor.fault('out_of_order_sample')
        if arrival is not Arrival.NEW:
            return
        p_kpa = units.pa_abs_to_kpa_gauge(msg.fluid_pressure, self._p_atm_pa)
        if not math.isfinite(p_kpa):
            self.monitor.fault('nonfinite_sample')
            return
        self._gate.accept(stamp)
        choice = self._delay.sample(stamp, (stamp, p_kpa, t0))
        if choice.fault is not None:
            self.monitor.fault(choice.fault)
        if choice.p_ref_kpa is not None:
            self._answer(stamp, p_kpa, t0, choice.p_ref_kpa)

    def _answer(self, stamp, p_kpa, t0, p_ref_kpa):
        if self._arming.holding:         # the rig is vented: hold at the centre, cleared
            self._loop.reset()
            volts = float(self._loop.volts)
        else:
            volts = self._loop.update_one(p_ref_kpa, p_kpa, self._dt_s)
        msg = self._answers.fill(stamp, (volts,))
        if not self._delay.hold((msg, stamp, t0)):
            self._send(msg, stamp, t0)

    def _send(self, msg, stamp, t0):
        self._gate.remember(stamp, msg)
        self._pub.publish(msg)
        self.monitor.end(t0, (self.get_clock().now().nanoseconds - stamp) * 1e-9)

    def _on_reference(self, msg):
        if not self.graph.ours(msg, wire.PRESSURE_REFERENCE):
            return
        stamp = wire.stamp_ns(msg.header)
        p_kpa = units.pa_abs_to_kpa_gauge(msg.fluid_pressure, self._p_atm_pa)
        if not math.isfinite(p_kpa):
            self.monitor.fault('nonfinite_reference')
            return
        release = self._delay.reference(stamp, p_kpa)
        if release.held is not None:
            self._send(*release.held)
        if release.pending is not None:
            (stamp, p_kpa, t0), p_ref_kpa = release.pending
            self._answer(stamp, p_kpa, t0, p_ref_kpa)


def main(args: list[str] | None = None) -> None:
    """Run one `pressure_loop` (``ros2 run dualpam pressure_loop --ros-args -r __ns:=/pam_a``)."""
    raise SystemExit(run_nodes([lambda ctx: PressureLoopNode(context=ctx)], args,
                               prog='pressure_loop'))


if __name__ == '__main__':
    run_main(main)
