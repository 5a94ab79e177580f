"""`position_loop` node, one per PAM (namespace ``pam_a`` / ``pam_b``): angle -> pressure reference.

Pairs the reference (``/reference``) and the measured angle (``/joint_states``) of the same
sample by stamp (`StampPair`), runs the core's compensator for its side (pseudo-differentiator,
adaptive law, accumulating outer loop, paper Sec. III; the core's `Compensator`) and
publishes its side's pressure
reference P_d on ``pressure_reference`` (`sensor_msgs/FluidPressure`, Pa absolute) and K_P(k)
on ``kp`` (`sensor_msgs/JointState`: ``kp_pa_per_rad``, ``kp_amplification`` =
K_P(k)/K_P(0)), both stamped with the sample they answer.  Side B's gains are A's mirrored
inside the core.

Every gain, the method and the bounds of the adaptive law are live parameters
(`position_loop_config.GAIN_SPECS`, `BOUNDS_SPECS`; ``paper_exact: true`` gives the paper's law
without bounds), validated together and applied at the next sample, method switch bumpless;
the pressure limits and start pressure are read-only.  A repeated sample (lockstep
retransmission) is answered by repeating the last two answers (`StampGate`), never by
computing again.

With ``hold_while_disarmed`` (config/rig.yaml) the loop holds at its start (P_d at the start
pressure, the compensator reset) while the driver's latched ``/daq_driver/arming_state`` is
not ``armed`` (and until it first arrives), so it does not wind up against the vented plate
and starts from there when armed (`ArmingWatch`).

Only the angle and reference of the loop's own graph are taken (`GraphIdentity`); the graph is
the namespace above the loop's (``/pam_a`` -> ``/``, ``/arm1/pam_a`` -> ``/arm1``).
"""
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, JointState

from dualpam_control.core.compensator import FAULT, OUT_KP, OUT_P_A, Compensator
from dualpam_control.core.position_loop_config import SPECS, PositionLoopConfig
from dualpam_drivers import units
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.arming_watch import ArmingWatch
from dualpam_drivers.ros.executable import run_main
from dualpam_drivers.ros.graph_identity import GraphIdentity
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import CycleMonitor, run_nodes
from dualpam_drivers.sampling.stamp_gate import Arrival, StampGate
from dualpam_drivers.sampling.stamp_pair import StampPair
from dualpam_drivers.topics import graph_namespace, in_graph

__all__ = ['PositionLoopNode', 'main']

#: `StampPair` slots.
_REFERENCE, _ANGLE = 0, 1


class PositionLoopNode(Node):
    """One PAM's outer loop over the core's `Compensator`."""

    def __init__(self, **kwargs) -> None:
        super().__init__('position_loop', **kwargs)
        self._comp = None
        self.params = ValidatedParameters(self, SPECS, PositionLoopConfig.from_values,
                                          self._apply)
        cfg = self.params.config
        graph_ns = graph_namespace(self.get_namespace(), per_pam=True)
        self.monitor = CycleMonitor(self, graph_ns, extra=lambda: {
            'method': self._comp.config.method.value,
            'kp_kpa_per_deg': float(self._comp.kp_kpa_per_deg),
            'holding_disarmed': self._arming.holding})
        # preallocated answers, refilled in turn: 3 so the gate's two stay unchanged
        self._pd_ring = wire.FluidPressureRing(count=3)
        self._kp_ring = wire.JointStateRing(wire.GAIN_NAMES, count=3)
        self.graph = GraphIdentity(self, graph_ns, outgoing=(
            *self._pd_ring.messages, *self._kp_ring.messages))
        self._inputs = (in_graph(graph_ns, wire.REFERENCE), in_graph(graph_ns, wire.JOINT_STATES))
        qos = wire.sample_sub_qos(cfg.lockstep)
        self._pub_pd = self.create_publisher(FluidPressure, wire.PRESSURE_REFERENCE,
                                             wire.sample_pub_qos(cfg.lockstep))
        self._pub_kp = self.create_publisher(JointState, wire.GAIN,
                                             wire.sample_pub_qos(cfg.lockstep))
        self.create_subscription(JointState, self._inputs[_ANGLE],
                                 lambda msg: self._on_input(_ANGLE, msg), qos)
        self.create_subscription(JointState, self._inputs[_REFERENCE],
                                 lambda msg: self._on_input(_REFERENCE, msg), qos)
        # the rig (config/rig.yaml); the simulation has no arming
        self._arming = ArmingWatch(self, cfg.hold_while_disarmed, graph_ns)
        self._pair = StampPair()
        self._gate = StampGate(depth=2)  # answers: (P_d, K_P) of the last two samples

    def _apply(self, cfg: PositionLoopConfig):
        if self._comp is None:
            p0 = cfg.p_start_kpa
            self._side = wire.SIDES.index(cfg.side)
            self._comp = Compensator(cfg.compensator, cfg.limits, (p0, p0), cfg.sample_period_s)
            Compensator.compile_now()
        else:
            self._comp.set_config(cfg.compensator)

    @property
    def compensator(self) -> Compensator:
        """The core `Compensator` (read access for tests and diagnostics)."""
        return self._comp

    @property
    def last_answered_ns(self) -> int:
        """Stamp of the newest sample this loop answered, ns (-1 before the first)."""
        return self._gate.newest

    def _on_input(self, slot, msg):
        t0 = CycleMonitor.begin()
        if not self.graph.ours(msg, self._inputs[slot]):
            return
        stamp = wire.stamp_ns(msg.header)
        self._pair.put(slot, stamp, units.rad_to_deg(wire.first_position(msg)))
        arrival = self._gate.arrive(stamp)
        if arrival is Arrival.REPEAT:    # a retransmission: repeat the answers
            for msgs in self._gate.answers:
                self._publish(msgs)
        elif arrival is Arrival.OUT_OF_ORDER:
            self.monitor.fault('out_of_order_input')
        elif arrival is Arrival.NEW and self._pair.matched(stamp):
            self._step(stamp, t0)        # else: wait for the other input of this sample

    def _step(self, stamp, t0):
        cfg = self.params.config
        if self._arming.holding:         # the rig is vented: hold at the start, bumpless arming
            self._comp.reset()
            p_kpa, kp = self._comp.p_ref_kpa[self._side], self._comp.kp_kpa_per_deg
        else:
            theta_d, theta = self._pair.values
            out = self._comp.update_one(units.ns_to_s(stamp), theta_d, theta)
            if out[FAULT]:
                self.monitor.fault('rejected_sample')
            p_kpa, kp = out[OUT_P_A + self._side], out[OUT_KP]
        p_kpa, kp = float(p_kpa), float(kp)
        pd = self._pd_ring.fill(stamp, units.kpa_gauge_to_pa_abs(p_kpa, cfg.p_atm_pa))
        gain = None                      # telemetry: built only when someone listens
        if self._pub_kp.get_subscription_count():
            gain = self._kp_ring.fill(stamp, (units.kp_kpa_per_deg_to_pa_per_rad(kp),
                                              kp / cfg.compensator.outer.kp0_kpa_per_deg))
        self._gate.accept(stamp)
        self._gate.remember(stamp, (pd, gain))
        self._publish((pd, gain))
        self.monitor.end(t0, (self.get_clock().now().nanoseconds - stamp) * 1e-9)

    def _publish(self, msgs):
        self._pub_pd.publish(msgs[0])
        if msgs[1] is not None:
            self._pub_kp.publish(msgs[1])


def main(args: list[str] | None = None) -> None:
    """Run one `position_loop` (``ros2 run dualpam position_loop --ros-args -r __ns:=/pam_a``)."""
    raise SystemExit(run_nodes([lambda ctx: PositionLoopNode(context=ctx)], args,
                               prog='position_loop'))


if __name__ == '__main__':
    run_main(main)
