"""`daq_driver` node: the rig's analog I/O in SI units, with a watchdog that vents both PAMs.

Each sample from the backend (volts) is checked and converted (`daq.sample_check`), then
published as ``/pam_a/pressure``, ``/pam_b/pressure`` (`sensor_msgs/FluidPressure`, Pa
absolute) and ``/joint_states`` (`sensor_msgs/JointState`, rad), all stamped with the sample
time (pressures first: they feed the critical path), under the driver's namespace when the
graph has one (`dualpam_drivers.topics.in_graph`).  The driver holds the graph's identity
(`ros.graph_identity`): it announces it, stamps every message with it and takes valve commands
(and, on the simulated link, samples) of its own graph only.  Valve commands
(``/pam_{a,b}/valve_command``, V) go through `daq.command_pairing.CommandPairing`: matched to
their sample by stamp, clamped to the read-only valve limits, written once both sides have
answered the newest sample (or, if one side is late, with the other side held, when the next
sample arrives).

The watchdog (`daq.watchdog`) vents both PAMs when a side's newest command answers a sample
more than `watchdog_samples` samples old (checked at every sample), or, in real time, when no
new sample arrived for `watchdog_timeout_ms` (checked on a steady-clock timer that does not
wait for samples: a dead plant, a stopped board clock).  The reason is logged and is the
``/diagnostics`` message (level ERROR) until fresh samples come and both sides answer the
newest one.  In lockstep the plant is the clock, and wall time between its samples says
nothing about the rig: only the command bound applies (counted in samples, so the run stays
deterministic).  A repeated sample (lockstep) is answered by repeating what was published and
written for it (`sampling.stamp_gate`).  SIGINT, SIGTERM and shutdown vent both PAMs
(`close`).

Latency: the time from a sample's arrival to the arrival of the later of its two commands is
kept in a histogram (`sampling.latency`); diagnostics report p50/p99 and the share of samples
answered within one sample period.

Backends (read-only ``backend``): ``sim`` (default) talks to the plant node over topics
(`ros.sim_link.SimBackend`), with no arming: the valves follow the commands from the start, as
ever.  ``contec`` is the real rig (`daq.contec.backend.ContecBackend`, doc/rig.md): the node
then also declares the read-only ``rig.*`` parameters (`daq.rig_config.SPECS`, from
``config/rig.yaml``), samples come from the AI board's clock on libcaio's thread, and the rig
starts disarmed, its valves at ``rig.safe_v``.  For a backend with arming
(`daq.backend.ArmingBackend`) the node adds:

- services ``~/arm``, ``~/disarm``, ``~/estop`` (`std_srvs/Trigger`; ``success`` false and a
  message saying why when arming is refused: a sensor out of range, a latched board fault, a
  side that has sent no valve command yet, or the watchdog venting for silent loops);
- ``~/arming_state`` (`std_msgs/String`: ``disarmed``, ``armed``, ``tripped`` or ``estop``),
  transient-local so a late subscriber gets the current state; published when it changes;
- a watchdog trip also trips the rig (``watchdog``): vented and latched until re-armed;
- ``/diagnostics`` carries the backend's counters as ``rig.*`` (arming state, trip reason,
  trip counts, overruns, angle age) and is at level ERROR while the rig is tripped or
  stopped.  Nothing of this runs per sample: the backend counts, the 1 Hz report reads.
"""
import threading
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from dualpam_drivers import units
from dualpam_drivers.daq.backend import ArmingBackend, DaqBackend
from dualpam_drivers.daq.command_pairing import SHUT_DOWN, CommandPairing, Outcome, Write
from dualpam_drivers.daq.contec.backend import ContecBackend
from dualpam_drivers.daq.driver_config import SPECS, DriverConfig
from dualpam_drivers.daq.rig_config import SPECS as RIG_SPECS
from dualpam_drivers.daq.rig_config import RigConfig
from dualpam_drivers.daq.sample_check import check_sample
from dualpam_drivers.daq.watchdog import Watchdog
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.executable import run_main
from dualpam_drivers.ros.graph_identity import GraphIdentity
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import CycleMonitor, run_nodes
from dualpam_drivers.ros.sim_link import SimBackend
from dualpam_drivers.sampling.latency import AnswerLatency
from dualpam_drivers.sampling.stamp_gate import Arrival, StampGate
from dualpam_drivers.topics import ARMING_STATE, in_graph

__all__ = ['DaqDriverNode', 'main']


class DaqDriverNode(Node):
    """The DAQ driver; `backend` defaults to the one named by the ``backend`` parameter."""

    def __init__(self, backend: DaqBackend | None = None, **kwargs) -> None:
        super().__init__('daq_driver', **kwargs)
        self.params = ValidatedParameters(self, SPECS, DriverConfig.from_values)
        cfg: DriverConfig = self.params.config
        self.rig_params: ValidatedParameters | None = None
        if backend is None and cfg.backend == 'contec':
            self.rig_params = ValidatedParameters(self, RIG_SPECS, RigConfig.from_values)
            backend = ContecBackend(self.rig_params.config, 1e9 / cfg.sample_period_ns,
                                    report=self._on_rig_trip)
        graph_ns = self.get_namespace()
        self.monitor = CycleMonitor(self, graph_ns, extra=self._extra, error=self._error)
        # preallocated messages, refilled in turn: 2, so the gate's answer stays unchanged
        self._p_rings = [wire.FluidPressureRing() for _ in wire.SIDES]
        self._angle_ring = wire.JointStateRing((cfg.joint_name,))
        self.graph = GraphIdentity(self, graph_ns, announce=True, outgoing=[
            m for ring in (*self._p_rings, self._angle_ring) for m in ring.messages])
        self._backend = backend if backend is not None else SimBackend(
            (cfg.vent_v, cfg.vent_v), lockstep=cfg.lockstep, graph=self.graph)
        self._arming = isinstance(self._backend, ArmingBackend)
        sub_qos = wire.sample_sub_qos(cfg.lockstep)
        self._pub_angle = self.create_publisher(
            JointState, in_graph(graph_ns, wire.JOINT_STATES), wire.sample_pub_qos(cfg.lockstep))
        self._pub_p = [self.create_publisher(
            FluidPressure, in_graph(graph_ns, wire.side_topic(s, wire.PRESSURE)),
            wire.sample_pub_qos(cfg.lockstep)) for s in wire.SIDES]
        self._command_topics = [in_graph(graph_ns, wire.side_topic(side, wire.VALVE_COMMAND))
                                for side in wire.SIDES]
        for i, topic in enumerate(self._command_topics):
            self.create_subscription(JointState, topic,
                                     lambda msg, i=i: self._on_command(i, msg), sub_qos)
        self._gate = StampGate()         # answers: what each sample published
        # a hardware backend calls on_sample() from its sampling thread: one at a time with
        # the commands and the clock check (the lock is always taken before the backend's)
        self._lock = threading.Lock()
        self._watchdog = Watchdog(cfg.watchdog_samples,
                                  None if cfg.lockstep else cfg.watchdog_timeout_ns,
                                  cfg.watchdog_check_period_ns)
        self._pairing = CommandPairing(cfg.valve_min_v, cfg.valve_max_v, cfg.vent_v,
                                       self._watchdog)
        self.stats = AnswerLatency(cfg.sample_period_s, cfg.statistics_skip_samples)
        if not cfg.lockstep:             # the clock check: independent of samples arriving
            self.create_timer(cfg.watchdog_check_period_ns * 1e-9, self._on_clock,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._heard = [False, False]     # a valve command came from side A, B
        self._state_lock = threading.Lock()
        self._state_sent: str | None = None
        if self._arming:
            self._pub_state = self.create_publisher(String, ARMING_STATE, wire.ARMING_QOS)
            for name, call in (('arm', self._arm), ('disarm', self._disarm),
                               ('estop', self._estop)):
                self.create_service(Trigger, f'~/{name}', call)
        self._backend.open(self, self._on_sample)
        self._publish_state()

    @property
    def backend(self) -> DaqBackend:
        """The DAQ backend the driver runs on."""
        return self._backend

    @property
    def vented(self) -> bool:
        """Both PAMs are vented (by the watchdog, or for good by `close`)."""
        return self._pairing.vented

    @property
    def vent_reason(self) -> str | None:
        """Why both PAMs are vented: the watchdog's reason when it tripped, `SHUT_DOWN`, or
        None while the outputs follow the commands."""
        return self._pairing.vent_reason

    # --- samples ------------------------------------------------------------------------
    def _on_sample(self):
        with self._lock:
            self._take_sample()

    def _take_sample(self):
        t0 = self.monitor.begin()
        now_ns = time.monotonic_ns()
        sample = self._backend.read_inputs()
        if sample is None:
            return
        stamp, volts = sample
        arrival = self._gate.arrive(stamp)
        if arrival is Arrival.REPEAT:    # a retransmission (lockstep): answer it again
            for msgs in self._gate.answers:
                self._publish(msgs)
            self._do(self._pairing.repeat(stamp))
            return
        if arrival is not Arrival.NEW:
            self.monitor.fault('out_of_order_sample')
            return
        self._gate.accept(stamp)
        self.stats.sample()
        self._execute(self._pairing.sample(stamp, now_ns))
        cfg = self.params.config
        result = check_sample(volts, cfg)
        msgs = ()
        if isinstance(result, str):
            self.monitor.fault(result)
        else:
            angle_deg, p_a, p_b = result
            msgs = (self._p_rings[0].fill(stamp, units.kpa_gauge_to_pa_abs(p_a, cfg.p_atm_pa)),
                    self._p_rings[1].fill(stamp, units.kpa_gauge_to_pa_abs(p_b, cfg.p_atm_pa)),
                    self._angle_ring.fill(stamp, (units.deg_to_rad(angle_deg),)))
            self._publish(msgs)
        self._gate.remember(stamp, msgs)
        self.monitor.end(t0, (self.get_clock().now().nanoseconds - stamp) * 1e-9)

    def _publish(self, msgs):
        if msgs:
            self._pub_p[0].publish(msgs[0])       # the critical path first
            self._pub_p[1].publish(msgs[1])
            self._pub_angle.publish(msgs[2])

    # --- commands -----------------------------------------------------------------------
    def _on_command(self, side, msg):
        if not self.graph.ours(msg, self._command_topics[side]):
            return
        self._heard[side] = True
        with self._lock:
            self._execute(self._pairing.command(side, wire.stamp_ns(msg.header),
                                                wire.first_position(msg), time.monotonic_ns()))

    def _on_clock(self):
        with self._lock:
            self._execute(self._pairing.check(time.monotonic_ns()))

    def _execute(self, out: Outcome):
        if out.tripped is not None:    # an armed rig reports the trip itself (once)
            if not (self._arming and self._backend.trip('watchdog', out.tripped)):
                self.get_logger().warn(f'watchdog: {out.tripped}: venting both PAMs')
        if out.resumed:
            self.get_logger().info('watchdog: fresh samples, and valve commands from both '
                                   'sides for the newest: resuming')
        for kind in out.faults:
            self.monitor.fault(kind)
        if out.latency_s is not None:
            self.stats.answer(out.latency_s)
        for write in out.writes:
            self._do(write)

    def _do(self, write: Write | None):
        if write is None:
            return
        if write.vent:
            self._backend.vent(write.stamp_ns)
        else:
            self._backend.write_outputs(write.stamp_ns, write.volts)

    # --- arming (a backend with arming only) ----------------------------------------------
    @property
    def arming_state(self) -> str | None:
        """The rig's arming state (`daq.rig_safety.STATES`), or None without arming."""
        return self._backend.arming_state if self._arming else None

    def _arm(self, request, response):
        with self._lock:
            vented = self.vented and self._pairing.vent_reason != SHUT_DOWN
            reason = self._pairing.vent_reason
        silent = [wire.namespace(s).strip('/') for s, heard in zip(wire.SIDES, self._heard)
                  if not heard]
        if silent:
            response.success = False
            response.message = f'not armed: no valve command from {" or ".join(silent)} yet'
        elif vented:
            response.success = False
            response.message = (f'not armed: no valve commands from the loops (watchdog: '
                                f'{reason})')
        else:
            response.success, response.message = self._backend.arm()
        self._service_done('arm', response)
        return response

    def _disarm(self, request, response):
        response.success, response.message = True, self._backend.disarm()
        self._service_done('disarm', response)
        return response

    def _estop(self, request, response):
        response.success, response.message = True, self._backend.estop()
        self._service_done('estop', response)
        return response

    def _service_done(self, name, response):
        if response.success:
            self.get_logger().info(f'~/{name}: {response.message}')
        else:
            self.get_logger().warn(f'~/{name}: {response.message}')
        self._publish_state()

    def _on_rig_trip(self, message: str) -> None:
        """The backend's report of a trip (once each; any thread)."""
        self.get_logger().error(message)
        self._publish_state()

    def _publish_state(self):
        if not self._arming:
            return
        with self._state_lock:
            state = self._backend.arming_state
            if state != self._state_sent:
                self._state_sent = state
                self._pub_state.publish(String(data=state))

    # --- diagnostics, shutdown -----------------------------------------------------------
    def _extra(self):
        s = self.latency_summary()
        out = {'samples': self._pairing.k + 1, 'answered': s['answered'],
               'on_time_share': s['on_time_share'],
               'latency_p50_ms': 1e3 * s['latency_p50_s'],
               'latency_p99_ms': 1e3 * s['latency_p99_s'], 'vented': self.vented}
        if self._arming:
            out.update({f'rig.{k}': v for k, v in self._backend.diagnostics().items()})
            self._publish_state()        # a change the backend did not report
        return out

    def _error(self):
        """While the rig is tripped or stopped: why; while vented by the watchdog: why, as of
        now (else the reason it tripped for)."""
        if self._arming and self._backend.trip_reason is not None:
            return f'rig {self._backend.arming_state}: {self._backend.trip_reason}'
        if not self.vented or self._pairing.vent_reason == SHUT_DOWN:
            return None
        reason = self._watchdog.expired(time.monotonic_ns()) or self._pairing.vent_reason
        return f'vented by the watchdog: {reason}'

    def latency_summary(self) -> dict:
        """``{'on_time_share', 'latency_p50_s', 'latency_p99_s', 'answered', 'counted'}``."""
        return self.stats.summary()

    def close(self) -> None:
        """Vent both PAMs and release the backend (SIGINT, SIGTERM, shutdown)."""
        with self._lock:
            self._do(self._pairing.shut_down())
        self.get_logger().info('driver stopping: both PAMs vented')
        self._backend.close()


def main(args: list[str] | None = None) -> None:
    """Run the `daq_driver` node (``--ros-args`` as for ``ros2 run dualpam daq_driver``)."""
    raise SystemExit(run_nodes([lambda ctx: DaqDriverNode(context=ctx)], args,
                               prog='daq_driver'))


if __name__ == '__main__':
    run_main(main)
