"""The main job: the node graph on the simulated plant runs the default experiment, recorded and
scored.

Checks every node's parameters first (`params_check`: a bad params file or value is one line
and exit code 2, with nothing written).  Starts the recorder (a node process of its own, so
that recording never slows the loop), then the whole graph on the simulated plant in lockstep
(simulated time, deterministic for a seed) with the params file's reference (default: the
paper's 20 deg, 8 s sinusoid about 30 deg, 7 periods), waits for the run to end, closes the
bag and scores it over the central 5 periods (paper Sec. IV).  Prints where the bag, the
table and the plots are.  ``--figure PNG`` also copies the tracking plot there: the README's
figure is made by ``./run main --figure doc/main_tracking.png``.

The console shows the job's own lines and the result.  Every node's log (the recorder's
included) goes to files in the run's ``log/`` directory (rcl's log files, ROS_LOG_DIR), and the
job ends by saying how many warnings and errors they hold; ``--verbose`` shows the nodes' logs
on the console as well, as ``ros2 run`` would.

Every way out vents first and leaves a closed bag that holds the vent: SIGINT and SIGTERM are a
stop request from the start on; the graph is stopped, the driver first, and only then the
recorder (which runs in a process group of its own, so a terminal's Ctrl-C does not close the
bag before the vent is in it).  A run that did not finish is not scored; the exit code says
how it ended (`dualpam_bringup.graph.run_end`).  A recorder that dies stops the run at once: it is
pointless without its bag.
"""
import os
import shutil
import subprocess
import sys
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Sequence

from dualpam_bringup.graph.child_processes import spawn, stop_processes
from dualpam_bringup.graph.run_end import EXIT_FAULT, RunEnd, exit_description, stopped_by
from dualpam_bringup.live_view import add_foxglove_option, check_foxglove, live_view
from dualpam_bringup.params_check import check_graph_parameters
from dualpam_bringup.sim_bringup import (
    GraphOptions,
    add_processes_option,
    check_timeout,
    default_params_file,
    plant_params_file,
    recorder_command,
    report_end,
    run_graph,
)
from dualpam_control.core.compensator import Method
from dualpam_control.core.reference_config import ReferenceConfig
from dualpam_control.evaluation.output_files import check_output_dir
from dualpam_control.tools import score
from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import run_interruptible
from dualpam_drivers.namespace_option import add_namespace_option
from dualpam_drivers.ros.graph_claim import claim
from dualpam_drivers.ros.stop_signals import StopRequest, stop_request
from dualpam_sim.physics.params_file import add_plant_params_option
from dualpam_sim.tools.arguments import seed

__all__ = ['PLANT_START_DELAY_S', 'RECORDER_CLOSE_S', 'RECORDER_START_S', 'START_SUBSCRIBERS',
           'check_figure', 'log_counts', 'main_job', 'reference_duration_s']

PROG = 'dualpam main'
#: Seconds the recorder process gets to start before the graph.
RECORDER_START_S = 1.0
#: The plant holds its first sample until the driver and the recorder subscribe to its analog
#: inputs, then this long, so the recorder's other subscriptions match too, s.
PLANT_START_DELAY_S = 2.0
#: Subscribers of the plant's analog inputs the run waits for: the driver and the recorder.
START_SUBSCRIBERS = 2
#: Longest wait for the recorder to close the bag after SIGINT before it is killed, s.
RECORDER_CLOSE_S = 30.0


def reference_duration_s(values: dict) -> float:
    """Seconds of the sinusoid reference that the reference node's checked `values` describe
    (repeats included)."""
    if values['kind'] != 'sinusoid':
        raise CommandError("the main job plays a sinusoid reference; use 'dualpam sim' with a "
                           'recorder for other references')
    return ReferenceConfig.from_values(values).generator.duration_s


def _recorder_started(recorder: subprocess.Popen, stop: StopRequest) -> RunEnd | None:
    """Give the recorder `RECORDER_START_S`; None if it is up, else how the run ends."""
    end = time.monotonic() + RECORDER_START_S
    while time.monotonic() < end:
        if stop.signal is not None:
            return stopped_by(stop.signal)
        if recorder.poll() is not None:
            raise CommandError('the recorder did not start '
                               f'({exit_description(recorder.returncode)})')
        time.sleep(0.05)
    return None


def _close_recorder(recorder: subprocess.Popen, bag: Path) -> None:
    """SIGINT the recorder (it closes a complete bag) once the graph has vented; kill it if it
    takes longer than `RECORDER_CLOSE_S`."""
    if stop_processes([recorder], RECORDER_CLOSE_S):
        print(f'{PROG}: error: the recorder did not close the bag within {RECORDER_CLOSE_S:g} s:'
              f' killed it (dualpam node recorder --reindex {bag} rebuilds the bag)',
              file=sys.stderr)


def log_counts(log_dir: Path) -> dict:
    """``{'WARN': n, 'ERROR': n, 'FATAL': n}``: lines of each severity in the rcl log files of
    `log_dir` (``[SEVERITY] [time] [node]: message``, rcutils' default format)."""
    counts = dict.fromkeys(('WARN', 'ERROR', 'FATAL'), 0)
    for path in sorted(log_dir.glob('*.log')):
        for line in path.read_text(encoding='utf-8', errors='replace').splitlines():
            severity = line[1:line.find(']')] if line.startswith('[') else ''
            if severity in counts:
                counts[severity] += 1
    return counts


def _say_logs(log_dir: Path) -> None:
    """One line: where the nodes' logs are and how many warnings and errors they hold."""
    counts = log_counts(log_dir)
    found = ', '.join(f'{n} {s.lower()}' for s, n in counts.items() if n) or 'no warnings'
    print(f'{PROG}: node logs in {log_dir} ({found})', file=sys.stderr, flush=True)


def check_figure(figure: str) -> Path | None:
    """`figure` as a path (None for ''), refused unless a ``.png`` in an existing directory."""
    if not figure:
        return None
    path = Path(figure)
    if path.suffix != '.png' or not path.parent.is_dir():
        raise CommandError(f'--figure must name a .png file in an existing directory, got '
                           f"'{figure}'")
    return path


def main_job(out: Path, method: str = Method.PID_AF.value, seed: int = 0,
             params_files: Sequence[str] = (), one_process: bool = True,
             timeout_s: float = 0.0, plant_params_file: str = '', namespace: str = '/',
             verbose: bool = False, figure: str = '',
             foxglove: tuple[str, int] | None = None) -> int:
    """Run, record and score one simulated closed-loop run; returns the exit code.

    Parameters
    ----------
    out : Path
        Output directory: the bag goes to ``out/bag``, the score to ``out/score``.
    method : str
        ``pid``, ``pid_ff`` or ``pid_af``.
    seed : int
        Plant seed.
    params_files : sequence of str
        Parameters files loaded after the package's config/dualpam.yaml.
    one_process : bool
        The whole graph in this process (else one process per node: the DDS path, slower than
        real time on 2 cores).
    timeout_s : float
        Wall-clock limit of the graph's run, s (0: none).
    plant_params_file : str
        The plant's constants (a ``dualpam calibrate`` YAML, absolute path); '': built-in.
    namespace : str
        The graph's namespace (absolute; '/' is the root): the run is refused if a graph runs
        there already, and the bag holds this graph's topics only.
    verbose : bool
        The nodes log to the console too (they always log to ``out/log``).
    figure : str
        A ``.png`` path that also gets the tracking plot ('': none).
    foxglove : (str, int), optional
        Host and port of the Foxglove live view (`dualpam_bringup.live_view`; None: none).

    Returns 0 when the run finished and was scored; 130 or 143 when SIGINT or SIGTERM stopped
    it, 1 when a fault did (a node or the recorder died, the time limit): the bag then holds
    the run up to the stop, vent included, and is not scored.  A signal during the scoring
    (nothing is powered then) also gives 130 or 143, with the complete bag left unscored.
    """
    stop = stop_request()            # Ctrl-C from here on is a stop request, never a traceback
    check_timeout(timeout_s)
    check_foxglove(foxglove)
    figure_path = check_figure(figure)
    out = check_output_dir(out)
    bag, score_dir = out / 'bag', out / 'score'
    if bag.exists():
        raise CommandError(f'{bag} exists already; choose another --out')
    options = GraphOptions(params_files=(default_params_file(), *params_files), lockstep=True,
                           seed=seed, method=method, start_subscribers=START_SUBSCRIBERS,
                           start_delay_s=PLANT_START_DELAY_S,
                           plant_params_file=plant_params_file, namespace=namespace,
                           log_dir=str(out / 'log'), console_logs=verbose)
    duration_s = reference_duration_s(check_graph_parameters(options, prog=PROG)['reference'])
    options = replace(options, duration_s=duration_s)
    with claim(namespace), live_view(foxglove, namespace, options.log_args(),
                                     options.log_env()):
        out.mkdir(parents=True, exist_ok=True)
        recorder = spawn(recorder_command(bag, namespace, options.log_args()),
                         env={**os.environ, **options.log_env()})
        try:
            end = _recorder_started(recorder, stop)
            if end is None:
                print(f'{PROG}: {method}, {duration_s:g} s of simulated time in lockstep, '
                      f'recording to {bag}', flush=True)
                end = run_graph(options, one_process=one_process, timeout_s=timeout_s,
                                needs={'recorder': recorder}, prog=PROG)
            recorder_died = recorder.poll() is not None
        finally:
            _close_recorder(recorder, bag)
    _say_logs(out / 'log')
    if not end.finished:
        report_end(PROG, end)
        if recorder_died:
            print(f'{PROG}: the run is pointless without its bag; the graph was stopped '
                  f'(dualpam node recorder --reindex {bag} rebuilds what was recorded)',
                  file=sys.stderr)
        elif bag.exists():
            print(f'{PROG}: {bag} holds the run up to the stop, not scored', file=sys.stderr)
        return end.code
    if recorder.returncode != 0:
        print(f'{PROG}: error: the recorder exited with {exit_description(recorder.returncode)}'
              f'; the bag {bag} may be incomplete, not scored', file=sys.stderr)
        return EXIT_FAULT

    def scoring() -> int:            # nothing is powered now: a signal interrupts at once
        print(score.score_to_files([str(bag)], score_dir, options=score.ScoreOptions.in_namespace(
            namespace)).metrics_line())
        print(f'{PROG}: bag {bag}; table and plots in {score_dir}')
        if figure_path is not None:
            shutil.copyfile(score_dir / 'score_tracking.png', figure_path)
            print(f'{PROG}: tracking plot copied to {figure_path}')
        return 0
    return run_interruptible(PROG, scoring, left=f'not scored; the bag {bag} is complete')


def add_arguments(parser) -> None:
    """Options of ``dualpam main``."""
    parser.add_argument('--out', default='', metavar='DIR',
                        help="output directory (default: out/run-<UTC time>); the bag goes in "
                             "DIR/bag, the score in DIR/score")
    parser.add_argument('--method', choices=tuple(m.value for m in Method),
                        default=Method.PID_AF.value, help='compensation method')
    parser.add_argument('--seed', type=seed, default=0, help='plant seed')
    parser.add_argument('--params-file', action='append', default=[], metavar='YAML',
                        help="ROS parameters file(s) loaded after the package's "
                             "config/dualpam.yaml (the paper's values and reference), "
                             'overriding what they name')
    add_processes_option(parser, 'one')
    parser.add_argument('--timeout', type=float, default=0.0, metavar='S',
                        help='wall-clock limit of the run, s: stop the graph (the driver first) '
                             'and exit 1 if it has not ended by then; 0: none')
    parser.add_argument('--figure', default='', metavar='PNG',
                        help='also copy the tracking plot to PNG (the README figure: '
                             'doc/main_tracking.png)')
    parser.add_argument('--verbose', action='store_true',
                        help="show the nodes' logs on the console too (they always go to "
                             'DIR/log)')
    add_namespace_option(parser)
    add_plant_params_option(parser)
    add_foxglove_option(parser)


def run(args) -> int:
    """``dualpam main``."""
    out = Path(args.out or os.path.join(
        'out', datetime.now(timezone.utc).strftime('run-%Y%m%d-%H%M%S')))
    return main_job(out, args.method, args.seed, args.params_file, args.processes == 'one',
                    args.timeout, plant_params_file(args), args.namespace, args.verbose,
                    args.figure, args.foxglove)
