"""`plant` node: the simulated dual-PAM actuator behind the rig's analog I/O, in volts.

Publishes the AI volts of each sample on ``/plant/analog_inputs`` (`sensor_msgs/JointState`,
channels angle sensor, pressure sensor A, B) and applies the AO volts received on
``/plant/analog_outputs`` (valve A, valve B), quantised as the AO board does.  Until the
first command the valves get 0 V (full exhaust), like an AO board after power-up.

Real time (``lockstep: false``): a wall-clock timer at `sample_rate_hz` steps the physics one
sample with the newest AO volts and publishes the new sample stamped with the system time.

Lockstep (``lockstep: true``): the plant is the clock.  It publishes ``/clock`` and the sample
stamped k*T, then waits until an AO message stamped with that sample arrives, steps once and
publishes the next.  If no answer comes for `lockstep_retry_s` it publishes the same sample
again (every node answers a repeated stamp by repeating its answer, so start-up and a lost
message cannot stall the graph); after `lockstep_timeout_s` without an answer (once the first
sample was answered) it steps with the held volts, so the driver's watchdog can act.  The same
seed gives the same trajectory.

The plant is part of the graph's identity (`GraphIdentity`): its samples carry it, it applies
analog outputs that carry it only, and with ``graph_id`` empty it starts sampling once it has
adopted the driver's.

`duration_s` > 0 stops stepping after that many seconds of samples and sets `done`
(the executable then exits).
"""
import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from dualpam_drivers.ros import wire
from dualpam_drivers.ros.executable import run_main
from dualpam_drivers.ros.graph_identity import GraphIdentity
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import CycleMonitor, run_nodes
from dualpam_drivers.topics import in_graph
from dualpam_sim.physics.plant import Plant
from dualpam_sim.physics.plant_config import SPECS, PlantConfig

__all__ = ['INITIAL_AO_V', 'START_POLL_S', 'PlantNode', 'main']

#: Period of the start-condition check, s.
START_POLL_S = 0.05
#: Valve volts before the first command (AO board at power-up: 0 V, full exhaust), V.
INITIAL_AO_V = 0.0


class PlantNode(Node):
    """The simulated plant; `plant` may inject a ready `Plant` of one actuator (default:
    ``Plant(n=1, seed=[seed, repeat])``, stepped on floats with `Plant.step_one`)."""

    def __init__(self, plant: Plant | None = None, **kwargs) -> None:
        super().__init__('plant', **kwargs)
        self.params = ValidatedParameters(self, SPECS, PlantConfig.from_values)
        cfg: PlantConfig = self.params.config
        self.period_ns = cfg.sample_period_ns
        self.lockstep = cfg.lockstep
        self._n_samples = cfg.n_samples
        if plant is None:
            plant = Plant(cfg.plant_params(), seed=(cfg.seed, cfg.repeat))
        self.plant = plant
        plant.compile_now()
        self._reset = lambda: plant.reset()[0].tolist()
        self._step_plant = plant.step_one
        self._ao = (INITIAL_AO_V, INITIAL_AO_V)
        graph_ns = self.get_namespace()
        self.monitor = CycleMonitor(self, graph_ns, extra=lambda: {
            'samples': self.k + 1, 'lockstep_retries': self.retries})
        # one message reused for every sample: publish() serialises it at once
        self._msg = JointState(name=list(wire.AI_CHANNELS), position=[0.0, 0.0, 0.0])
        self.graph = GraphIdentity(self, graph_ns, outgoing=(self._msg,))
        self._outputs = in_graph(graph_ns, wire.ANALOG_OUTPUTS)
        self._pub = self.create_publisher(JointState, in_graph(graph_ns, wire.ANALOG_INPUTS),
                                          wire.sample_pub_qos(self.lockstep))
        self.create_subscription(JointState, self._outputs, self._on_ao,
                                 wire.sample_sub_qos(self.lockstep))
        self.retries = 0
        self.k = -1
        self.done = False
        self.answered = -1              # newest sample answered (lockstep)
        self._stamp = 0
        self._ai = None
        if self.lockstep:
            self._pub_clock = self.create_publisher(ClockMsg, in_graph(graph_ns, wire.CLOCK), 10)
            self._clock_msg = ClockMsg()
        if cfg.start_subscribers or cfg.start_delay_s > 0 or not self.graph.known:
            self._ready_since = None
            self._start_timer = self.create_timer(
                START_POLL_S, self._wait_to_start, clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._start()

    def _wait_to_start(self):
        """Start once the graph's identity is known, `start_subscribers` subscribe and
        `start_delay_s` has passed since."""
        cfg = self.params.config
        now = time.monotonic()
        if (self._ready_since is None and self.graph.known
                and self._pub.get_subscription_count() >= cfg.start_subscribers):
            self._ready_since = now
        if self._ready_since is not None and now - self._ready_since >= cfg.start_delay_s:
            self.destroy_timer(self._start_timer)
            self._start()

    def _start(self):
        """Begin sampling."""
        if self.lockstep:
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(min(self.params.config.retry_s, 0.05), self._lockstep_watch,
                              clock=steady)
            self._advance(first=True)
        else:
            self.create_timer(self.period_ns * 1e-9, self._tick)

    # --- stepping -----------------------------------------------------------------------
    def _step(self):
        t0 = self.monitor.begin()
        # sample 0 is the vented state read at reset (the first noise draw, as closed_loop)
        self._ai = self._reset() if self.k < 0 else self._step_plant(*self._ao)
        self.k += 1
        self.monitor.end(t0)

    def _publish(self):
        msg = self._msg
        wire.set_stamp(msg.header, self._stamp)
        position = msg.position          # array('d'): written in place, no validation
        position[0], position[1], position[2] = self._ai
        if self.lockstep:
            wire.set_time(self._clock_msg.clock, self._stamp)
            self._pub_clock.publish(self._clock_msg)
        self._pub.publish(msg)
        self._t_last = time.monotonic()

    def _finished(self):
        if self._n_samples is not None and self.k + 1 >= self._n_samples:
            self.done = True
        return self.done

    def _tick(self):
        if self._finished():
            return
        self._step()
        self._stamp = self.get_clock().now().nanoseconds
        self._publish()

    def _advance(self, first=False):
        if not first and self._finished():
            return
        self._step()
        self._stamp = self.k * self.period_ns
        self._publish()
        self._t_first = self._t_last

    # --- analog outputs -------------------------------------------------------------------
    def _on_ao(self, msg):
        if not self.graph.ours(msg, self._outputs):
            return
        volts = msg.position
        if len(volts) != 2 or not (math.isfinite(volts[0]) and math.isfinite(volts[1])):
            self.monitor.fault('invalid_analog_outputs')
            return
        self._ao = (volts[0], volts[1])  # the plant's step quantises them as the AO board
        if self.lockstep and wire.stamp_ns(msg.header) == self._stamp and self.answered < self.k:
            self.answered = self.k
            self._advance()

    def _lockstep_watch(self):
        if self.done or self.answered >= self.k:
            return
        cfg = self.params.config
        now = time.monotonic()
        waited = now - self._t_first
        if self.answered >= 0 and waited >= cfg.timeout_s:
            self.monitor.fault('lockstep_timeout')
            self.get_logger().warn(f'no answer to sample {self.k} for {waited:.2f} s: '
                                   'stepping with the held valve volts')
            self.answered = self.k
            self._advance()
        elif now - self._t_last >= cfg.retry_s:
            self.retries += 1
            self._publish()


def main(args: list[str] | None = None) -> None:
    """Run the `plant` node (``--ros-args`` as for ``ros2 run dualpam plant``)."""
    raise SystemExit(run_nodes([lambda ctx: PlantNode(context=ctx)], args, prog='plant'))


if __name__ == '__main__':
    run_main(main)
