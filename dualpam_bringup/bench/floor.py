"""rclpy's own floor for `dualpam bench graph`: a relay pair of trivial nodes.

A ``ping`` node publishes a `sensor_msgs/JointState` of three values (the plant's sample) and
a ``relay`` node answers each one with the same message on a second topic, with the graph's
executor (`runtime.make_executor` through `runtime.run_nodes`), QoS (`wire.SAMPLE_PUB_QOS`,
`wire.sample_sub_qos`) and transport.  Neither does any work of its own: both refill one
preallocated message.  So the relay's CPU time per sample, divided by the two messages it
handles (one received, one published), is what rclpy costs per message on this machine in
the same conditions as the graph: the floor of every node.

- Real time (`measure_floor`): the ping node publishes at the sample rate from a wall-clock
  timer; the relay's CPU is measured over a window after a warm-up, in separate processes and
  with both nodes in one process (CPU then divided by the four messages of the pair).
- Lockstep (`measure_round_trip`): the ping node publishes the next message as soon as the
  answer to the previous one is back (reliable QoS, as the lockstep graph); the round trip is
  the floor of one lockstep exchange.
"""
import math
import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from dualpam_bringup.bench.processes import start_worker, stop_workers
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import run_nodes

__all__ = ['FloorResult', 'PingNode', 'RelayNode', 'RoundTrip', 'measure_floor',
           'measure_round_trip']

_PING, _PONG = '/bench_floor/ping', '/bench_floor/pong'
#: Lockstep: a ping with no answer for this long is sent again (start-up, discovery), s.
_RETRY_S = 0.05
#: Longest wait for the pair to exchange its first messages, s.
_START_TIMEOUT_S = 60.0


class RelayNode(Node):
    """Answers every ping with the same stamp on the pong topic; counts the answers in
    `count` (a shared ``multiprocessing.Value``)."""

    def __init__(self, lockstep: bool, count, **kwargs) -> None:
        super().__init__('bench_floor_relay', **kwargs)
        self._count = count
        self._msg = JointState(name=list(wire.AI_CHANNELS), position=[0.0, 0.0, 0.0])
        self._pub = self.create_publisher(JointState, _PONG, wire.SAMPLE_PUB_QOS)
        self.create_subscription(JointState, _PING, self._on_ping, wire.sample_sub_qos(lockstep))

    def _on_ping(self, msg):
        self._msg.header.stamp = msg.header.stamp
        self._pub.publish(self._msg)
        self._count.value += 1


class PingNode(Node):
    """Publishes pings at `rate_hz` (real time) or one after each answer (lockstep); counts
    the answers in `count` (a shared ``multiprocessing.Value``)."""

    def __init__(self, rate_hz: float, lockstep: bool, count, **kwargs) -> None:
        super().__init__('bench_floor_ping', **kwargs)
        self._count = count
        self._lockstep = lockstep
        self._k = 0
        self._t_sent = 0.0
        self._msg = JointState(name=list(wire.AI_CHANNELS), position=[0.0, 0.0, 0.0])
        self._pub = self.create_publisher(JointState, _PING, wire.SAMPLE_PUB_QOS)
        self.create_subscription(JointState, _PONG, self._on_pong, wire.sample_sub_qos(lockstep))
        if lockstep:
            self.create_timer(_RETRY_S, self._retry, clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self.create_timer(1.0 / rate_hz, self._send)

    def _send(self):
        self._k += 1
        wire.set_stamp(self._msg.header, self._k)
        self._t_sent = time.monotonic()
        self._pub.publish(self._msg)

    def _retry(self):
        if time.monotonic() - self._t_sent >= _RETRY_S:
            self._pub.publish(self._msg)
            self._t_sent = time.monotonic()

    def _on_pong(self, msg):
        self._count.value += 1
        if self._lockstep and wire.stamp_ns(msg.header) == self._k:
            self._send()


def _pair_process(which: str, rate_hz: float, lockstep: bool, counts: dict) -> None:
    """Body of one floor process: ``ping``, ``relay`` or ``both`` nodes; output discarded."""
    start_worker()
    factories = []
    if which in ('ping', 'both'):
        factories.append(lambda ctx: PingNode(rate_hz, lockstep, counts['ping'], context=ctx))
    if which in ('relay', 'both'):
        factories.append(lambda ctx: RelayNode(lockstep, counts['relay'], context=ctx))
    raise SystemExit(run_nodes(factories, [], prog='bench_floor'))


@dataclass(frozen=True)
class FloorResult:
    """Real-time floor: CPU per message handled, s, and the messages the window counted."""

    #: Separate processes: relay CPU / (2 x pings relayed), s per message.
    separate_s: float
    #: One process: CPU of the process / (4 x pings relayed), s per message.
    single_s: float
    #: Pings relayed in the separate-process window (its rate shows it kept up).
    relayed: int
    #: Separate processes: the ping node's CPU per ping, s: a wall-clock timer, one publish and
    #: one receive (the real-time plant's pattern).
    ping_s: float = math.nan


@dataclass(frozen=True)
class RoundTrip:
    """Lockstep floor: mean ping-to-answer round trip, s, separate processes and one process."""

    separate_s: float
    single_s: float


class _Pair:
    """The relay pair in one or two processes of their own, stopped with SIGINT on exit."""

    def __init__(self, rate_hz: float, lockstep: bool, single: bool) -> None:
        ctx = multiprocessing.get_context('spawn')
        self.counts = {'ping': ctx.Value('q', 0), 'relay': ctx.Value('q', 0)}
        roles = ('both',) if single else ('relay', 'ping')
        self.procs = {r: ctx.Process(target=_pair_process, args=(r, rate_hz, lockstep,
                                                                 self.counts),
                                     name=f'dualpam-floor-{r}') for r in roles}

    def __enter__(self) -> '_Pair':
        for p in self.procs.values():
            p.start()
        return self

    def __exit__(self, *exc) -> None:
        stop_workers(self.procs.values())

    def alive(self) -> bool:
        return all(p.is_alive() for p in self.procs.values())

    def wait_for(self, pongs: int) -> bool:
        """Wait until `pongs` answers came back (or a process died); True if they did."""
        end = time.monotonic() + _START_TIMEOUT_S
        while self.counts['ping'].value < pongs and self.alive() and time.monotonic() < end:
            time.sleep(0.02)
        return self.counts['ping'].value >= pongs


def measure_floor(rate_hz: float, seconds: float, warmup_s: float,
                  cpu_s: Callable[[int], float]) -> FloorResult:
    """The real-time floor at `rate_hz` (Hz) over `seconds` (s) after `warmup_s` (s).

    `cpu_s(pid)` returns a process's CPU time so far, s (user + system).
    """
    out = {}
    for single in (False, True):
        with _Pair(rate_hz, lockstep=False, single=single) as pair:
            if not pair.wait_for(max(1, int(warmup_s * rate_hz))):
                out[single] = (math.nan, 0, math.nan)
                continue
            pid = pair.procs['both' if single else 'relay'].pid
            ping = pair.procs['both' if single else 'ping'].pid
            relay = pair.counts['relay']
            c0, p0, n0 = cpu_s(pid), cpu_s(ping), relay.value
            time.sleep(seconds)
            c1, p1, n1 = cpu_s(pid), cpu_s(ping), relay.value
            n = max(n1 - n0, 1)
            out[single] = ((c1 - c0) / n / (4 if single else 2), n1 - n0, (p1 - p0) / n)
    return FloorResult(separate_s=out[False][0], single_s=out[True][0], relayed=out[False][1],
                       ping_s=out[False][2])


def measure_round_trip(seconds: float) -> RoundTrip:
    """The lockstep round trip of the relay pair over `seconds` (s) of exchanges, s."""
    out = {}
    for single in (False, True):
        with _Pair(1.0, lockstep=True, single=single) as pair:
            if not pair.wait_for(10):
                out[single] = math.nan
                continue
            n0, t0 = pair.counts['ping'].value, time.monotonic()
            time.sleep(seconds)
            n1, t1 = pair.counts['ping'].value, time.monotonic()
            out[single] = (t1 - t0) / max(n1 - n0, 1)
    return RoundTrip(separate_s=out[False], single_s=out[True])
