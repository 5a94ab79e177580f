"""``dualpam bench rig``: the hardware path at 500 Hz on the fake board and the rig emulator.

Builds the fake libcaio, starts the rig emulator (the twin on the fake board's free-running
500 Hz clock, in this process) and the rig graph as ``dualpam rig`` does
(`rig_bringup.rig_processes`: driver + pressure loops in one process, SCHED_FIFO at
``--rt-priority`` where permitted; position loops and reference in their own; no recorder),
arms it through ``/daq_driver/arm``, lets it settle for ``--warmup`` seconds and measures
``--duration`` seconds (default 60):

- from the fake library's own record (`fake_board.AnswerStats`, CLOCK_MONOTONIC in the
  library, not polled): the share of samples whose valve command was written on the AO board
  before the next sample (goal 99.9 %), and the latch -> AO write latency p50/p99 (50 us
  bins);
- from the driver's ``/diagnostics``: its stamp-matched share of samples answered within the
  period and latency p50/p99 (sample in -> the later valve command in), and the rig's arming
  state and trips;
- then SIGKILLs the driver's process and times how long its dead-man guardian takes to put
  the safe volts on the AO board (both times CLOCK_MONOTONIC).

A benchmark, not a test: on a shared 2-core machine the numbers depend on the load (the load
average is printed).  ``--doc PAGE`` writes the table into the block ``bench-rig``.
"""
import argparse
import math
import os
import subprocess
import tempfile
import time
from pathlib import Path

import yaml
from std_srvs.srv import Trigger

from dualpam_bringup import rig_critical
from dualpam_bringup.bench.graph import DiagnosticsProbe
from dualpam_bringup.bench.tables import markdown_table, measured_line
from dualpam_bringup.graph.fifo_priority import rt_priority
from dualpam_bringup.rig_bringup import default_rig_file, rig_options, rig_processes
from dualpam_bringup.sim_bringup import DRIVER, ProcessGraph
from dualpam_drivers.daq.rig_config import load_rig_file
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_drivers.namespace_option import add_namespace_option
from dualpam_drivers.ros.graph_claim import claim
from dualpam_sim.rig_emulator.emulator import RigEmulator
from dualpam_sim.rig_emulator.fake_board import FakeBoard, build_fake_caio
from dualpam_sim.tools.doc_blocks import add_doc_option, check_block, write_doc_block

__all__ = ['DOC_BLOCK', 'GOAL_SHARE', 'add_arguments', 'measure', 'results_markdown', 'run']

PROG = 'dualpam bench rig'
#: The generated block of a doc page that ``--doc`` rewrites.
DOC_BLOCK = 'bench-rig'
#: Share of samples whose valve command must be on the AO board before the next sample.
GOAL_SHARE = 0.999
#: Longest wait for the guardian's vent after the SIGKILL, s (a bound, not a goal).
_VENT_WAIT_S = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam bench rig``."""
    parser.add_argument('--duration', type=float, default=60.0, metavar='S',
                        help='seconds measured, after the warm-up')
    parser.add_argument('--warmup', type=float, default=3.0, metavar='S',
                        help='seconds after arming left out of the statistics')
    parser.add_argument('--rt-priority', type=rt_priority, default=rig_critical.DEFAULT_RT_PRIORITY,
                        metavar='N', help='SCHED_FIFO priority of the driver + pressure-loops '
                                          'process (0: normal scheduling)')
    add_doc_option(parser, DOC_BLOCK)
    add_namespace_option(parser)


def _rig_file(board: FakeBoard, path: Path) -> Path:
    """config/rig.yaml with the fake board's library and the angle on an AI channel."""
    doc = yaml.safe_load(Path(default_rig_file()).read_text(encoding='utf-8'))
    doc['/**/daq_driver']['ros__parameters']['rig'].update(
        library=str(board.library), angle_source='ai', angle_cal_raw_2=4.5, guardian=True)
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    return path


def _arm(probe: DiagnosticsProbe, timeout_s: float = 60.0) -> None:
    client = probe.node.create_client(Trigger, probe.name('/daq_driver/arm'))
    end = time.monotonic() + timeout_s
    message = 'no answer'
    while time.monotonic() < end:
        if client.wait_for_service(timeout_sec=1.0):
            future = client.call_async(Trigger.Request())
            probe.spin_for(10.0, until=future.done)
            if future.done() and future.result().success:
                return
            if future.done():
                message = future.result().message
        time.sleep(0.2)
    raise CommandError(f'the rig did not arm within {timeout_s:g} s ({message})')


def _driver_values(probe: DiagnosticsProbe, after: float) -> dict:
    """The driver's newest diagnostics values, from a report later than `after` (monotonic)."""
    driver = probe.name('/daq_driver')
    probe.spin_for(3.0, until=lambda: probe.latest.get(driver, (0.0,))[0] > after)
    return probe.latest.get(driver, (math.nan, {}))[1]


def _guardian_vent_s(board: FakeBoard, cfg, graph: ProcessGraph) -> float:
    """SIGKILL the driver's process; seconds until the safe volts are on the AO board."""
    dev = board.dev(cfg.ao_device)
    pid = graph.procs[DRIVER].pid
    safe = [float(v) for v in cfg.safe_board_volts]
    t_kill = time.monotonic_ns()
    graph.kill(DRIVER)
    end = time.monotonic() + _VENT_WAIT_S
    while time.monotonic() < end:
        written = [dev.ao_volts[ch] for ch in cfg.ao_channels]
        if dev.ao_write_pid != pid and dev.ao_write_ns > t_kill and written == safe:
            return (dev.ao_write_ns - t_kill) * 1e-9
        time.sleep(1e-4)
    return math.nan


def measure(duration_s: float, warmup_s: float, rt_priority: int, namespace: str = '/') -> dict:
    """One benchmark run (module docstring) of the rig graph in `namespace`; a result dict."""
    with tempfile.TemporaryDirectory(prefix='dualpam-bench-rig-') as tmp:
        board = FakeBoard(build_fake_caio(tmp), Path(tmp) / 'board')
        rig_file = _rig_file(board, Path(tmp) / 'rig.yaml')
        cfg = load_rig_file(rig_file)
        rate = 500.0
        options = rig_options(str(rig_file), overrides=(
            ('statistics_skip_samples', int(warmup_s * rate)),), namespace=namespace)
        emulator = RigEmulator(board, cfg)
        probe = DiagnosticsProbe(namespace)
        result = {'duration_s': duration_s, 'rt_priority': rt_priority}
        try:
            emulator.start()
            with ProcessGraph(options, env=dict(os.environ, **board.env),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, prog=PROG,
                              nodes=rig_processes(options, rt_priority),
                              dead_driver=lambda _: 'the driver was killed: its guardian vents'
                              ) as graph:
                _arm(probe)
                t_armed = time.monotonic()
                probe.spin_for(warmup_s)
                before, unseen = board.answers(cfg.ai_device), emulator.unseen
                t0 = time.monotonic()
                probe.spin_for(duration_s,
                               until=lambda: graph.procs[DRIVER].poll() is not None)
                result['wall_s'] = time.monotonic() - t0
                answers = board.answers(cfg.ai_device) - before
                result['board'] = {
                    'latches': answers.latches, 'unseen': emulator.unseen - unseen,
                    'on_time_share': answers.share_within(int(round(1e9 / rate))),
                    'latency_p50_ms': answers.percentile_ms(50),
                    'latency_p99_ms': answers.percentile_ms(99)}
                result['driver'] = _driver_values(probe, time.monotonic())
                result['fifo'] = _policy(graph.procs[DRIVER].pid)
                result['armed_s'] = t0 - t_armed
                result['vent_s'] = _guardian_vent_s(board, cfg, graph)
                graph.stop()
        finally:
            emulator.stop()
            probe.close()
            board.close()
    return result


def _policy(pid: int) -> bool:
    """Whether process `pid` runs under SCHED_FIFO."""
    try:
        return os.sched_getscheduler(pid) == os.SCHED_FIFO
    except OSError:
        return False


def _pct(x: float) -> str:
    return f'{100 * x:.2f} %' if math.isfinite(x) else 'n/a'


def _ms(x: float) -> str:
    return f'{x:.2f} ms' if math.isfinite(x) else 'n/a'


def results_markdown(r: dict, command: str, load_before: float) -> str:
    """The results as a Markdown table and a sentence on how they were measured."""
    b, d = r['board'], r['driver']
    trips = {k[len('rig.trips.'):]: int(v) for k, v in d.items()
             if k.startswith('rig.trips.') and v}
    rows = [
        ('valve command on the AO board before the next sample (board)',
         _pct(b['on_time_share']), f'>= {100 * GOAL_SHARE:.1f} %'),
        ('latch -> AO write latency p50 / p99 (board, 50 us bins)',
         f"{_ms(b['latency_p50_ms'])} / {_ms(b['latency_p99_ms'])}", ''),
        ('answered within the period (driver, matched by stamp)',
         _pct(float(d.get('on_time_share', math.nan))), ''),
        ('sample -> later command latency p50 / p99 (driver)',
         f"{_ms(float(d.get('latency_p50_ms', math.nan)))} / "
         f"{_ms(float(d.get('latency_p99_ms', math.nan)))}", ''),
        ('guardian: SIGKILL of the driver -> safe volts on the AO board',
         _ms(1e3 * r['vent_s']), ''),
        ('samples / latches the emulator stepped late for (one step for several)',
         f"{b['latches']} / {b['unseen']}", ''),
        ('arming state at the end; trips since the start (armed or not)',
         f"{d.get('rig.arming', '?')}; "
         + (', '.join(f'{k} {n}' for k, n in trips.items()) or 'none'), 'armed; none'),
    ]
    fifo = (f"SCHED_FIFO {r['rt_priority']}" if r['fifo']
            else 'normal scheduling (SCHED_FIFO not asked for or not permitted)')
    return (markdown_table(('quantity', 'measured', 'goal'), rows) + '\n\n'
            + f"{r['duration_s']:g} s at 500 Hz; driver + pressure loops: {fifo}.  "
            + measured_line(command, load_before))


def run(args: argparse.Namespace) -> int:
    """``dualpam bench rig``: measure and print; returns the exit code (130/143 when
    interrupted by SIGINT/SIGTERM)."""
    for name in ('duration', 'warmup'):
        if not getattr(args, name) > 0:
            raise CommandError(f'--{name} must be > 0, got {getattr(args, name)}')
    check_block(args.doc, DOC_BLOCK)
    with claim(args.namespace, 'a benchmark'):
        return run_interruptible(PROG, lambda: _measure_and_print(args), left='nothing measured')


def _measure_and_print(args: argparse.Namespace) -> int:
    """The work of `run` once the options are checked."""
    load_before = os.getloadavg()[0]
    print(f'# {PROG}: {args.duration:g} s at 500 Hz on the fake board and the rig emulator '
          f'(load average before: {load_before:.2f} on {os.cpu_count()} cores)', flush=True)
    result = measure(args.duration, args.warmup, args.rt_priority, args.namespace)
    command = f'{PROG} --duration {args.duration:g} --rt-priority {args.rt_priority}'
    body = results_markdown(result, command, load_before)
    print(body)
    write_doc_block(args.doc, DOC_BLOCK, body)
    return 0
