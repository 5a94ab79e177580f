"""Start the whole node graph on the simulated plant (without ROS launch), and stop it safely.

Seven nodes: plant, daq_driver, reference, and per PAM (namespaces pam_a, pam_b) a position
loop and a pressure loop.  By default each node runs in its own process (the real DDS path,
as `ros2 launch dualpam sim.launch.py` does); ``--processes one`` composes them all in this
process on one executor.  Both read the same parameters file (default: the package's
config/dualpam.yaml, the paper's values).  ``--lockstep`` runs on simulated time: the plant
publishes /clock and steps only when the loops have answered (deterministic for a seed);
otherwise the plant steps in real time.  ``--duration`` counts seconds of samples (simulated
time in lockstep); without it the graph runs until Ctrl-C.

Every way out vents first (doc/graph.md, "Starting and stopping the graph"): SIGINT and SIGTERM
are a stop request from the start of the command on; the driver is stopped before every other
node, and a dead node is reported at once and, with ``--respawn``, restarted in place.  The
exit code says how the run ended (`dualpam_bringup.graph.run_end`).
"""
import argparse
import collections
import importlib
import os
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Optional

from rclpy.parameter import Parameter

from dualpam_bringup.graph.child_processes import spawn, stop_processes
from dualpam_bringup.graph.cpu_pinning import add_pin_option, pin_cpus, pin_prefix
from dualpam_bringup.graph.fifo_priority import check_fifo_permitted, rt_priority
from dualpam_bringup.graph.link_vent import SimLinkVent
from dualpam_bringup.graph.run_end import (
    RunEnd,
    exit_description,
    fault,
    finished,
    stopped_by,
    with_exit_codes,
)
from dualpam_bringup.live_view import add_foxglove_option, check_foxglove, live_view
from dualpam_bringup.node_table import CRITICAL, GRAPH, NODES, graph_name
from dualpam_bringup.params_check import check_graph_parameters, given_values
from dualpam_control.core.compensator import Method
from dualpam_drivers.daq.driver_config import SPECS as DRIVER_SPECS
from dualpam_drivers.errors import EXIT_USAGE, CommandError
from dualpam_drivers.namespace_option import add_namespace_option
from dualpam_drivers.ros.graph_claim import claim
from dualpam_drivers.ros.runtime import run_nodes
from dualpam_drivers.ros.stop_signals import StopRequest, stop_request
from dualpam_drivers.sampling.graph_membership import draw_graph_id
from dualpam_drivers.topics import clock_remap, push_namespace
from dualpam_sim.physics.params_file import add_plant_params_option, load_plant_params
from dualpam_sim.tools.arguments import seed

if TYPE_CHECKING:
    from dualpam_sim.physics.plant import Plant

__all__ = ['DRIVER', 'POLL_S', 'STOP_GRACE_S', 'GraphOptions', 'ProcessGraph',
           'check_timeout', 'default_params_file', 'driver_vent_v', 'node_command',
           'node_factories', 'node_process',
           'options_from_args', 'plant_params_file', 'recorder_command',
           'add_processes_option', 'report_end', 'run_ending', 'run_graph', 'run_one_process',
           'run_processes']

#: The graph name of the DAQ driver: stopped first, vented for when it dies.
DRIVER = 'daq_driver'
#: Period at which the supervisor looks at its children, the clock and the stop request, s.
POLL_S = 0.05
#: How long each stage of a stop waits for its processes after SIGINT before SIGKILL, s.
STOP_GRACE_S = 5.0


def default_params_file() -> str:
    """config/dualpam.yaml of the source tree, else of the installed package's share: found
    through the ament index, or beside this Python's prefix (a venv used without sourcing)."""
    here = Path(__file__).resolve().parents[1] / 'config' / 'dualpam.yaml'
    if here.is_file():
        return str(here)
    from ament_index_python.packages import get_package_share_directory
    try:
        share = get_package_share_directory('dualpam')
    except (LookupError, OSError):      # not in the index, or no AMENT_PREFIX_PATH at all
        share = os.path.join(sys.prefix, 'share', 'dualpam')
    return os.path.join(share, 'config', 'dualpam.yaml')


@dataclass(frozen=True)
class GraphOptions:
    """What differs between runs of the graph.

    `overrides` apply to every node (a node ignores names it does not declare); the plant
    never uses sim time (it is the clock).  `duration_s` 0 runs until stopped.
    """

    params_files: tuple = ()
    lockstep: bool = False
    duration_s: float = 0.0
    seed: int = 0
    method: str = ''
    sample_rate_hz: float = 0.0
    executor: str = 'events'
    overrides: tuple = ()            # ((name, value), ...)
    rt_priority: int = 0             # SCHED_FIFO priority of the CRITICAL processes (0: none)
    pin_cpus: tuple = ()             # CPUs of the CRITICAL processes, the others elsewhere
                                     # ((): none)
    start_subscribers: int = 0       # the plant waits for this many analog-input subscribers
    start_delay_s: float = 0.0       # then this wall time before its first sample
    plant_params_file: str = ''      # the plant's constants (dualpam calibrate's YAML);
                                     # '': built-in
    namespace: str = '/'             # the graph's namespace: every node pushed into it
    graph_id: str = field(default_factory=draw_graph_id)   # the run's identity, given to
                                     # every node ('': the driver draws one, the others adopt)
    log_dir: str = ''                # the nodes' log files (ROS_LOG_DIR; '': ROS's default)
    console_logs: bool = True        # the nodes also log to the console

    def files(self) -> tuple:
        return self.params_files or (default_params_file(),)

    def node_namespace(self, ns: str) -> str:
        """The ROS namespace of a graph node of namespace `ns` ('/', '/pam_a') in this run."""
        return push_namespace(self.namespace, ns)

    def ros_remaps(self) -> list:
        """Remapping arguments every node of this run gets (its namespace's lockstep clock)."""
        return list(clock_remap(self.namespace)) if self.lockstep else []

    def log_args(self) -> list:
        """ROS arguments of every node's logging: none, or ``--disable-stdout-logs``."""
        return [] if self.console_logs else ['--disable-stdout-logs']

    def log_env(self) -> dict:
        """Environment that sends every node's log file to `log_dir` (rcl reads ROS_LOG_DIR)."""
        return {'ROS_LOG_DIR': self.log_dir} if self.log_dir else {}

    def node_overrides(self, exe: str) -> list:
        """``[(name, value)]`` given to node `exe` on top of the params files."""
        out = [('lockstep', self.lockstep)]
        if self.graph_id:
            out.append(('graph_id', self.graph_id))
        if self.lockstep and exe != 'plant':
            out.append(('use_sim_time', True))
        if exe == 'plant':
            out += [('seed', self.seed), ('duration_s', float(self.duration_s)),
                    ('start_subscribers', int(self.start_subscribers)),
                    ('start_delay_s', float(self.start_delay_s))]
            if self.plant_params_file:
                out.append(('plant_params_file', self.plant_params_file))
        if self.method and exe == 'position_loop':
            out.append(('method', self.method))
        if self.sample_rate_hz:
            out.append(('sample_rate_hz', float(self.sample_rate_hz)))
        out += list(self.overrides)
        return out


def _ros_value(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def node_factories(options: GraphOptions, plant: Optional['Plant'] = None,
                   graph: tuple = GRAPH) -> list:
    """``[factory(context) -> Node]`` for the whole graph in one process.

    `plant` (optional) is a ready `dualpam_sim.physics.plant.Plant` for the plant node (tests inject
    faults this way); `graph` the ``(executable, namespace)`` rows (default `GRAPH`).
    """
    factories = []
    for exe, ns in graph:
        module, class_name = NODES[exe]
        cls = getattr(importlib.import_module(module), class_name)
        cli = ['--ros-args', *options.ros_remaps()]
        for f in options.files():
            cli += ['--params-file', f]
        kwargs = {'plant': plant} if exe == 'plant' and plant is not None else {}
        overrides = [Parameter(n, value=v) for n, v in options.node_overrides(exe)]
        factories.append(lambda ctx, cls=cls, ns=options.node_namespace(ns), cli=cli,
                         ov=overrides, kw=kwargs: cls(context=ctx, namespace=ns, cli_args=cli,
                                                      parameter_overrides=ov, **kw))
    return factories


def node_process(exe: str) -> list:
    """argv that runs node executable `exe` in a process of its own with this Python, with
    SIGINT and SIGTERM caught from before its imports (`dualpam_drivers.ros.executable`)."""
    return [sys.executable, '-m', 'dualpam_drivers.ros.executable', NODES[exe][0]]


def _namespace_remap(namespace: str) -> list:
    """The ROS arguments that put a node into `namespace` (none for the root)."""
    return [] if namespace == '/' else ['-r', f'__ns:={namespace}']


def recorder_command(bag, namespace: str, log_args: tuple = ()) -> list:
    """argv of the recorder of the graph in `namespace` into directory `bag`: in the graph's
    namespace, recording that graph only (``graph_only``), with the ROS `log_args`."""
    return node_process('recorder') + ['--ros-args', '-p', f'output:={bag}',
                                       '-p', 'graph_only:=true', *_namespace_remap(namespace),
                                       *log_args]


def node_command(exe: str, ns: str, options: GraphOptions) -> list:
    """argv that runs node executable `exe` of the graph in its own process (this Python)."""
    cmd = pin_prefix(exe, options.pin_cpus)
    if options.rt_priority and exe in CRITICAL:
        cmd += ['chrt', '--fifo', str(options.rt_priority)]
    cmd += node_process(exe) + ['--ros-args', *options.ros_remaps(), *options.log_args(),
                                *_namespace_remap(options.node_namespace(ns))]
    for f in options.files():
        cmd += ['--params-file', f]
    for name, value in options.node_overrides(exe):
        cmd += ['-p', f'{name}:={_ros_value(value)}']
    return cmd


def driver_vent_v(options: GraphOptions) -> float:
    """The driver's ``vent_v`` [V] in the graph of `options` (its params files, then the
    overrides; else the parameter's default): what the supervisor writes for a dead driver."""
    given = given_values(options.files(), ((DRIVER, '/'),), options.node_overrides,
                         options.namespace)[DRIVER]
    return float(given.get('vent_v', next(s.default for s in DRIVER_SPECS
                                          if s.name == 'vent_v')))


class ProcessGraph:
    """The graph as one process per node; a context manager that stops them all on exit.

    Parameters
    ----------
    options : GraphOptions
    env : dict, optional
        Environment of the node processes (default: this one's).
    stdout, stderr, cwd
        As for `subprocess.Popen`, for every process.
    extra : dict, optional
        ``{name: argv}``: more processes started beside the graph (a recorder, say), stopped
        after it.
    respawn : bool
        `supervise` restarts a dead node in place (not the plant, which is the simulated rig
        and, in lockstep, the clock; not a node that refused its parameters, exit code 2).
    prog : str
        Prefix of the lines `supervise` and `stop` print to stderr.
    nodes : dict, optional
        ``{name: argv}`` of the graph's processes instead of `GRAPH`'s (the rig's bring-up);
        the driver's process must be named `DRIVER`.
    dead_driver : callable, optional
        ``dead_driver(returncode) -> line``: what to do for a driver that died without venting,
        and the line to print (default: vent on the simulated link).

    Every process runs in a process group of its own and gets SIGTERM should this process die
    (`child_processes.spawn`).  `stop` vents first: the driver, then the other nodes, then the
    extra processes; a driver that died without venting (any exit code but 0) is vented for on
    the simulated link (`link_vent.SimLinkVent`, whose publisher is made before the nodes start).
    """

    def __init__(self, options: GraphOptions, env: Optional[dict] = None, stdout=None,
                 stderr=None, cwd=None, extra: Optional[dict] = None, respawn: bool = False,
                 prog: str = 'dualpam sim', nodes: Optional[dict] = None,
                 dead_driver: Optional[Callable[[int], str]] = None):
        self.options = options
        self.respawn = respawn
        self.restarts = collections.Counter()
        self._prog = prog
        self._popen = {'env': {**(os.environ if env is None else env), **options.log_env()},
                       'stdout': stdout,
                       'stderr': stderr, 'cwd': cwd}
        self._nodes = dict(nodes) if nodes is not None else {
            graph_name(exe, ns): node_command(exe, ns, options) for exe, ns in GRAPH}
        self._extra = dict(extra or {})
        self._vent_v = driver_vent_v(options)
        self._vented_for = None          # the dead driver process the link was vented for
        self._link_vent = (SimLinkVent(options.namespace, options.graph_id)
                           if dead_driver is None else None)
        self._dead_driver = dead_driver or self._vent_sim_link
        self.procs = {name: spawn(argv, **self._popen)
                      for name, argv in {**self._nodes, **self._extra}.items()}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def wait_plant(self, timeout_s: Optional[float] = None) -> bool:
        """Wait until the plant process exits (its duration reached); True if it did."""
        try:
            self.procs['plant'].wait(timeout=timeout_s)
            return True
        except subprocess.TimeoutExpired:
            return False

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send `sig` to one node's process (for fault tests)."""
        self.procs[name].send_signal(sig)

    def _say(self, line: str) -> None:
        print(f'{self._prog}: {line}', file=sys.stderr, flush=True)

    def supervise(self, ending: Callable[[], Optional[RunEnd]] = lambda: None) -> RunEnd:
        """Watch the graph every `POLL_S` until its run ends; returns how (then call `stop`).

        The run ends when ``ending()`` returns a `RunEnd` (a stop signal, a timeout), when the
        plant has finished its ``duration_s`` (exit code 0), or when a process dies that is
        not restarted.  A dead process is reported at once (name and exit code or signal); a
        dead driver is vented for on the simulated link before anything else.
        """
        while True:
            end = ending()
            if end is not None:
                return end
            for name, proc in list(self.procs.items()):
                code = proc.poll()
                if code is None:
                    continue
                if name == 'plant' and code == 0 and self.options.duration_s > 0:
                    return finished()
                end = self._died(name, code)
                if end is not None:
                    return end
            time.sleep(POLL_S)

    def _died(self, name: str, code: int) -> Optional[RunEnd]:
        """Handle the death of process `name`: restart it (None) or end the run."""
        what = f'{name} {"exited" if code == 0 else "died"} ({exit_description(code)})'
        if name == DRIVER:
            self._vent_for_driver()
        if not self.respawn or name not in self._nodes:
            self._say(f'{what}; stopping the graph, the driver first')
        elif name == 'plant':
            self._say(f'{what}; the plant (the simulated rig) is not restarted: stopping '
                      'the graph, the driver first')
        elif code == EXIT_USAGE:
            self._say(f'{what}: it refused its parameters and would again; stopping the '
                      'graph, the driver first')
        else:
            self.procs[name] = spawn(self._nodes[name], **self._popen)
            self.restarts[name] += 1
            self._say(f'{what}; restarted it (restart {self.restarts[name]})')
            return None
        return fault(what)

    def _vent_for_driver(self) -> None:
        """Vent the simulated link for a driver that exited without venting (exit code != 0)."""
        proc = self.procs[DRIVER]
        if proc.returncode == 0 or proc is self._vented_for:
            return
        self._vented_for = proc
        self._say(self._dead_driver(proc.returncode))

    def _vent_sim_link(self, returncode: int) -> str:
        if self._link_vent.vent(self._vent_v):
            return (f'the driver could not vent: wrote the vent ({self._vent_v:g} V on both '
                    'valves) on the simulated link for it')
        return 'the driver could not vent, and no plant reads the simulated link'

    def stop(self, grace_s: float = STOP_GRACE_S) -> dict:
        """Stop everything, vent first; returns ``{name: exit code}``.

        SIGINT to the driver, which vents both PAMs on its way out, and wait for it; then
        SIGINT to the other nodes, then to the extra processes.  Each stage waits up to
        `grace_s` [s], then kills what is left (a killed driver is vented for).
        """
        driver = self.procs[DRIVER]
        if stop_processes([driver], grace_s):
            self._say(f'{DRIVER} did not exit within {grace_s:g} s of SIGINT: killed it')
        self._vent_for_driver()
        for stage in ([n for n in self._nodes if n != DRIVER], list(self._extra)):
            killed = stop_processes([self.procs[n] for n in stage], grace_s)
            for name in (n for n in stage if self.procs[n] in killed):
                self._say(f'{name} did not exit within {grace_s:g} s of SIGINT: killed it')
        if self._link_vent is not None:
            self._link_vent.close()
        return {name: p.returncode for name, p in self.procs.items()}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam sim``."""
    add_processes_option(parser, 'separate')
    parser.add_argument('--lockstep', action='store_true',
                        help='simulated time: the plant publishes /clock and steps only when '
                             'answered (deterministic, as fast as the graph answers)')
    parser.add_argument('--duration', type=float, default=0.0, metavar='S',
                        help='seconds of samples to run (simulated time in lockstep); 0 runs '
                             'until Ctrl-C')
    parser.add_argument('--seed', type=seed, default=0, help='plant seed')
    parser.add_argument('--method', choices=tuple(m.value for m in Method), default='',
                        help="compensation method; empty: the params file's (pid_af)")
    parser.add_argument('--start-subscribers', type=int, default=0, metavar='N',
                        help='hold the first sample until /plant/analog_inputs has N '
                             'subscriptions (the driver and, say, a recorder)')
    parser.add_argument('--start-delay', type=float, default=0.0, metavar='S',
                        help='then wait S more seconds of wall time before the first sample '
                             '(lets a recorder subscribe to every topic before the run begins)')
    parser.add_argument('--rate', type=float, default=0.0, metavar='HZ',
                        help="sample rate of every node, Hz; 0: the params file's (500)")
    parser.add_argument('--params-file', action='append', default=[], metavar='YAML',
                        help='ROS parameters file(s) (default: config/dualpam.yaml)')
    parser.add_argument('--executor', choices=('events', 'single'), default='events',
                        help='executor for --processes one')
    parser.add_argument('--rt-priority', type=rt_priority, default=0, metavar='N',
                        help='SCHED_FIFO priority N (1-99, needs the right to) for plant, '
                             'daq_driver and the pressure loops, or for the whole process with '
                             '--processes one; 0: normal scheduling')
    add_pin_option(parser)
    parser.add_argument('--respawn', action='store_true',
                        help='restart a dead node in place while the rest keeps running (not '
                             'the plant); without it a dead node stops the graph, the driver '
                             'first')
    parser.add_argument('--timeout', type=float, default=0.0, metavar='S',
                        help='wall-clock limit, s: stop the graph (the driver first) and exit '
                             '1 if the run has not ended by then; 0: none')
    add_namespace_option(parser)
    add_plant_params_option(parser)
    add_foxglove_option(parser)


def add_processes_option(parser: argparse.ArgumentParser, default: str) -> None:
    """``--processes one|separate``, the one choice of layout for ``dualpam sim`` and ``dualpam
    main``: all nodes in this process on one executor, or one process per node (the DDS path
    that ``ros2 launch`` takes)."""
    parser.add_argument('--processes', choices=('one', 'separate'), default=default,
                        help='one: all nodes in this process on one executor; separate: one '
                             'process per node (the real DDS path, as ros2 launch runs them)')


def plant_params_file(args: argparse.Namespace) -> str:
    """The absolute path of ``--plant-params`` ('' without it), checked before any node starts
    (a bad file is one line and exit 2 from the command, not a dead plant)."""
    if args.plant_params is None:
        return ''
    load_plant_params(args.plant_params)
    return str(args.plant_params.resolve())


def options_from_args(args: argparse.Namespace) -> GraphOptions:
    """The `GraphOptions` of parsed ``dualpam sim`` arguments."""
    return GraphOptions(params_files=tuple(args.params_file), lockstep=args.lockstep,
                        duration_s=args.duration, seed=args.seed, method=args.method,
                        sample_rate_hz=args.rate, executor=args.executor,
                        rt_priority=args.rt_priority, pin_cpus=pin_cpus(args.pin),
                        start_subscribers=args.start_subscribers, start_delay_s=args.start_delay,
                        plant_params_file=plant_params_file(args), namespace=args.namespace)


def _report(nodes, wall_s, prog):
    """Print the run's summary: samples, wall time, the driver's latency, faults per node."""
    plant, driver = nodes[0], nodes[1]
    s = driver.latency_summary()
    print(f'{prog}: {plant.k + 1} samples ({(plant.k + 1) * plant.period_ns * 1e-9:.1f}'
          f' s) in {wall_s:.1f} s wall time; driver: {s["answered"]} answered, '
          f'{100 * s["on_time_share"]:.1f} % within the period, latency p50 '
          f'{1e3 * s["latency_p50_s"]:.2f} ms, p99 {1e3 * s["latency_p99_s"]:.2f} ms')
    for node in nodes:
        if node.monitor.total_faults:
            print(f'  {node.get_fully_qualified_name()}: {dict(node.monitor.total_faults)}')


def run_ending(stop: StopRequest, needs: Mapping[str, subprocess.Popen],
               timeout_s: float) -> Callable[[], Optional[RunEnd]]:
    """``ending()``: how the run must end now (a stop signal, a needed process that died, the
    wall-clock limit `timeout_s` [s] from now, 0: none), or None to go on."""
    deadline = time.monotonic() + timeout_s if timeout_s > 0 else None

    def ending():
        if stop.signal is not None:
            return stopped_by(stop.signal)
        for name, proc in needs.items():
            code = proc.poll()
            if code is not None:
                return fault(f'the {name} died ({exit_description(code)})')
        if deadline is not None and time.monotonic() >= deadline:
            return fault(f'the run did not end within its limit of {timeout_s:g} s')
        return None
    return ending


def _one_line(exc: BaseException) -> str:
    """``Type: message (at file.py:line in function)`` of an exception."""
    where = traceback.extract_tb(exc.__traceback__)
    text = ' '.join(str(exc).split()) or '(no message)'
    if not where:
        return f'{type(exc).__name__}: {text}'
    frame = where[-1]
    return (f'{type(exc).__name__}: {text} (at {Path(frame.filename).name}:{frame.lineno} '
            f'in {frame.name})')


def _run_one_process(options: GraphOptions, ending: Callable[[], Optional[RunEnd]],
                     prog: str) -> RunEnd:
    if options.pin_cpus:             # before rclpy starts its threads: they inherit these
        os.sched_setaffinity(0, options.pin_cpus)
    if options.rt_priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(options.rt_priority))
    t0 = time.monotonic()
    done = []
    next_look = [t0]

    def should_stop():               # polled between callbacks: look every POLL_S
        now = time.monotonic()
        if now < next_look[0]:
            return False
        next_look[0] = now + POLL_S
        return ending() is not None

    def report(nodes):
        done.append(nodes[0].done)
        _report(nodes, time.monotonic() - t0, prog)
    os.environ.update(options.log_env())    # before rclpy.init: rcl reads it there
    try:
        code = run_nodes(node_factories(options), args=['--ros-args', *options.log_args()],
                         executor=options.executor,
                         report=report, prog=prog, should_stop=should_stop)
    except Exception as exc:         # a node raised; run_nodes closed every node: vented
        return fault(f'a node failed: {_one_line(exc)}')
    if code != 0:                    # refused parameters: run_nodes printed the line
        return RunEnd(code)
    if done and done[0]:
        return finished()
    return ending() or fault('the graph stopped before its end')


def _run_separate(options: GraphOptions, ending: Callable[[], Optional[RunEnd]],
                  respawn: bool, prog: str) -> RunEnd:
    with ProcessGraph(options, respawn=respawn, prog=prog) as graph:
        end = graph.supervise(ending)
        codes = graph.stop()
    return with_exit_codes(end, codes)


def check_timeout(timeout_s: float) -> None:
    """Refuse a wall-clock limit that is not 0 (none) or more seconds (`CommandError`)."""
    if not timeout_s >= 0:
        raise CommandError(f'--timeout must be 0 (none) or more seconds, got {timeout_s:g}')


def run_graph(options: GraphOptions, one_process: bool = False, respawn: bool = False,
              timeout_s: float = 0.0, needs: Optional[Mapping[str, subprocess.Popen]] = None,
              prog: str = 'dualpam sim') -> RunEnd:
    """Run the graph of `options` until it ends, vent first on every way out; returns how.

    Parameters
    ----------
    options : GraphOptions
    one_process : bool
        All nodes in this process on one executor, else one process per node.
    respawn : bool
        Restart a dead node in place (`ProcessGraph`; separate processes only).
    timeout_s : float
        Wall-clock limit, s (0: none); the run then ends as a fault.
    needs : mapping of str to subprocess.Popen, optional
        Processes the run is pointless without (the main job's recorder): the run ends, as a
        fault, as soon as one exits.  They are not stopped here.
    prog : str
        Prefix of the lines printed on the way.

    SIGINT, SIGTERM and SIGHUP are a stop request from here on
    (`stop_signals.stop_request`); the run then ends `stopped_by` that signal.  In one process
    the nodes close (the driver vents) before this returns, whatever ended the run, an
    exception in a node included; with separate processes `ProcessGraph.stop` stops the
    driver first.
    """
    check_timeout(timeout_s)
    if respawn and one_process:
        raise CommandError('--respawn restarts node processes: it needs --processes separate, '
                           'not --processes one')
    if options.rt_priority:
        check_fifo_permitted(options.rt_priority)
    ending = run_ending(stop_request(), needs or {}, timeout_s)
    if one_process:
        return _run_one_process(options, ending, prog)
    return _run_separate(options, ending, respawn, prog)


def report_end(prog: str, end: RunEnd) -> int:
    """Print how a run ended (nothing if it finished) to stderr; returns its exit code."""
    if end.line:
        kind = '' if end.code > 128 else 'error: '
        print(f'{prog}: {kind}{end.line}', file=sys.stderr, flush=True)
    return end.code


def run_one_process(options: GraphOptions) -> int:
    """Run the whole graph in this process on one executor until the plant's duration (or a
    signal); prints a summary and how it ended; returns the exit code (`run_end`)."""
    return report_end('dualpam sim', run_graph(options, one_process=True))


def run_processes(options: GraphOptions) -> int:
    """Run the graph as one process per node until the plant's duration (or a signal, or a
    dead node); prints how it ended; returns the exit code (`run_end`)."""
    return report_end('dualpam sim', run_graph(options))


def run(args: argparse.Namespace) -> int:
    """``dualpam sim``."""
    stop_request()                   # Ctrl-C from here on is a stop request, never a traceback
    check_foxglove(args.foxglove)
    options = options_from_args(args)
    check_graph_parameters(options)
    with claim(options.namespace), live_view(args.foxglove, options.namespace,
                                             options.log_args(), options.log_env()):
        end = run_graph(options, one_process=args.processes == 'one', respawn=args.respawn,
                        timeout_s=args.timeout)
    return report_end('dualpam sim', end)
