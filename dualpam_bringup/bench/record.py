"""Benchmark the recorder: live at 500 Hz with every topic recorded, and offline throughput.

Live: a synthetic publisher process stands in for the graph (its 12 sampled topics, same
types, reliable keep-last 10, stamped at the sample time) and the ``recorder`` node runs in a
process of its own; ``--graph`` runs the simulated graph (one process per node, real time)
instead of (or beside, with ``--synthetic``) the publishers.  Reported: messages published
against recorded per topic (and gaps in the header stamps, which also catch drops of a real
graph), the recorder's CPU share (CPU time / wall time, % of one core) and its resident memory
over the run with the slope of its second half (both from psutil).  Offline: BagWriter
throughput in messages/s.  ``--doc PAGE`` also writes the results table into the page's
generated block ``bench-record``.
"""
import argparse
import math
import multiprocessing
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping

import numpy as np
import psutil

from dualpam_bringup.bench.tables import markdown_table, measured_line
from dualpam_bringup.graph.child_processes import spawn
from dualpam_bringup.node_table import NODES
from dualpam_bringup.sim_bringup import GraphOptions, ProcessGraph
from dualpam_control.evaluation.output_files import check_output_dir
from dualpam_drivers import rig
from dualpam_drivers.bags.reader import Bag, open_bag
from dualpam_drivers.bags.writer import BagWriter
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_drivers.process_death import end_with_parent
from dualpam_drivers.ros import wire
from dualpam_sim.tools.arguments import positive_int
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['GOAL_OFFLINE_MSG_S', 'add_arguments', 'graph_topics', 'live', 'offline',
           'publish_graph_topics', 'results_markdown', 'run', 'scan_bag', 'sequence_gaps']

SAMPLE_RATE_HZ = rig.SAMPLE_RATE_HZ
#: Goal of the offline write throughput, messages/s.
GOAL_OFFLINE_MSG_S = 50_000
#: The generated block of a doc page that ``--doc`` rewrites.
DOC_BLOCK = 'bench-record'
_COMPRESSIONS = ('zstd', 'none')


def graph_topics() -> dict[str, tuple[str, int]]:
    """The graph's sampled topics (wire.py): name -> (type name, number of values)."""
    topics = {wire.ANALOG_INPUTS: ('sensor_msgs/msg/JointState', 3),
              wire.ANALOG_OUTPUTS: ('sensor_msgs/msg/JointState', 2),
              wire.JOINT_STATES: ('sensor_msgs/msg/JointState', 1),
              wire.REFERENCE: ('sensor_msgs/msg/JointState', 1)}
    for side in wire.SIDES:
        topics[wire.side_topic(side, wire.PRESSURE)] = ('sensor_msgs/msg/FluidPressure', 1)
        topics[wire.side_topic(side, wire.PRESSURE_REFERENCE)] = (
            'sensor_msgs/msg/FluidPressure', 1)
        topics[wire.side_topic(side, wire.VALVE_COMMAND)] = ('sensor_msgs/msg/JointState', 1)
        topics[wire.side_topic(side, wire.GAIN)] = ('sensor_msgs/msg/JointState', 2)
    return topics


def publish_graph_topics(duration_s: float, rate_hz: float, depth: int = 10,
                         on_start: Callable[[], None] | None = None) -> int:
    """Publish every graph topic at `rate_hz` (Hz) for `duration_s` (s) once all have a
    subscriber; returns the messages sent per topic.

    QoS as the graph's publishers (reliable, volatile) with keep-last `depth` (the graph: 10).
    Header stamps are the publish time; the value carries the sample index.  ``on_start()``
    is called when publishing starts.
    """
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import FluidPressure, JointState

    from dualpam_drivers.ros.teardown import destroy_nodes
    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('bench_publishers', context=ctx)
    pubs = []
    for name, (type_name, n_values) in graph_topics().items():
        if type_name.endswith('FluidPressure'):
            make = (lambda stamp, k: wire.fluid_pressure(stamp, rig.P_ATM_PA + k))
            cls = FluidPressure
        else:
            make = (lambda stamp, k, n=n_values: wire.joint_state(
                stamp, [f'c{i}' for i in range(n)], [0.001 * k] * n))
            cls = JointState
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        pubs.append((node.create_publisher(cls, name, qos), make))
    deadline = time.monotonic() + 60.0
    while any(pub.get_subscription_count() == 0 for pub, _ in pubs):
        if time.monotonic() > deadline:
            raise RuntimeError('the recorder never subscribed to every topic')
        time.sleep(0.05)
    if on_start is not None:
        on_start()
    period = 1.0 / rate_hz
    sent = 0
    t_next = time.monotonic()
    t_end = t_next + duration_s
    while t_next < t_end:
        stamp = time.time_ns()
        for pub, make in pubs:
            pub.publish(make(stamp, sent))
        sent += 1
        t_next += period
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    time.sleep(0.5)
    destroy_nodes([node])
    rclpy.try_shutdown(context=ctx)
    return sent


def _publisher_process(env: Mapping[str, str], duration_s: float, rate_hz: float, depth: int,
                       started: object, sent: object) -> None:
    """Body of the synthetic publishers' own process: `started` (an Event) is set when they
    publish, `sent` (a Value) receives the count per topic."""
    end_with_parent(multiprocessing.parent_process().pid)   # a killed benchmark takes it along
    os.environ.update(env)                  # before rclpy starts: the bench's own domain
    sent.value = publish_graph_topics(duration_s, rate_hz, depth, on_start=started.set)


def _usage(pid: int) -> tuple[float, float]:
    """``(cpu_s, rss_mb)``: user + system CPU time, s, and resident memory, MiB."""
    proc = psutil.Process(pid)
    with proc.oneshot():
        cpu = proc.cpu_times()
        return cpu.user + cpu.system, proc.memory_info().rss / 2**20


def _header_stamp_ns(data: bytes) -> int:
    """Header stamp of a little-endian CDR message that starts with std_msgs/Header, ns.

    (The CDR payload begins after 4 encapsulation bytes with the stamp's int32 sec and
    uint32 nanosec; reading them directly avoids deserialising millions of messages.)
    """
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def scan_bag(bag: Bag, stamped_topics: set[str]) -> tuple[dict, dict, dict]:
    """One pass over the raw messages: per topic sequence numbers, and for `stamped_topics`
    the log times and header stamps.  Returns ``(sequences, log_ns, stamp_ns)`` dicts of
    int64 arrays."""
    seqs, logs, stamps = {}, {}, {}
    for raw in bag.messages():
        seqs.setdefault(raw.topic, []).append(raw.sequence)
        if raw.topic in stamped_topics:
            logs.setdefault(raw.topic, []).append(raw.log_time_ns)
            stamps.setdefault(raw.topic, []).append(_header_stamp_ns(raw.data))
    as_array = (lambda d: {k: np.asarray(v, dtype=np.int64) for k, v in d.items()})
    return as_array(seqs), as_array(logs), as_array(stamps)


def _stamp_gaps(stamps_ns: np.ndarray, rate_hz: float) -> int:
    """Samples missing between consecutive header stamps (stamp step > 1.5 sample periods)."""
    if len(stamps_ns) < 2:
        return 0
    steps = np.diff(np.sort(stamps_ns)) * rate_hz / 1e9
    return int(np.sum(np.round(steps[steps > 1.5]) - 1))


def sequence_gaps(sequences: Mapping[str, np.ndarray]) -> dict[str, int]:
    """Per topic, messages missing between the first and last publisher sequence number.

    The middleware numbers each publisher's messages; with one publisher per topic (the
    graph's case) a gap is a message published but not recorded.
    """
    gaps = {}
    for topic, values in sequences.items():
        unique = np.unique(values)
        gaps[topic] = int(unique[-1] - unique[0] + 1 - len(unique)) if len(unique) else 0
    return gaps


def _stop(child: subprocess.Popen | None, timeout_s: float = 20.0) -> None:
    """SIGINT a child process that still runs; kill it if it does not end in `timeout_s`."""
    if child is None or child.poll() is not None:
        return
    child.send_signal(signal.SIGINT)
    try:
        child.wait(timeout_s)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def live(duration_s: float, out_dir: str, synthetic: bool = True, graph: bool = False,
         rate_hz: float = SAMPLE_RATE_HZ, depth: int = 10, warmup_s: float = 3.0,
         report: Callable[[dict], None] | None = None) -> dict:
    """Run the live benchmark; returns a dict of results.

    Parameters
    ----------
    duration_s : float
        Measured recording time, s (after `warmup_s`).
    out_dir : str
        The bag goes to ``out_dir/bench_bag``.
    synthetic : bool
        Publish the graph's topics from a process of synthetic publishers.
    graph : bool
        Run the simulated graph (one process per node, real time) beside the recorder.
    rate_hz : float
        Synthetic publishing rate per topic, Hz.
    depth : int
        Keep-last depth of the synthetic publishers.
    warmup_s : float
        Time between the start of publishing and the start of the measurement, s.
    report : callable, optional
        ``report(results)`` is called with the CPU and memory results as soon as the
        recording ended, before the bag is analysed.
    """
    # A domain of this run's own, inside 0-101 (higher ids can collide with Linux's ephemeral
    # ports); every child process gets it.
    child_env = {'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID') or str(20 + os.getpid() % 80),
                 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env = dict(os.environ, **child_env)
    bag_dir = os.path.join(out_dir, 'bench_bag')
    publisher = nodes = recorder = None
    try:
        if graph:
            nodes = ProcessGraph(GraphOptions(), env=env, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        recorder = spawn(
            [sys.executable, '-m', NODES['recorder'][0], '--ros-args',
             '-p', f'output:={bag_dir}', '-p', 'exclude_regex:=^/(rosout|parameter_events)$'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if synthetic:     # the publishers start once the recorder subscribed to every topic
            ctx = multiprocessing.get_context('spawn')
            started, sent = ctx.Event(), ctx.Value('q', -1)
            publisher = ctx.Process(target=_publisher_process, name='bench-publishers', args=(
                child_env, duration_s + warmup_s + 1.0, rate_hz, depth, started, sent))
            publisher.start()
            while not started.wait(0.5):
                if not publisher.is_alive() or recorder.poll() is not None:
                    raise CommandError('the synthetic publishers did not start (did the '
                                       'recorder subscribe?)')
        time.sleep(warmup_s)
        try:
            t0, cpu0 = time.monotonic(), _usage(recorder.pid)[0]
            rss = []
            while time.monotonic() - t0 < duration_s and recorder.poll() is None:
                rss.append((time.monotonic() - t0, _usage(recorder.pid)[1]))
                time.sleep(1.0)
            wall, cpu = time.monotonic() - t0, _usage(recorder.pid)[0] - cpu0
        except psutil.Error:
            raise CommandError(f'the recorder exited early (code {recorder.poll()})') from None
        published = None
        if publisher is not None:
            publisher.join(60)
            published = sent.value
        if nodes is not None:
            nodes.stop(grace_s=30.0)
        time.sleep(0.5)
        _stop(recorder, 60.0)
    finally:   # never leave a child running, also when something above failed
        if publisher is not None and publisher.is_alive():
            publisher.terminate()
            publisher.join(20)
        if nodes is not None:
            nodes.stop()
        _stop(recorder)
    results = {'duration_s': wall, 'cpu_percent_of_core': 100.0 * cpu / wall,
               'rss_mb': rss, 'bag': bag_dir}
    if len(rss) >= 4:
        half = rss[len(rss) // 2:]
        t, m = np.array(half).T
        results['rss_slope_mb_per_min'] = float(np.polyfit(t, m, 1)[0] * 60.0)
    results['load_average'] = os.getloadavg()
    if report is not None:
        report(results)
    with open_bag(bag_dir) as bag:
        recorded = {t.name: t.message_count for t in bag.topics.values()}
        stamped = {name for name, t in bag.topics.items() if t.type in (
            'sensor_msgs/msg/JointState', 'sensor_msgs/msg/FluidPressure')}
        sequences, log_ns, stamp_ns = scan_bag(bag, stamped)
    results['sequence_gaps'] = sequence_gaps(sequences)
    results['recorded'] = recorded
    results['stamp_gaps'] = {t: _stamp_gaps(stamp_ns[t], rate_hz) for t in stamp_ns}
    if log_ns:
        lat = np.concatenate([(log_ns[t] - stamp_ns[t]) / 1e6 for t in log_ns])
        results['latency_ms'] = {q: float(np.percentile(lat, q)) for q in (50, 99, 100)}
    results['published_per_topic'] = published
    return results


def offline(n_messages: int = 300_000, n_topics: int = 12,
            compression: str = 'zstd') -> tuple[float, int]:
    """BagWriter throughput on pre-serialized JointStates; returns ``(messages/s, bytes on
    disk)``."""
    from rclpy.serialization import serialize_message
    payloads = [serialize_message(wire.joint_state(1_700_000_000_000_000_000 + k, ['bend'],
                                                   [0.001 * k])) for k in range(1000)]
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        with BagWriter(os.path.join(tmp, 'bag'), compression=compression) as writer:
            channels = [writer.add_topic(f'/bench/t{i}', 'sensor_msgs/msg/JointState')
                        for i in range(n_topics)]
            write = writer.write
            for k in range(n_messages):
                write(channels[k % n_topics], payloads[k % 1000], 1_700_000_000_000_000_000 + k)
        elapsed = time.perf_counter() - t
        size = sum(os.path.getsize(os.path.join(tmp, 'bag', f))
                   for f in os.listdir(os.path.join(tmp, 'bag')))
    return n_messages / elapsed, size


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam bench record``."""
    parser.add_argument('--duration-s', type=float, default=600.0,
                        help='live recording time measured, s (after a warm-up)')
    parser.add_argument('--rate-hz', type=float, default=SAMPLE_RATE_HZ,
                        help='synthetic publishing rate per topic, Hz')
    parser.add_argument('--graph', action='store_true',
                        help='run the simulated graph (one process per node, real time) beside '
                             'the recorder; then no synthetic publishers unless --synthetic')
    parser.add_argument('--publisher-depth', type=positive_int, default=10,
                        help='keep-last depth of the synthetic publishers (the graph: 10)')
    parser.add_argument('--synthetic', action='store_true',
                        help='publish the synthetic topics even with --graph')
    parser.add_argument('--offline-messages', type=int, default=300_000,
                        help='messages written in the offline throughput test (0 = skip)')
    parser.add_argument('--skip-live', action='store_true', help='offline test only')
    parser.add_argument('--out', default=None,
                        help='keep the bench bag in this directory (default: a temporary '
                        'directory, deleted at the end)')
    add_doc_option(parser, DOC_BLOCK)


def _graph_losses(res: Mapping) -> tuple[dict | None, dict]:
    """``(published - recorded, sequence gaps)`` per graph topic (the first None without the
    synthetic publishers' count)."""
    topics = graph_topics()
    dropped = None
    if res['published_per_topic'] is not None:
        dropped = {t: res['published_per_topic'] - n for t, n in res['recorded'].items()
                   if t in topics}
    return dropped, {t: n for t, n in res['sequence_gaps'].items() if t in topics}


def results_markdown(offline_results: Mapping[str, tuple[float, float, int]],
                     live_results: Mapping | None, command: str, load_before: float) -> str:
    """The results table of one run of the benchmark, in Markdown.

    Parameters
    ----------
    offline_results : mapping
        compression -> (messages/s, bytes per message on disk, messages written); may be
        empty.
    live_results : mapping, optional
        What `live` returned (None: no live run).
    command : str
        The command line that measured.
    load_before : float
        1-minute load average before the run.
    """
    rows = []
    for compression, (rate, per_msg, n) in offline_results.items():
        rows.append((f'offline write, {compression} ({n:,} JointStates on 12 topics)',
                     f'{rate:,.0f} msg/s (goal >= '
                     f'{GOAL_OFFLINE_MSG_S:,}), {per_msg:.1f} B/msg on disk'))
    res = live_results
    if res is not None:
        total = sum(res['recorded'].values())
        rows.append(('live: recorded', f"{len(res['recorded'])} topics, {total:,} messages "
                     f"({total / res['duration_s']:,.0f} msg/s over the measured "
                     f"{res['duration_s']:.0f} s, warm-up and tail included)"))
        rows.append(('recorder CPU', f"{res['cpu_percent_of_core']:.1f} % of one core"))
        rss = [m for _, m in res['rss_mb']]
        if rss:
            rows.append(('recorder resident memory',
                         f"{rss[0]:.1f} -> {rss[-1]:.1f} MB (max {max(rss):.1f}, second-half "
                         f"slope {res.get('rss_slope_mb_per_min', math.nan):+.2f} MB/min)"))
        if 'latency_ms' in res:
            lat = res['latency_ms']
            rows.append(('publish -> receive latency', f'p50 {lat[50]:.2f} ms, p99 '
                         f'{lat[99]:.2f} ms, max {lat[100]:.1f} ms'))
        dropped, seq = _graph_losses(res)
        if dropped is not None:
            rows.append(('published - recorded', f"{sum(dropped.values()):,} of "
                         f"{res['published_per_topic'] * len(dropped):,}"))
        rows.append(('published but not recorded (sequence gaps)', f'{sum(seq.values()):,}'))
    return measured_line(command, load_before) + '\n\n' + markdown_table(
        ('measurement', 'result'), rows)


def run(args: argparse.Namespace) -> int:
    """``dualpam bench record``: prints the results; returns the exit code (1: a goal or a
    message was missed; 130/143 when interrupted by SIGINT/SIGTERM)."""
    if args.offline_messages < 0:
        raise CommandError(f'--offline-messages must be >= 0, got {args.offline_messages}')
    if not args.skip_live and not (args.duration_s > 0 and args.rate_hz > 0):
        raise CommandError('--duration-s and --rate-hz must be > 0')
    check_block(args.doc, DOC_BLOCK)
    if args.out is not None and not args.skip_live:
        check_output_dir(args.out)
    return run_interruptible('dualpam bench record', lambda: _measure(args),
                             left='nothing measured')


def _measure(args: argparse.Namespace) -> int:
    """The work of `run` once the options are checked."""
    load_before = os.getloadavg()[0]
    ok = True
    offline_results = {}
    if args.offline_messages:
        for compression in _COMPRESSIONS:
            rate, size = offline(args.offline_messages, compression=compression)
            offline_results[compression] = (rate, size / args.offline_messages,
                                            args.offline_messages)
            print(f'offline write ({compression}): {rate:,.0f} msg/s, '
                  f'{size / args.offline_messages:.1f} B/msg on disk (goal >= '
                  f'{GOAL_OFFLINE_MSG_S:,} msg/s)')
            ok &= rate >= GOAL_OFFLINE_MSG_S
    res = None
    if not args.skip_live:
        res = _run_live(args)
        dropped, seq = _graph_losses(res)
        ok &= not any((dropped or {}).values()) and not any(seq.values())
    if args.doc:
        command = f'dualpam bench record --offline-messages {args.offline_messages}' + (
            ' --skip-live' if args.skip_live else f' --duration-s {args.duration_s:g}'
            + (' --graph' if args.graph else '') + (' --synthetic' if args.synthetic else ''))
        write_doc_block(args.doc, DOC_BLOCK, results_markdown(offline_results, res, command,
                                                           load_before))
    return 0 if ok else 1


def _run_live(args: argparse.Namespace) -> dict:
    """The live part of `run`: record, print, delete the bag unless ``--out``."""
    out = args.out or tempfile.mkdtemp(prefix='dualpam_bench_record_')
    os.makedirs(out, exist_ok=True)
    try:
        res = live(args.duration_s, out, synthetic=args.synthetic or not args.graph,
                   graph=args.graph, rate_hz=args.rate_hz, depth=args.publisher_depth,
                   report=_print_usage)
    finally:
        if not args.out:
            shutil.rmtree(out, ignore_errors=True)   # ~200 MB per 10 min; --out keeps it
    total = sum(res['recorded'].values())
    print(f'live: {len(res["recorded"])} topics, {total:,} messages recorded '
          f'({total / res["duration_s"]:,.0f} msg/s over the measured {res["duration_s"]:.0f} s, '
          'warm-up and tail included)')
    dropped, seq = _graph_losses(res)
    if dropped is not None:
        print(f'published per topic: {res["published_per_topic"]:,}; published - recorded per '
              f'topic: {dropped}')
    print(f'published but not recorded (publisher sequence gaps), total {sum(seq.values())}: '
          f'{seq}')
    if args.graph:
        print(f'samples missing from the graph itself (header stamp gaps): {res["stamp_gaps"]}')
    if 'latency_ms' in res:
        lat = res['latency_ms']
        print(f'publish-to-receive latency (log time - header stamp): p50 {lat[50]:.2f} ms, '
              f'p99 {lat[99]:.2f} ms, max {lat[100]:.1f} ms')
    if args.out:
        print(f'bag: {res["bag"]}')
    return res


def _print_usage(res: Mapping) -> None:
    print(f'recorder CPU: {res["cpu_percent_of_core"]:.1f} % of one core over '
          f'{res["duration_s"]:.0f} s', flush=True)
    rss = [m for _, m in res['rss_mb']]
    if rss:
        print(f'recorder RSS: start {rss[0]:.1f} MB, end {rss[-1]:.1f} MB, max {max(rss):.1f} MB,'
              f' second-half slope {res.get("rss_slope_mb_per_min", math.nan):+.2f} MB/min',
              flush=True)
    print('load average over 1/5/15 min at the end: '
          + ', '.join(f'{x:.2f}' for x in res['load_average']), flush=True)
