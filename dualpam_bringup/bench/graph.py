"""Benchmark the node graph on the simulated plant: latency, deadline share, CPU, memory, RTF.

1. Separate processes in real time at ``--rate`` (500 Hz) for ``--duration`` s (60): the share
   of samples whose valve commands (both sides) reach the driver within one sample period
   (goal >= 99.5 %), the sample-to-command latency p50/p99 measured in the driver (goal p99 <
   1.5 ms), and CPU share (of one core) and resident memory per node (goal < 100 MB each).
2. The highest rate of ``--sweep`` meeting both goals, separate processes and single process
   (each rate run for ``--sweep-duration`` s).
3. The lockstep real-time factor (simulated s per wall s, goal >= 10), single and separate
   processes, over ``--lockstep-duration`` simulated seconds.

First of all it measures rclpy's own floor in the same conditions (`bench_floor`: a relay
pair of trivial nodes, the graph's executor, QoS and message type): CPU per message handled
(received or published), and the lockstep round trip.  Every node's CPU per sample is then
printed as a ratio to the floor for the messages that node handles per sample, counted from
the running graph's wiring (topics it subscribes to that have a publisher, topics it
publishes that have a subscriber; not /diagnostics, /rosout, /parameter_events; /clock in
lockstep only), and as a ratio to the CPU of its node in the graph's skeleton (below), the
floor measured directly in the same layout; the lockstep real-time factors beside the floor's
(goal of each node: at most 1.5x its floor, judged on the skeleton's where it ran).

Right after the floor it runs the graph's skeleton (`bench_skeleton`) at ``--rate`` for
``--skeleton-duration`` s (10: 5,000 samples at 500 Hz, enough for a p99 and for the 0.5 % the
share may miss), separate processes and one process, with the same ``--rt-priority`` and
``--pin`` as the graph: the same seven nodes, topics, message types, QoS, executor and
messages per sample, with callbacks that only pair by stamp and republish.  Its share and p99
against the goals say whether the goals are within reach of rclpy on this machine at all, so
that a missed goal can be put down to the nodes' code or to the floor.

The first ``--warmup`` seconds of each real-time run (process start, discovery) are left out of
the statistics.  Results come from the nodes' own /diagnostics (1 Hz), so the benchmark adds
no per-sample traffic; CPU time and resident memory of each process come from psutil (memory
sampled once a second).  The single-process graph runs `sim_bringup.run_one_process` in a
process of its own, so that its usage is measured apart from this one's.  ``--doc PAGE``
also writes the results tables into the page's generated block ``bench-graph``.  Timings
depend on what else runs on the machine: run it alone.
"""
import argparse
import math
import multiprocessing
import os
import subprocess
import time
from collections.abc import Callable, Mapping

import psutil
import rclpy
from diagnostic_msgs.msg import DiagnosticArray

from dualpam_bringup.bench.floor import measure_floor, measure_round_trip
from dualpam_bringup.bench.processes import start_worker, stop_workers
from dualpam_bringup.bench.skeleton import SkeletonResult, measure_skeleton
from dualpam_bringup.bench.tables import markdown_table, measured_line
from dualpam_bringup.graph.cpu_pinning import add_pin_option, pin_cpus
from dualpam_bringup.graph.fifo_priority import check_fifo_permitted, rt_priority
from dualpam_bringup.node_table import GRAPH, graph_name
from dualpam_bringup.sim_bringup import GraphOptions, ProcessGraph, run_one_process
from dualpam_drivers import rig
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_drivers.namespace_option import add_namespace_option
from dualpam_drivers.ros.graph_claim import claim
from dualpam_drivers.ros.runtime import diagnostic_values, make_executor
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.topics import DIAGNOSTICS, in_graph, push_namespace
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['GOAL_SHARE', 'GOAL_P99_S', 'GOAL_RSS_MB', 'GOAL_RTF', 'GOAL_FLOOR_RATIO',
           'DiagnosticsProbe', 'add_arguments', 'lockstep_rtf_floor', 'meets_goals',
           'process_usage', 'results_markdown', 'rtf_text', 'run', 'run_one', 'run_separate']

GOAL_SHARE = 0.995
GOAL_P99_S = 1.5e-3
GOAL_RSS_MB = 100.0
GOAL_RTF = 10.0
#: Goal of every node: CPU per sample at most this times the floor of its messages.
GOAL_FLOOR_RATIO = 1.5
#: Topics that are not part of a sample's traffic (/clock is, in lockstep only).
_NOT_SAMPLED = ('/diagnostics', '/rosout', '/parameter_events')
#: Deliveries on the lockstep critical path of one sample, separate processes: plant ->
#: driver -> pressure loops -> driver -> plant (the position loops answer off it, d = 1).
_LOCKSTEP_HOPS = 4
#: Nodes woken by a wall-clock timer every sample in real time (their floor is the ping
#: node's: timer, one receive, one publish).
_TIMED = ('plant',)
#: The generated block of a doc page that ``--doc`` rewrites.
DOC_BLOCK = 'bench-graph'
#: Seconds the probe dispatches (and drops) what is queued from the last run before a run.
_DRAIN_S = 0.3
#: Seconds between resident-memory samples.
_SAMPLE_PERIOD_S = 1.0
_MODES = ('separate processes', 'single process')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam bench graph``."""
    parser.add_argument('--duration', type=float, default=60.0, metavar='S',
                        help='real-time run at --rate, s')
    parser.add_argument('--rate', type=float, default=rig.SAMPLE_RATE_HZ, metavar='HZ',
                        help='sample rate, Hz')
    parser.add_argument('--warmup', type=float, default=3.0, metavar='S',
                        help='start of each run left out of the statistics, s')
    parser.add_argument('--sweep', default='500,750,1000,1500', metavar='HZ,HZ,...',
                        help="rates tried for the highest rate meeting both goals, Hz ('': "
                             'no sweep)')
    parser.add_argument('--sweep-duration', type=float, default=10.0, metavar='S',
                        help='length of each sweep run, s')
    parser.add_argument('--lockstep-duration', type=float, default=20.0, metavar='S',
                        help='simulated seconds of each lockstep run, s (0: none; the plant '
                             'reports once a second, so a factor needs two of its reports: '
                             '20 s or more)')
    parser.add_argument('--floor-duration', type=float, default=5.0, metavar='S',
                        help="measuring window of rclpy's floor (relay pair), s")
    parser.add_argument('--skeleton-duration', type=float, default=10.0, metavar='S',
                        help="measuring window of the graph's skeleton at --rate (the graph's "
                             'nodes and wiring without their computation), separate processes '
                             'and one process, s (0: none)')
    parser.add_argument('--rt-priority', type=rt_priority, default=0, metavar='N',
                        help='SCHED_FIFO priority of plant, driver and pressure loops '
                             '(separate processes) and of the whole graph (single process) in '
                             'the real-time runs; 0: normal scheduling')
    add_pin_option(parser)
    add_doc_option(parser, DOC_BLOCK)
    add_namespace_option(parser)


def process_usage(pid: int) -> tuple[float, float]:
    """``(cpu_s, rss_mb)`` of process `pid`: user + system CPU time, s, and resident memory,
    MiB; NaN for a process that is gone."""
    try:
        proc = psutil.Process(pid)
        with proc.oneshot():
            cpu = proc.cpu_times()
            rss = proc.memory_info().rss
    except psutil.Error:
        return math.nan, math.nan
    return cpu.user + cpu.system, rss / 2**20


class DiagnosticsProbe:
    """A node in this process that keeps the newest /diagnostics status of every node of the
    graph in `namespace` (``/`` by default)."""

    def __init__(self, namespace: str = '/') -> None:
        self.namespace = namespace
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_graph_probe', context=self.context)
        self.latest = {}                 # node name -> (wall time, values)
        self.history = {}                # node name -> [(wall time, values)]
        self.node.create_subscription(DiagnosticArray, in_graph(namespace, DIAGNOSTICS),
                                      self._on_msg, 50)
        self.executor = make_executor('events', self.context)
        self.executor.add_node(self.node)

    def name(self, node: str) -> str:
        """The full name of the graph's node `node` (``/plant``, ``/pam_a/position_loop``)."""
        return in_graph(self.namespace, node)

    def _on_msg(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for st in msg.status:
            entry = (now, diagnostic_values(st))
            self.latest[st.name] = entry
            self.history.setdefault(st.name, []).append(entry)

    def spin_for(self, seconds: float, until: Callable[[], bool] | None = None) -> None:
        """Dispatch /diagnostics for `seconds` (s) or until `until()` is true."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until is not None and until()):
            self.executor.spin_once(timeout_sec=0.05)

    def reset(self) -> None:
        """Forget every status received so far, with those still queued from the last run
        (they arrive while the probe is not dispatching, between runs)."""
        self.spin_for(_DRAIN_S)
        self.latest.clear()
        self.history.clear()

    def wait_for_graph(self, alive: Callable[[], bool], lockstep: bool,
                       timeout_s: float = 30.0) -> dict:
        """Dispatch until every node of `GRAPH` is seen (or `alive()` is false, or
        `timeout_s` passes); returns `wiring` then."""
        end = time.monotonic() + timeout_s
        wiring = self.wiring(lockstep)
        while len(wiring) < len(GRAPH) and alive() and time.monotonic() < end:
            self.spin_for(0.2)
            wiring = self.wiring(lockstep)
        return wiring

    def wiring(self, lockstep: bool, nodes: Mapping[str, tuple[str, str]] | None = None) -> dict:
        """``{graph name: (received, published)}``: the sampled topics each node of `GRAPH`
        subscribes to that have a publisher, and publishes that have a subscriber (one message
        each per sample); /clock counts in `lockstep` only.  Nodes not found are left out.

        `nodes` (``{graph name: (node name, namespace)}``) reads other nodes in the place of
        `GRAPH`'s: `bench_skeleton.NODES` gives the skeleton's wiring.
        """
        node = self.node
        skip = _NOT_SAMPLED if lockstep else _NOT_SAMPLED + ('/clock',)
        found = set(node.get_node_names_and_namespaces())
        if nodes is None:
            nodes = {graph_name(exe, ns): (exe, push_namespace(self.namespace, ns))
                     for exe, ns in GRAPH}
        out = {}
        for name, (exe, ns) in nodes.items():
            if (exe, ns) not in found:
                continue
            subs = node.get_subscriber_names_and_types_by_node(exe, ns)
            pubs = node.get_publisher_names_and_types_by_node(exe, ns)
            received = sum(1 for t, _ in subs
                           if t not in skip and node.count_publishers(t) > 0)
            published = sum(1 for t, _ in pubs
                            if t not in skip and node.count_subscribers(t) > 0)
            out[name] = (received, published)
        return out

    def close(self) -> None:
        """Shut the executor down (it lets go of the node's entities), destroy the node and shut
        its context down."""
        self.executor.shutdown()
        destroy_nodes([self.node])
        rclpy.try_shutdown(context=self.context)


def _options(probe: 'DiagnosticsProbe', rate: float, seconds: float, warmup: float,
             lockstep: bool = False, rt_priority: int = 0, pin: tuple = ()) -> GraphOptions:
    """Real time: the plant runs until stopped; lockstep: `seconds` of simulated time; in the
    probe's namespace."""
    skip = 0 if lockstep else int(warmup * rate)
    return GraphOptions(lockstep=lockstep, duration_s=seconds if lockstep else 0.0,
                        sample_rate_hz=rate, overrides=(('statistics_skip_samples', skip),),
                        rt_priority=rt_priority, pin_cpus=pin, namespace=probe.namespace)


def _driver_result(probe: DiagnosticsProbe) -> dict | None:
    entry = probe.latest.get(probe.name('/daq_driver'))
    if entry is None:
        return None
    v = entry[1]
    return {'share': v.get('on_time_share', math.nan),
            'p50_s': v.get('latency_p50_ms', math.nan) * 1e-3,
            'p99_s': v.get('latency_p99_ms', math.nan) * 1e-3,
            'answered': v.get('answered', 0), 't': entry[0]}


def _rtf(probe: DiagnosticsProbe, period_s: float) -> float:
    """Simulated s per wall s from the plant's sample counts (NaN with fewer than two).

    Only the run's own statuses count: a status of the previous run's plant that the
    middleware delivers after `reset` (a larger count than the new plant's) ends before the
    last drop of the count.  Taking it as the first entry made the factor negative.
    """
    hist = [(t, v['samples']) for t, v in probe.history.get(probe.name('/plant'), [])
            if v['samples'] > 0]
    drops = [i for i in range(1, len(hist)) if hist[i][1] < hist[i - 1][1]]
    if drops:
        hist = hist[drops[-1]:]
    if len(hist) < 2 or hist[-1][0] <= hist[0][0]:
        return math.nan
    return (hist[-1][1] - hist[0][1]) * period_s / (hist[-1][0] - hist[0][0])


def rtf_text(rtf: float) -> str:
    """A real-time factor as printed: ``3.41x``, or why there is none (NaN from `_rtf`)."""
    if math.isnan(rtf):
        return 'n/a (fewer than two plant statuses: use a longer --lockstep-duration)'
    return f'{rtf:.2f}x'


def _measure(probe: DiagnosticsProbe, rate: float, seconds: float, warmup: float,
             alive: Callable[[], bool], pids: Mapping[str, int]) -> tuple[float, dict, float]:
    """Wait for the warm-up (answered samples), then measure `seconds`; returns
    ``(wall_s, usage, start)`` with usage ``{name: (cpu share of a core, rss MB, max rss
    MB)}``, the resident memory sampled every second, and the window's start (monotonic s)."""
    def warmed() -> bool:
        d = _driver_result(probe)
        return d is not None and d['answered'] >= warmup * rate
    probe.spin_for(120.0, until=lambda: warmed() or not alive())
    start = {n: process_usage(pid) for n, pid in pids.items()}
    peak = {n: rss for n, (_, rss) in start.items()}
    t0 = time.monotonic()
    while (left := seconds - (time.monotonic() - t0)) > 0 and alive():
        probe.spin_for(min(_SAMPLE_PERIOD_S, left), until=lambda: not alive())
        for n, pid in pids.items():
            peak[n] = max(peak[n], process_usage(pid)[1])
    wall = time.monotonic() - t0
    end = {n: process_usage(pid) for n, pid in pids.items()}
    t_end = time.monotonic()
    probe.spin_for(3.0, until=lambda: (_driver_result(probe) or {'t': 0})['t'] > t_end + 0.05)
    return wall, {n: ((end[n][0] - start[n][0]) / wall, end[n][1], max(peak[n], end[n][1]))
                  for n in end}, t0


def _lockstep_wait(probe: DiagnosticsProbe, seconds: float,
                   alive: Callable[[], bool]) -> tuple[float, dict]:
    """Dispatch until a lockstep run of `seconds` simulated s ends; ``(wall_s, wiring)``, the
    wiring read once the plant reports."""
    t0 = time.monotonic()
    limit = seconds * 10 + 60
    wiring = probe.wait_for_graph(alive, lockstep=True)
    # the plant reports once it is stepping: every endpoint is matched by then
    probe.spin_for(limit, until=lambda: probe.name('/plant') in probe.latest or not alive())
    if alive():
        wiring = probe.wiring(lockstep=True)
    probe.spin_for(limit - (time.monotonic() - t0), until=lambda: not alive())
    return time.monotonic() - t0, wiring


def _cycle_rates(probe: DiagnosticsProbe, names: Mapping, since: float) -> dict:
    """``{name: cycles per s}``: the mean ``rate_hz`` of each node's statuses received after
    `since` (monotonic s), NaN without any; `names` maps a usage name to the node's full name."""
    out = {}
    for name, fqn in names.items():
        rates = [v['rate_hz'] for t, v in probe.history.get(fqn, []) if t > since
                 and isinstance(v.get('rate_hz'), float)]
        out[name] = sum(rates) / len(rates) if rates else math.nan
    return out


def run_separate(probe: DiagnosticsProbe, rate: float, seconds: float, warmup: float,
                 lockstep: bool = False, rt_priority: int = 0, pin: tuple = ()) -> dict:
    """One run of the graph, one process per node (`pin`: CPUs of the critical ones);
    returns a result dict."""
    probe.reset()
    opts = _options(probe, rate, seconds, warmup, lockstep, rt_priority, pin)
    with ProcessGraph(opts, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) as graph:
        plant = graph.procs['plant']
        if lockstep:
            (wall, wiring), usage = _lockstep_wait(probe, seconds,
                                                   lambda: plant.poll() is None), {}
        else:
            wall, usage, since = _measure(probe, rate, seconds, warmup,
                                          lambda: plant.poll() is None,
                                          {n: p.pid for n, p in graph.procs.items()})
            wiring = probe.wiring(lockstep=False)
            rates = _cycle_rates(probe, {n: probe.name('/' + n) for n in graph.procs}, since)
    return {'driver': _driver_result(probe), 'rtf': _rtf(probe, 1.0 / rate), 'wall_s': wall,
            'usage': usage, 'wiring': wiring, 'rates': rates if not lockstep else {}}


def _one_process_graph(options: GraphOptions) -> None:
    """Body of the one-process graph's own process; its output is discarded."""
    start_worker()
    raise SystemExit(run_one_process(options))


def run_one(probe: DiagnosticsProbe, rate: float, seconds: float, warmup: float,
               lockstep: bool = False, rt_priority: int = 0, pin: tuple = ()) -> dict:
    """One run of the whole graph in one process of its own (on the CPUs `pin`, if any);
    returns a result dict."""
    probe.reset()
    opts = _options(probe, rate, seconds, warmup, lockstep, rt_priority)
    proc = multiprocessing.get_context('spawn').Process(
        target=_one_process_graph, args=(opts,), name='dualpam-graph')
    proc.start()
    if pin:                              # before rclpy starts its threads: they inherit it
        os.sched_setaffinity(proc.pid, pin)
    try:
        if lockstep:
            (wall, wiring), usage = _lockstep_wait(probe, seconds, proc.is_alive), {}
        else:
            wall, usage, since = _measure(probe, rate, seconds, warmup, proc.is_alive,
                                          {'graph': proc.pid})
            wiring = probe.wiring(lockstep=False)
            rates = _cycle_rates(probe, {'graph': probe.name('/plant')}, since)
    finally:
        stop_workers([proc])             # the graph stops cleanly (the driver vents)
    return {'driver': _driver_result(probe), 'rtf': _rtf(probe, 1.0 / rate), 'wall_s': wall,
            'usage': usage, 'wiring': wiring, 'rates': rates if not lockstep else {}}


def meets_goals(result: Mapping) -> bool:
    """Whether a real-time run met the share and p99 latency goals."""
    d = result['driver']
    return d is not None and _within_goals(d['share'], d['p99_s'])


def _within_goals(share: float, p99_s: float) -> bool:
    return share >= GOAL_SHARE and p99_s < GOAL_P99_S


def lockstep_rtf_floor(round_trip_s: float, message_s: float, wiring: Mapping,
                       period_s: float, single: bool, cores: int) -> float:
    """The lockstep real-time factor that rclpy's floor alone allows, simulated s per wall s.

    A lockstep sample takes at least the longer of two bounds: the `_LOCKSTEP_HOPS`
    deliveries of its critical path one after the other, half the relay pair's lockstep
    round trip `round_trip_s` (s) each; and the CPU of all its messages (`wiring`, ``{node:
    (received, published)}``, at `message_s` s each) on one core (one process: one executor
    thread) or on `cores` cores (separate processes).  `period_s` is the sample period, s.
    """
    messages = sum(r + p for r, p in wiring.values())
    per_sample = max(_LOCKSTEP_HOPS * round_trip_s / 2,
                     messages * message_s / (1 if single else max(cores, 1)))
    return period_s / per_sample if per_sample > 0 else math.nan


def _floor_rows(result: Mapping, floor_s: float, rate: float, timer_s: float = 0.0,
                skeleton: Mapping[str, float] | None = None) -> list[tuple]:
    """``(node, received, published, CPU us/sample, floor us/sample, ratio, skeleton
    us/sample, ratio to it)`` per process.

    CPU per sample is the CPU share over the node's own cycle rate in the window (its
    diagnostics; the sample rate `rate` where it has none), so a node that missed samples is
    not charged for them; a process holding the whole graph counts all its nodes' messages,
    at the plant's rate.  The floor is the relay pair's CPU per message `floor_s` (s) times
    the messages; the nodes of `_TIMED` get `timer_s` (s, a timer's wake-up) on top.
    `skeleton` (``{name: share of a core}``, the skeleton's node in separate processes)
    gives the direct floor of each node at `rate`; NaN where it is missing.
    """
    wiring = result.get('wiring') or {}
    rates = result.get('rates') or {}
    rows = []
    for name, (cpu, _, _) in sorted(result['usage'].items()):
        cycles = rates.get(name, math.nan)
        cycles = cycles if cycles > 0 else rate
        r, p = wiring.get(name) or (
            (sum(v[0] for v in wiring.values()), sum(v[1] for v in wiring.values()))
            if name == 'graph' else (math.nan, math.nan))
        cpu_us = 1e6 * cpu / cycles
        floor_us = 1e6 * ((r + p) * floor_s + (timer_s if name in _TIMED else 0.0))
        bare_us = 1e6 * (skeleton or {}).get(name, math.nan) / rate
        rows.append((name, r, p, cpu_us, floor_us, _ratio(cpu_us, floor_us), bare_us,
                     _ratio(cpu_us, bare_us)))
    return rows


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


def _skeleton_cpu(results: Mapping, mode: str) -> Mapping[str, float]:
    """The skeleton's CPU per process in `mode` (``{name: share of a core}``; {} without a
    skeleton run)."""
    res = (results.get('skeleton') or {}).get(mode)
    return res.node_cpu if res is not None else {}


def _judged(row: tuple) -> float:
    """The ratio a row's goal is judged on: to the skeleton's node where measured, else to
    the relay pair's estimate."""
    return row[7] if math.isfinite(row[7]) else row[5]


def _fmt_ratio_rows(rows: list[tuple]) -> list[tuple]:
    out = []
    for row in rows:
        n, r, p, c, f, x, b, y = row
        out.append((n, f'{r:g}', f'{p:g}', f'{c:.0f}', f'{f:.0f}', f'{x:.2f}',
                     '-' if math.isnan(b) else f'{b:.0f}', '-' if math.isnan(y) else f'{y:.2f}',
                     'met' if _judged(row) <= GOAL_FLOOR_RATIO else 'missed'))
    return out


_RATIO_HEAD = ('node', 'received / sample', 'published / sample', 'CPU us / sample',
               'floor us / sample', 'ratio', 'skeleton us / sample', 'ratio to skeleton',
               f'goal <= {GOAL_FLOOR_RATIO:g}x')


def _print_ratio_rows(rows: list[tuple]) -> None:
    print(f'{"node":<22}{"recv":>5}{"pub":>5}{"CPU us/sample":>15}{"floor us":>10}{"ratio":>8}'
          f'{"skeleton us":>13}{"ratio":>8}')
    for row in rows:
        n, r, p, c, f, x, b, y = row
        print(f'{n:<22}{r:>5g}{p:>5g}{c:>15.0f}{f:>10.0f}{x:>8.2f}{b:>13.0f}{y:>8.2f}'
              f'{"" if _judged(row) <= GOAL_FLOOR_RATIO else "  > goal"}')


def _timer_s(floor) -> float:
    """A wall-clock timer's wake-up, s: the ping node's CPU per ping beyond its two messages."""
    extra = floor.ping_s - 2 * floor.separate_s
    return extra if extra > 0 else 0.0


def _fmt_floor(floor, trip) -> str:
    return (f"rclpy's floor (relay pair, same executor, QoS and message type): "
            f'{1e6 * floor.separate_s:.0f} us CPU per message handled in separate processes, '
            f'{1e6 * floor.single_s:.0f} us in one process, a timer wake-up '
            f'{1e6 * _timer_s(floor):.0f} us; lockstep round trip '
            f'{1e6 * trip.separate_s:.0f} us separate, {1e6 * trip.single_s:.0f} us in one '
            'process')


def _fmt_driver(d: Mapping | None) -> str:
    if d is None:
        return 'no driver statistics (graph did not run)'
    return (f"within period {100 * d['share']:.2f} %, latency p50 {1e3 * d['p50_s']:.2f} ms, "
            f"p99 {1e3 * d['p99_s']:.2f} ms ({int(d['answered'])} answered)")


def _fmt_skeleton(mode: str, s: SkeletonResult) -> str:
    """The skeleton's run in `mode`, with what it says about the goals."""
    if not s.answered:
        return f'{mode}: no answers (the skeleton did not run)'
    verdict = ('the goals are within reach here (the gap is in the nodes)'
               if _within_goals(s.share, s.p99_s) else
               'the goals are out of reach here (no node code can meet them on this machine)')
    return (f'{mode}: within period {100 * s.share:.2f} %, latency p50 {1e3 * s.p50_s:.2f} ms, '
            f'p99 {1e3 * s.p99_s:.2f} ms ({s.answered} answered), CPU {100 * s.cpu_share:.0f} % '
            f'of a core -> {verdict}')


def _cpu_percent(result: Mapping) -> float:
    return 100 * sum(u[0] for u in result['usage'].values())


def _sweep_rates(text: str) -> list[float]:
    try:
        rates = [float(r) for r in text.split(',') if r.strip()]
    except ValueError:
        raise CommandError(f"--sweep takes rates in Hz separated by commas, got '{text}'") from None
    if any(not r > 0 for r in rates):
        raise CommandError(f"--sweep rates must be > 0 Hz, got '{text}'")
    return rates


def results_markdown(results: Mapping, command: str, load_before: float) -> str:
    """The results tables of one run of the benchmark, in Markdown.

    Parameters
    ----------
    results : mapping
        As `run` collects them: ``rate``, ``duration_s``, ``main`` (a result dict), ``sweep``
        (``{mode: [(rate, result), ...]}``), ``sweep_duration_s``, ``lockstep``
        (``{mode: (rtf, floor's rtf)}``), ``lockstep_duration_s``, ``floor``
        (`bench_floor.FloorResult`), ``round_trip`` (`bench_floor.RoundTrip`), and optionally
        ``skeleton`` (``{mode: bench_skeleton.SkeletonResult}``) with
        ``skeleton_duration_s``.
    command : str
        The command line that measured.
    load_before : float
        1-minute load average before the run.
    """
    main = results['main']
    d = main['driver']
    parts = [measured_line(command, load_before),
             f"**Separate processes, {results['rate']:g} Hz, {results['duration_s']:g} s:** "
             f"{_fmt_driver(d)}; goals (>= {100 * GOAL_SHARE:g} % within the period, p99 < "
             f"{1e3 * GOAL_P99_S:g} ms): {'met' if meets_goals(main) else 'NOT met'}."]
    rows = [(name, f'{100 * cpu:.1f}', f'{rss:.1f}', f'{peak:.1f}')
            for name, (cpu, rss, peak) in sorted(main['usage'].items())]
    peak = max((u[2] for u in main['usage'].values()), default=math.nan)
    rows.append(('total', f'{_cpu_percent(main):.1f}', '', f'{peak:.1f} (goal < '
                 f'{GOAL_RSS_MB:g} per node)'))
    parts.append(markdown_table(('node', 'CPU % of a core', 'RSS MB', 'max RSS MB'), rows))
    floor, rate = results['floor'], results['rate']
    parts.append(f"**Against rclpy's floor.** {_fmt_floor(floor, results['round_trip'])}. "
                 'Each node (separate processes, above) against the floor for the messages it '
                 "handles per sample (from the graph's wiring), and against its node in the "
                 "graph's skeleton (below), the floor measured in the same layout; the goal is "
                 'judged on the ratio to the skeleton where it ran:')
    parts.append(markdown_table(_RATIO_HEAD, _fmt_ratio_rows(
        _floor_rows(main, floor.separate_s, rate, _timer_s(floor),
                    _skeleton_cpu(results, _MODES[0])))))
    single = _single_at(results, rate)
    if single is not None:
        parts.append(f'The single process at {rate:g} Hz (sweep run) against the one-process '
                     'floor:')
        parts.append(markdown_table(_RATIO_HEAD, _fmt_ratio_rows(
            _floor_rows(single, floor.single_s, rate, skeleton=_skeleton_cpu(results,
                                                                              _MODES[1])))))
    if results.get('skeleton'):
        parts.append(f"**The graph's skeleton** ({results['skeleton_duration_s']:g} s at "
                     f'{rate:g} Hz: the same seven nodes, topics, message types, QoS, executor '
                     'and messages per sample, but callbacks that only pair by stamp and '
                     'republish). rclpy alone with this wiring, against the goals (>= '
                     f'{100 * GOAL_SHARE:g} % within the period, p99 < {1e3 * GOAL_P99_S:g} '
                     'ms): ' + '; '.join(_fmt_skeleton(mode, res)
                                         for mode, res in results['skeleton'].items()) + '.')
    if results['sweep']:
        rows, best = [], []
        for mode, runs in results['sweep'].items():
            for rate, res in runs:
                r = res['driver'] or {'share': math.nan, 'p50_s': math.nan, 'p99_s': math.nan}
                rows.append((mode, f'{rate:g}', f"{100 * r['share']:.2f}",
                             f"{1e3 * r['p50_s']:.2f}", f"{1e3 * r['p99_s']:.2f}",
                             f'{_cpu_percent(res):.0f}', 'met' if meets_goals(res) else 'missed'))
            ok = [rate for rate, res in runs if meets_goals(res)]
            best.append(f'{mode} {max(ok):g} Hz' if ok else f'{mode} none')
        parts.append(f"**Rate sweep** ({results['sweep_duration_s']:g} s per rate); highest "
                     f"rate meeting both goals: {', '.join(best)}.")
        parts.append(markdown_table(('graph', 'rate Hz', 'within period %', 'p50 ms', 'p99 ms',
                                     'CPU % of a core', 'goals'), rows))
    if results['lockstep']:
        parts.append(f"**Lockstep real-time factor** ({results['lockstep_duration_s']:g} s "
                     'simulated, goal >= ' f'{GOAL_RTF:g}x): ' + ', '.join(
                         f"{mode} {rtf_text(rtf)} (rclpy's floor allows {best:.2f}x)"
                         for mode, (rtf, best) in results['lockstep'].items()) + '.')
    return '\n\n'.join(parts)


def _single_at(results: Mapping, rate: float) -> Mapping | None:
    """The single-process sweep run at `rate` (Hz), if the sweep had one."""
    for r, res in results['sweep'].get(_MODES[1], []):
        if r == rate and res['usage']:
            return res
    return None


def run(args: argparse.Namespace) -> int:
    """``dualpam bench graph``: measure and print; returns the exit code (130/143 when
    interrupted by SIGINT/SIGTERM)."""
    rates = _sweep_rates(args.sweep)
    for name in ('duration', 'rate', 'sweep_duration', 'floor_duration'):
        if not getattr(args, name) > 0:
            raise CommandError(f"--{name.replace('_', '-')} must be > 0, got "
                               f'{getattr(args, name)}')
    if not args.skeleton_duration >= 0:
        raise CommandError(f'--skeleton-duration must be >= 0, got {args.skeleton_duration}')
    check_block(args.doc, DOC_BLOCK)
    pin = pin_cpus(args.pin)
    if args.rt_priority:
        check_fifo_permitted(args.rt_priority)
    with claim(args.namespace, 'a benchmark'):
        return run_interruptible('dualpam bench graph', lambda: _measure_all(args, rates, pin),
                                 left='nothing measured')


def _measure_all(args: argparse.Namespace, rates: list, pin: tuple) -> int:
    """The work of `run` once the options are checked."""
    load_before = os.getloadavg()[0]
    results = {'rate': args.rate, 'duration_s': args.duration, 'sweep': {},
               'sweep_duration_s': args.sweep_duration, 'lockstep': {},
               'lockstep_duration_s': args.lockstep_duration, 'skeleton': {},
               'skeleton_duration_s': args.skeleton_duration}
    probe = DiagnosticsProbe(args.namespace)
    try:
        print(f'# dualpam bench graph: {args.rate:g} Hz, {args.duration:g} s, separate processes '
              f'(load average before: {load_before:.2f} on {os.cpu_count()} cores)')
        rt = args.rt_priority
        if pin:
            print(f"# plant, driver, pressure loops on CPU {','.join(map(str, pin))}, the "
                  'other nodes on the rest; the single-process graph on those CPUs')
        floor = results['floor'] = measure_floor(args.rate, args.floor_duration, args.warmup,
                                                 lambda pid: process_usage(pid)[0])
        trip = results['round_trip'] = measure_round_trip(args.floor_duration)
        print(f'{_fmt_floor(floor, trip)} ({floor.relayed} relayed in '
              f'{args.floor_duration:g} s)')
        if rt:
            print(f'# plant, driver, pressure loops at SCHED_FIFO priority {rt}')
        for mode, single in zip(_MODES, (False, True)):
            if not args.skeleton_duration:
                break
            res = results['skeleton'][mode] = measure_skeleton(
                args.rate, args.skeleton_duration, args.warmup, single,
                lambda pid: process_usage(pid)[0], pin=pin, rt_priority=rt)
            print(f"the graph's skeleton (rclpy alone with this wiring), {args.rate:g} Hz, "
                  + _fmt_skeleton(mode, res))
        main = results['main'] = run_separate(probe, args.rate, args.duration, args.warmup,
                                              rt_priority=rt, pin=pin)
        print(_fmt_driver(main['driver']), '| goals:', 'met' if meets_goals(main) else 'NOT met')
        print('node                    CPU % of a core   RSS MB   max RSS MB')
        for name, (cpu, rss, peak) in sorted(main['usage'].items()):
            print(f'{name:<24}{100 * cpu:>10.1f}{rss:>12.1f}{peak:>12.1f}')
        peak = max((u[2] for u in main['usage'].values()), default=math.nan)
        print(f'{"total":<24}{_cpu_percent(main):>10.1f}   (RSS goal < {GOAL_RSS_MB:g} MB per '
              f'node: {"met" if peak < GOAL_RSS_MB else "NOT met"})')
        print(f'against the floor ({1e6 * floor.separate_s:.0f} us per message), goal <= '
              f'{GOAL_FLOOR_RATIO:g}x:')
        _print_ratio_rows(_floor_rows(main, floor.separate_s, args.rate, _timer_s(floor),
                                      _skeleton_cpu(results, _MODES[0])))
        for mode, fn in zip(_MODES, (run_separate, run_one)):
            if not rates:
                break
            runs = results['sweep'][mode] = []
            for rate in rates:
                res = fn(probe, rate, args.sweep_duration, args.warmup, rt_priority=rt,
                         pin=pin)
                runs.append((rate, res))
                print(f'{mode}, {rate:g} Hz: {_fmt_driver(res["driver"])}, CPU '
                      f'{_cpu_percent(res):.0f} % of a core -> '
                      f'{"meets" if meets_goals(res) else "misses"} goals')
            ok = [rate for rate, res in runs if meets_goals(res)]
            print(f'highest rate meeting both goals, {mode}: '
                  f'{f"{max(ok):g} Hz" if ok else "none of " + args.sweep}')
        if (single := _single_at(results, args.rate)) is not None:
            print(f'single process at {args.rate:g} Hz against the one-process floor '
                  f'({1e6 * floor.single_s:.0f} us per message):')
            _print_ratio_rows(_floor_rows(single, floor.single_s, args.rate,
                                          skeleton=_skeleton_cpu(results, _MODES[1])))
        for mode, fn in zip(reversed(_MODES), (run_one, run_separate)):
            if not args.lockstep_duration:
                break
            res = fn(probe, args.rate, args.lockstep_duration, 0.0, lockstep=True)
            single = mode == _MODES[1]
            best = lockstep_rtf_floor(trip.single_s if single else trip.separate_s,
                                      floor.single_s if single else floor.separate_s,
                                      res['wiring'], 1.0 / args.rate, single,
                                      os.cpu_count() or 1)
            results['lockstep'][mode] = (res['rtf'], best)
            print(f'lockstep real-time factor, {mode}: {rtf_text(res["rtf"])} '
                  f"(goal >= {GOAL_RTF:g}x; rclpy's floor allows {best:.2f}x)")
        print(f'# load average after: {os.getloadavg()[0]:.2f}')
    finally:
        probe.close()
    if args.doc:
        command = (f'dualpam bench graph --duration {args.duration:g} --rate {args.rate:g} '
                   f"--sweep '{args.sweep}' --sweep-duration {args.sweep_duration:g} "
                   f'--lockstep-duration {args.lockstep_duration:g} '
                   f'--floor-duration {args.floor_duration:g} '
                   f'--skeleton-duration {args.skeleton_duration:g}'
                   + (f' --rt-priority {rt}' if rt else '')
                   + (f' --pin {args.pin}' if pin else ''))
        write_doc_block(args.doc, DOC_BLOCK, results_markdown(results, command, load_before))
    return 0
