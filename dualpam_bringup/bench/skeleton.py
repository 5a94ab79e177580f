"""The graph's skeleton for `dualpam bench graph`: what rclpy alone allows with the graph's wiring.

The skeleton is the node graph of `node_table.GRAPH` with the computation taken out.  It has
the same seven nodes, each in a process of its own (or all in one process). They use the
same topics (under `PREFIX`, so nothing crosses with a real graph), the same message types,
the same QoS (`wire.sample_pub_qos`, `wire.sample_sub_qos`, real time), the same executor and
transport (`runtime.run_nodes`), and they send the same messages per sample:

- ``plant``: a wall-clock timer at the sample rate publishes the AI sample (JointState of
  three values); the AO volts are received and dropped;
- ``daq_driver``: each sample is answered with both pressures and the angle (pressures
  first); once both valve commands of a sample have arrived (paired by stamp, `StampPair`),
  it publishes the AO volts.  It also has the real driver's steady-clock timer of the
  watchdog check (`DriverConfig.watchdog_check_period_ns`, 5 ms), which does nothing here;
- ``reference``: one reference per angle;
- each ``position_loop``: one pressure reference per sample, once angle and reference of that
  sample are paired (`StampPair`).  It has no ``kp``: the real loop publishes K_P only while
  someone subscribes, which nobody does in the benchmark;
- each ``pressure_loop``: one valve command per pressure; the pressure reference is received
  and dropped.

Every callback only pairs by stamp and republishes a preallocated message with the stamp it
answers.  The skeleton driver measures what the real one measures, with the same statistics
(`sampling.latency.AnswerLatency`): the time from a sample's arrival to the arrival of the
later of its two valve commands; the share answered within one period; p50 and p99.  It
leaves out the first ``warmup_s`` of answers, measures over the next ``seconds`` of samples,
and sends the window's start and its summary to the benchmark process through a pipe.
`measure_skeleton` adds the CPU of all the skeleton's processes over that window.

So the skeleton is the floor of the real-time goals.  If it misses them, no node code can
meet them on this machine.  If it meets them, the gap is in the nodes.
"""
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, JointState

from dualpam_bringup.bench.processes import start_worker, stop_workers
from dualpam_bringup.graph.cpu_pinning import other_cpus
from dualpam_bringup.node_table import CRITICAL, GRAPH, graph_name
from dualpam_drivers.daq.driver_config import SPECS as DRIVER_SPECS
from dualpam_drivers.daq.driver_config import DriverConfig
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import run_nodes
from dualpam_drivers.sampling.latency import AnswerLatency
from dualpam_drivers.sampling.stamp_pair import StampPair

__all__ = ['NODES', 'PREFIX', 'SkeletonDriver', 'SkeletonPlant', 'SkeletonPositionLoop',
           'SkeletonPressureLoop', 'SkeletonReference', 'SkeletonResult', 'measure_skeleton',
           'skeleton_factories', 'topic']

#: Namespace of the skeleton's nodes and prefix of its topics.
PREFIX = '/bench_skeleton'
#: The skeleton's nodes: ``{graph name of the real node: (node name, namespace)}``.
NODES = {graph_name(exe, ns): (f'skeleton_{exe}', PREFIX + ('' if ns == '/' else ns))
         for exe, ns in GRAPH}
#: The real driver's default settings: its joint name and the period of its watchdog check.
_DRIVER = DriverConfig.from_values({s.name: s.default for s in DRIVER_SPECS})
#: Recent samples the skeleton driver can still pair valve commands with.
_HISTORY = 64
#: Longest wait for the skeleton's first answers (process start, discovery), s.
_START_TIMEOUT_S = 60.0
#: What the skeleton driver sends through the pipe: the window starts; its summary.
_START, _END = 'start', 'end'


def topic(name: str) -> str:
    """The skeleton's topic for the real graph's absolute topic `name`."""
    return PREFIX + name


def _sub_qos():
    return wire.sample_sub_qos(False)


def _pub_qos():
    return wire.sample_pub_qos(False)


class SkeletonPlant(Node):
    """Publishes one AI sample per period of a wall-clock timer at `rate_hz` (Hz), stamped
    k x period; receives the AO volts and drops them."""

    def __init__(self, rate_hz: float, **kwargs) -> None:
        name, ns = NODES['plant']
        super().__init__(name, namespace=ns, **kwargs)
        self._period_ns = round(1e9 / rate_hz)
        self._k = 0
        self._msg = JointState(name=list(wire.AI_CHANNELS), position=[0.0, 0.0, 0.0])
        self._pub = self.create_publisher(JointState, topic(wire.ANALOG_INPUTS), _pub_qos())
        self.create_subscription(JointState, topic(wire.ANALOG_OUTPUTS), self._on_ao,
                                 _sub_qos())
        self.create_timer(1.0 / rate_hz, self._tick)

    def _tick(self):
        self._k += 1
        wire.set_stamp(self._msg.header, self._k * self._period_ns)
        self._pub.publish(self._msg)

    def _on_ao(self, msg):
        """Dropped: receiving it is the floor (the real plant keeps the volts)."""


class SkeletonDriver(Node):
    """Answers each AI sample with two pressures and the angle; pairs the two valve commands of
    a sample by stamp and publishes the AO volts; keeps the answer statistics.

    Parameters
    ----------
    period_s : float
        Sample period, s: an answer within it is on time.
    skip : int
        Answers left out of the statistics (warm-up), samples.
    window : int
        Samples counted after the warm-up, then `report` gets the summary.
    report : callable
        ``report(what, summary)``: ``('start', None)`` when the window starts, ``('end',
        AnswerLatency.summary())`` when it ends; called once each, in a callback.
    """

    def __init__(self, period_s: float, skip: int, window: int,
                 report: Callable[[str, dict | None], None], **kwargs) -> None:
        name, ns = NODES['daq_driver']
        super().__init__(name, namespace=ns, **kwargs)
        self.stats = AnswerLatency(period_s, skip)
        self._window = window
        self._report = report
        self._phase = _START             # the next report
        self._arrivals = {}              # stamp ns -> arrival (monotonic ns), recent samples
        self._pair = StampPair()         # slots: side A, side B
        self._answered = -1              # stamp of the newest sample answered by both sides
        self._p = [FluidPressure() for _ in wire.SIDES]
        self._angle = JointState(name=[_DRIVER.joint_name], position=[0.0])
        self._ao = JointState(name=list(wire.AO_CHANNELS), position=[0.0, 0.0])
        self._pub_p = [self.create_publisher(
            FluidPressure, topic(wire.side_topic(s, wire.PRESSURE)), _pub_qos())
            for s in wire.SIDES]
        self._pub_angle = self.create_publisher(JointState, topic(wire.JOINT_STATES),
                                                _pub_qos())
        self._pub_ao = self.create_publisher(JointState, topic(wire.ANALOG_OUTPUTS), _pub_qos())
        self.create_subscription(JointState, topic(wire.ANALOG_INPUTS), self._on_sample,
                                 _sub_qos())
        for i, side in enumerate(wire.SIDES):
            self.create_subscription(JointState, topic(wire.side_topic(side, wire.VALVE_COMMAND)),
                                     lambda msg, i=i: self._on_command(i, msg), _sub_qos())
        self.create_timer(_DRIVER.watchdog_check_period_ns * 1e-9, self._on_clock,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_sample(self, msg):
        now = time.monotonic_ns()
        stamp = msg.header.stamp
        self.stats.sample()
        arrivals = self._arrivals
        arrivals[wire.stamp_ns(msg.header)] = now
        if len(arrivals) > _HISTORY:
            del arrivals[next(iter(arrivals))]
        p_a, p_b, angle = self._p[0], self._p[1], self._angle
        p_a.header.stamp = p_b.header.stamp = angle.header.stamp = stamp
        self._pub_p[0].publish(p_a)      # the critical path first, as the real driver
        self._pub_p[1].publish(p_b)
        self._pub_angle.publish(angle)
        if self._phase == _START and self.stats.answered > self.stats.skip:
            self._phase = _END
            self._report(_START, None)
        elif self._phase == _END and self.stats.counted >= self._window:
            self._phase = None
            self._report(_END, self.stats.summary())

    def _on_command(self, side, msg):
        now = time.monotonic_ns()
        stamp = wire.stamp_ns(msg.header)
        pair = self._pair
        pair.put(side, stamp, 0.0)
        if stamp <= self._answered or not pair.matched(stamp):
            return                       # the other side's command is still to come
        t_sample = self._arrivals.get(stamp)
        if t_sample is None:
            return                       # a sample older than the history
        self._answered = stamp
        self.stats.answer((now - t_sample) * 1e-9)
        self._ao.header.stamp = msg.header.stamp
        self._pub_ao.publish(self._ao)

    def _on_clock(self):
        """The wake-up of the real driver's watchdog check; the check itself is left out."""


class SkeletonReference(Node):
    """One reference per angle, with the angle's stamp."""

    def __init__(self, **kwargs) -> None:
        name, ns = NODES['reference']
        super().__init__(name, namespace=ns, **kwargs)
        self._msg = JointState(name=[_DRIVER.joint_name], position=[0.0])
        self._pub = self.create_publisher(JointState, topic(wire.REFERENCE), _pub_qos())
        self.create_subscription(JointState, topic(wire.JOINT_STATES), self._on_angle,
                                 _sub_qos())

    def _on_angle(self, msg):
        self._msg.header.stamp = msg.header.stamp
        self._pub.publish(self._msg)


class SkeletonPositionLoop(Node):
    """One pressure reference per sample of `side` ('a' or 'b'), once angle and reference of
    the sample are paired by stamp."""

    def __init__(self, side: str, **kwargs) -> None:
        name, ns = NODES[f'pam_{side}/position_loop']
        super().__init__(name, namespace=ns, **kwargs)
        self._pair = StampPair()         # slots: reference, angle
        self._answered = -1
        self._msg = FluidPressure()
        self._pub = self.create_publisher(
            FluidPressure, topic(wire.side_topic(side, wire.PRESSURE_REFERENCE)), _pub_qos())
        self.create_subscription(JointState, topic(wire.REFERENCE),
                                 lambda msg: self._on_input(0, msg), _sub_qos())
        self.create_subscription(JointState, topic(wire.JOINT_STATES),
                                 lambda msg: self._on_input(1, msg), _sub_qos())

    def _on_input(self, slot, msg):
        stamp = wire.stamp_ns(msg.header)
        pair = self._pair
        pair.put(slot, stamp, 0.0)
        if stamp > self._answered and pair.matched(stamp):
            self._answered = stamp
            self._msg.header.stamp = msg.header.stamp
            self._pub.publish(self._msg)


class SkeletonPressureLoop(Node):
    """One valve command per pressure sample of `side` ('a' or 'b'); the pressure reference
    is received and dropped."""

    def __init__(self, side: str, **kwargs) -> None:
        name, ns = NODES[f'pam_{side}/pressure_loop']
        super().__init__(name, namespace=ns, **kwargs)
        self._msg = JointState(name=[f'valve_{side}'], position=[0.0])
        self._pub = self.create_publisher(
            JointState, topic(wire.side_topic(side, wire.VALVE_COMMAND)), _pub_qos())
        self.create_subscription(FluidPressure, topic(wire.side_topic(side, wire.PRESSURE)),
                                 self._on_pressure, _sub_qos())
        self.create_subscription(
            FluidPressure, topic(wire.side_topic(side, wire.PRESSURE_REFERENCE)),
            self._on_reference, _sub_qos())

    def _on_pressure(self, msg):
        self._msg.header.stamp = msg.header.stamp
        self._pub.publish(self._msg)

    def _on_reference(self, msg):
        """Dropped: receiving it is the floor (the real loop keeps P_d for the next sample)."""


def skeleton_factories(rate_hz: float, roles: Sequence[str] = tuple(NODES),
                       report: Callable[[str, dict | None], None] | None = None,
                       skip: int = 0, window: int = 0) -> list[Callable[[Context], Node]]:
    """``[factory(context) -> Node]`` of the skeleton's nodes `roles` (keys of `NODES`).

    `rate_hz` is the sample rate, Hz; `report`, `skip` and `window` go to `SkeletonDriver`
    (`report` None: the driver reports nothing).
    """
    def driver(ctx):
        return SkeletonDriver(1.0 / rate_hz, skip, window,
                              report or (lambda what, summary: None), context=ctx)
    make = {'plant': lambda ctx: SkeletonPlant(rate_hz, context=ctx), 'daq_driver': driver,
            'reference': lambda ctx: SkeletonReference(context=ctx)}
    for side in wire.SIDES:
        make[f'pam_{side}/position_loop'] = (
            lambda ctx, side=side: SkeletonPositionLoop(side, context=ctx))
        make[f'pam_{side}/pressure_loop'] = (
            lambda ctx, side=side: SkeletonPressureLoop(side, context=ctx))
    return [make[role] for role in roles]


def _skeleton_process(roles: tuple, rate_hz: float, skip: int, window: int, conn,
                      cpus: tuple, rt_priority: int) -> None:
    """Body of one skeleton process: nodes `roles`; `conn` (the driver's process only) gets
    the driver's reports; on `cpus` (() for any), at SCHED_FIFO `rt_priority` (0: normal)."""
    start_worker()
    if cpus:                             # before rclpy starts its threads: they inherit these
        os.sched_setaffinity(0, cpus)
    if rt_priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
    report = None if conn is None else (lambda what, summary: conn.send((what, summary)))
    raise SystemExit(run_nodes(skeleton_factories(rate_hz, roles, report, skip, window), [],
                               prog='bench_skeleton'))


def _placement(role: str, single: bool, pin: tuple, rt_priority: int) -> tuple:
    """``(cpus, rt priority)`` of the process of `role` (``'graph'``: all in one), as the real
    graph's: under `pin` the critical nodes on those CPUs and the rest elsewhere, SCHED_FIFO
    for the critical ones; one process: on `pin`, all at `rt_priority`."""
    if single:
        return pin, rt_priority
    critical = role.rpartition('/')[2] in CRITICAL
    cpus = (pin if critical else other_cpus(pin)) if pin else ()
    return cpus, rt_priority if critical else 0


class _Skeleton:
    """The skeleton's processes (one, or one per node), stopped with SIGINT on exit."""

    def __init__(self, rate_hz: float, skip: int, window: int, single: bool, pin: tuple,
                 rt_priority: int) -> None:
        ctx = multiprocessing.get_context('spawn')
        self.conn, child = ctx.Pipe(duplex=False)
        groups = {'graph': tuple(NODES)} if single else {role: (role,) for role in NODES}
        self.procs = {}
        for name, roles in groups.items():
            cpus, rt = _placement(name, single, pin, rt_priority)
            self.procs[name] = ctx.Process(
                target=_skeleton_process, name=f'dualpam-skeleton-{name.replace("/", "-")}',
                args=(roles, rate_hz, skip, window,
                      child if 'daq_driver' in roles else None, cpus, rt))

    def __enter__(self) -> '_Skeleton':
        for p in self.procs.values():
            p.start()
        return self

    def __exit__(self, *exc) -> None:
        stop_workers(self.procs.values())

    def receive(self, what: str, timeout_s: float) -> tuple | None:
        """The driver's report `what` (``(what, summary)``), or None after `timeout_s` (s) or
        when a process died."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and all(p.is_alive() for p in self.procs.values()):
            try:
                message = self.conn.recv() if self.conn.poll(0.02) else None
            except EOFError:             # the driver's process ended
                return None
            if message is not None and message[0] == what:
                return message
        return None


@dataclass(frozen=True)
class SkeletonResult:
    """One run of the skeleton: the driver's statistics and the CPU of all its processes."""

    #: All nodes in one process (else one process per node).
    single: bool
    #: Share of the window's samples answered by both sides within one period.
    share: float = math.nan
    #: Sample-to-later-command latency percentiles, s.
    p50_s: float = math.nan
    p99_s: float = math.nan
    #: Samples answered by both sides in the window.
    answered: int = 0
    #: CPU of all the skeleton's processes over the window, share of one core.
    cpu_share: float = math.nan
    #: Each process's CPU over the window, share of a core: ``{graph name: share}`` in
    #: separate processes, ``{'graph': share}`` in one process.
    node_cpu: Mapping[str, float] = field(default_factory=dict)


def measure_skeleton(rate_hz: float, seconds: float, warmup_s: float, single: bool,
                     cpu_s: Callable[[int], float], pin: tuple = (),
                     rt_priority: int = 0) -> SkeletonResult:
    """Run the skeleton at `rate_hz` (Hz) and measure `seconds` (s) of samples after
    `warmup_s` (s) of answers.

    Parameters
    ----------
    rate_hz : float
        Sample rate, Hz.
    seconds : float
        Measuring window, s of samples at `rate_hz`.
    warmup_s : float
        Answers left out first (discovery, start-up), s at `rate_hz`.
    single : bool
        All seven nodes in one process (else one process per node).
    cpu_s : callable
        ``cpu_s(pid)``: a process's CPU time so far, s (user + system).
    pin : tuple of int
        CPUs of the critical nodes' processes (the others on the rest), or of the one process,
        as ``dualpam bench graph --pin`` places the real graph's; () for no pinning.
    rt_priority : int
        SCHED_FIFO priority as ``--rt-priority`` gives the real graph's (0: normal).

    Returns
    -------
    SkeletonResult
        NaN statistics and no answers if the skeleton never answered or a process died.
    """
    skip = max(1, round(warmup_s * rate_hz))
    window = max(1, round(seconds * rate_hz))
    with _Skeleton(rate_hz, skip, window, single, pin, rt_priority) as skeleton:
        pids = {name: p.pid for name, p in skeleton.procs.items()}
        if skeleton.receive(_START, _START_TIMEOUT_S + 2 * warmup_s) is None:
            return SkeletonResult(single)
        c0, t0 = {n: cpu_s(pid) for n, pid in pids.items()}, time.monotonic()
        end = skeleton.receive(_END, 3 * seconds + 10.0)
        c1, t1 = {n: cpu_s(pid) for n, pid in pids.items()}, time.monotonic()
    if end is None:
        return SkeletonResult(single)
    s = end[1]
    node_cpu = {n: (c1[n] - c0[n]) / (t1 - t0) for n in pids}
    return SkeletonResult(single, s['on_time_share'], s['latency_p50_s'], s['latency_p99_s'],
                          s['answered'] - skip, sum(node_cpu.values()), node_cpu)
