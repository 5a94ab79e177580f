"""Running dualpam nodes: executor choice, the spin loop, a node's ``main()``, diagnostics.

Executors (measured; doc/graph.md, "Executors, and the message budget of one sample"):
rclpy's `SingleThreadedExecutor` rebuilds its wait set for every callback (~300 us CPU each;
the lockstep graph in one process: 5.2-5.8 ms per sample); `rclpy.experimental.EventsExecutor`
dispatches from a queue (~80 us; 1.5 ms per sample), but its ``spin()`` busy-loops without
dispatching in this build, so `spin_until` calls ``spin_once(timeout_sec=...)`` in a loop,
which works for both.

Signals: `run_nodes` and `run_self_looping_node` initialise rclpy without its own signal
handlers; SIGINT and SIGTERM only set the process's stop request
(`dualpam_drivers.ros.stop_signals`), which ends the loop.  The context is still valid
afterwards, so a node's ``close()`` can still publish (the DAQ driver vents both PAMs there)
before shutdown.  A stop requested before the nodes exist (a signal during start-up) still
builds and closes them, so the driver vents whenever it exits.

Transport: both run their process's nodes over UDP only, no shared memory
(`dualpam_drivers.ros.dds_transport`), so that no publish can wait on a peer that was killed.

Teardown: both detach the DDS participant's discovery listener before the nodes are destroyed
(`dualpam_drivers.ros.teardown`): Fast DDS 2.14's participant deletion could otherwise spin for
ever when a peer's endpoint came or went at that moment, as when a whole graph stops at once.
"""
import collections
import contextlib
import sys
import time
from collections.abc import Callable, Iterable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from dualpam_drivers.errors import EXIT_USAGE, CommandError
from dualpam_drivers.ros import dds_transport
from dualpam_drivers.ros.stop_signals import stop_request
from dualpam_drivers.ros.teardown import destroy_nodes, detach_discovery_listener
from dualpam_drivers.topics import DIAGNOSTICS, in_graph

__all__ = ['DIAGNOSTICS_PERIOD_S', 'EXECUTORS', 'SPIN_TIMEOUT_S', 'STOP_CHECK_S',
           'CycleMonitor', 'any_done',
           'diagnostic_values', 'make_executor', 'run_nodes', 'run_self_looping_node',
           'spin_until']

#: Executor kinds: ``events`` (EventsExecutor, the default) or ``single`` (SingleThreadedExecutor).
EXECUTORS = ('events', 'single')
#: Longest wait inside one ``spin_once``, s: bounds how late a stop request is seen.
SPIN_TIMEOUT_S = 0.05
#: Longest time between two checks of `spin_until`'s stop conditions while callbacks keep
#: coming, s: checking them after every callback cost a few us per message.
STOP_CHECK_S = 2e-3
#: Diagnostics period, s (1 Hz: costs nothing beside the 500 Hz traffic).
DIAGNOSTICS_PERIOD_S = 1.0


def make_executor(kind: str, context: Context) -> Executor:
    """An executor of `kind` (see `EXECUTORS`) for `context`.

    An `EventsExecutor` enables `faulthandler` on ``sys.stderr``, which needs a file
    descriptor; where ``sys.stderr`` has none (pytest's ``capsys``, a notebook), the
    process's own stderr (fd 2) takes its crash dumps instead of the executor failing.
    """
    if kind == 'events':
        try:
            sys.stderr.fileno()
        except (AttributeError, OSError, ValueError):    # io.UnsupportedOperation
            with contextlib.redirect_stderr(sys.__stderr__):
                return EventsExecutor(context=context)
        return EventsExecutor(context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor must be one of {EXECUTORS}, got {kind!r}')


def spin_until(executor: Executor, context: Context, stop: Callable[[], bool] | None = None,
               deadline: float | None = None, timeout_s: float = SPIN_TIMEOUT_S) -> None:
    """Dispatch callbacks until `stop()` is true, monotonic time passes `deadline` [s], or the
    context shuts down.

    The conditions are checked before the first callback, then at most every `STOP_CHECK_S`
    while callbacks keep coming (and after every wait of up to `timeout_s` [s] without one).
    """
    monotonic = time.monotonic
    next_check = 0.0
    while True:
        now = monotonic()
        if now >= next_check:
            if not context.ok() or (stop is not None and stop()):
                return
            if deadline is not None and now >= deadline:
                return
            next_check = now + STOP_CHECK_S
        try:
            executor.spin_once(timeout_sec=timeout_s)
        except ExternalShutdownException:
            return


def any_done(nodes: Iterable[Node]) -> bool:
    """True when some node has finished its run (a true ``done`` attribute)."""
    return any(getattr(node, 'done', False) for node in nodes)


def run_nodes(factories: Sequence[Callable[[Context], Node]], args: Sequence[str] | None = None,
              executor: str = 'events', duration_s: float | None = None,
              report: Callable[[list], None] | None = None, prog: str = 'dualpam',
              should_stop: Callable[[], bool] | None = None) -> int:
    """The body of a node executable's ``main()``; returns the exit code.

    Parameters
    ----------
    factories : sequence of callables
        ``factory(context) -> Node``; called in order after ``rclpy.init``.
    args : list of str, optional
        Command line (``--ros-args ...``); default ``sys.argv``.
    executor : str
        One of `EXECUTORS`.
    duration_s : float, optional
        Stop after this many seconds of wall time (None: until a signal).
    report : callable, optional
        ``report(nodes)`` after the loop ends, before the nodes close (e.g. print a summary).
    prog : str
        Program name for the one-line error.
    should_stop : callable, optional
        Polled between callbacks; the loop ends when it returns True (a supervising command:
        a process it needs died, its wall-clock limit passed).

    The loop also ends when a node's ``done`` attribute turns true (the plant after its
    `duration_s`), or on SIGINT/SIGTERM (`stop_signals.stop_request`, also a signal that came
    before this call).  Every node's ``close()`` (if it has one) runs before the node is
    destroyed, with the context still valid; the executor is shut down in between, so that it
    lets go of the nodes' entities while they exist (an `EventsExecutor` collected after the
    nodes and the context are gone finalises their QoS events itself, and that can hang); the
    nodes are destroyed by `teardown.destroy_nodes`.  Invalid start-up parameters (or a
    `CommandError`) print one line ``<prog>: error: <reason>`` and return 2.
    """
    stop = stop_request()
    context = rclpy.Context()
    dds_transport.select()
    rclpy.init(args=sys.argv if args is None else list(args), context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    ex = None
    try:
        try:
            for factory in factories:
                nodes.append(factory(context))
        except (ValueError, CommandError, rclpy.exceptions.ParameterException) as exc:
            print(f'{prog}: error: {exc}', file=sys.stderr)
            return EXIT_USAGE
        ex = make_executor(executor, context)
        for node in nodes:
            ex.add_node(node)
        deadline = None if duration_s is None else time.monotonic() + duration_s
        finishing = [n for n in nodes if hasattr(n, 'done')]
        spin_until(ex, context, deadline=deadline, stop=lambda: stop() or any_done(finishing)
                   or (should_stop is not None and should_stop()))
        if report is not None:
            report(nodes)
        return 0
    finally:
        for node in reversed(nodes):
            close = getattr(node, 'close', None)
            if close is not None and context.ok():
                close()
        if ex is not None:
            ex.shutdown()
        destroy_nodes(reversed(nodes))
        rclpy.try_shutdown(context=context)


def run_self_looping_node(make_node: Callable[[Context], Node], argv: Sequence[str], prog: str,
                          errors: tuple[type[BaseException], ...]) -> int:
    """The body of ``main()`` for a node that runs its own loop (recorder, player).

    ``make_node(context)`` builds the node, whose ``run(should_stop)`` loops until SIGINT or
    SIGTERM (`stop_signals.stop_request`) and whose ``close()`` finishes its work (closes the
    bag) and destroys the node, before shutdown; the participant's discovery listener is
    detached just before (`teardown.detach_discovery_listener`).  Exceptions of the types
    `errors` (and `CommandError`) print one line ``<prog>: error: <message>`` and return 2.
    """
    stop = stop_request()
    context = rclpy.Context()
    dds_transport.select()
    rclpy.init(args=list(argv), context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = make_node(context)
        node.run(stop)
    except ExternalShutdownException:
        pass
    except (CommandError, *errors) as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    finally:
        if node is not None:
            detach_discovery_listener(node)
            node.close()
        rclpy.try_shutdown(context=context)
    return 0


class CycleMonitor:
    """One node's cycle statistics, published as `diagnostic_msgs/DiagnosticArray` at 1 Hz on
    ``diagnostics`` of the node's graph (namespace `graph_ns`: ``/diagnostics`` in the root).

    Call ``t0 = begin()`` when a cycle's input arrives and ``end(t0, input_age_s)`` when its
    output is out; `fault(kind)` counts a fault.  Each report gives, over the last period: the
    cycle rate (Hz, wall clock), compute time mean/max (us), input age mean/max (ms, node clock
    minus the input's stamp), fault counts, and whatever ``extra()`` returns (a dict).  The
    level is ERROR while ``error()`` (optional, returns a message or None) says so, WARN when
    faults were counted in the period, else OK.  The timer runs on the steady clock, so a
    stalled lockstep graph still reports.
    """

    def __init__(self, node: Node, graph_ns: str, extra: Callable[[], dict] | None = None,
                 error: Callable[[], str | None] | None = None,
                 period_s: float = DIAGNOSTICS_PERIOD_S) -> None:
        self._node = node
        self._extra = extra
        self._error = error
        self._pub = node.create_publisher(DiagnosticArray, in_graph(graph_ns, DIAGNOSTICS), 10)
        self._clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(period_s, self._report, clock=self._clock)
        self.total_cycles = 0
        self.total_faults = collections.Counter()
        self._reset_window()

    def _reset_window(self):
        self._t_window = time.monotonic()
        self._cycles = 0
        self._compute_sum = 0.0
        self._compute_max = 0.0
        self._age_sum = 0.0
        self._age_n = 0
        self._age_max = 0.0
        self._faults = collections.Counter()

    @staticmethod
    def begin() -> float:
        """Start of a cycle (perf_counter seconds)."""
        return time.perf_counter()

    def end(self, t0: float, input_age_s: float | None = None) -> None:
        """End of a cycle started at `t0`; `input_age_s` is how old its input was, s."""
        dt = time.perf_counter() - t0
        self._cycles += 1
        self.total_cycles += 1
        self._compute_sum += dt
        if dt > self._compute_max:
            self._compute_max = dt
        if input_age_s is not None:
            self._age_sum += input_age_s
            self._age_n += 1
            if input_age_s > self._age_max:
                self._age_max = input_age_s

    def fault(self, kind: str) -> None:
        """Count one fault of `kind` (a short snake_case name)."""
        self._faults[kind] += 1
        self.total_faults[kind] += 1

    def status(self) -> DiagnosticStatus:
        """The current `DiagnosticStatus` (the window is not reset)."""
        span = max(time.monotonic() - self._t_window, 1e-9)
        n = max(self._cycles, 1)
        values = {
            'rate_hz': self._cycles / span,
            'cycles': self.total_cycles,
            'compute_mean_us': 1e6 * self._compute_sum / n,
            'compute_max_us': 1e6 * self._compute_max,
            'input_age_mean_ms': 1e3 * self._age_sum / max(self._age_n, 1),
            'input_age_max_ms': 1e3 * self._age_max,
        }
        for kind, count in sorted(self.total_faults.items()):
            values[f'faults.{kind}'] = count
        if self._extra is not None:
            values.update(self._extra())
        st = DiagnosticStatus()
        st.name = self._node.get_fully_qualified_name()
        st.hardware_id = 'dualpam'
        err = self._error() if self._error is not None else None
        if err:
            st.level, st.message = DiagnosticStatus.ERROR, err
        elif self._faults:
            st.level = DiagnosticStatus.WARN
            st.message = ', '.join(f'{k}: {v}' for k, v in sorted(self._faults.items()))
        else:
            st.level, st.message = DiagnosticStatus.OK, 'ok'
        st.values = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
        return st

    def _report(self):
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._pub.publish(msg)
        self._reset_window()


def _fmt(value):
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def diagnostic_values(status: DiagnosticStatus) -> dict:
    """``{key: value}`` of a `DiagnosticStatus`, numbers parsed back to float where they parse."""
    out = {}
    for kv in status.values:
        try:
            out[kv.key] = float(kv.value)
        except ValueError:
            out[kv.key] = kv.value
    return out
