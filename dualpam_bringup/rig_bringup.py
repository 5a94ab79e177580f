"""Start the node graph on the real rig (`dualpam rig`), and stop it vent-first.

The graph is the simulated one without the plant (`RIG_GRAPH`); the DAQ driver runs the Contec
backend (``backend: contec`` and the read-only ``rig.*`` parameters of ``--config``, default
config/rig.yaml, loaded after config/dualpam.yaml; doc/rig.md).  Processes:

- ``daq_driver``: the driver and both pressure loops composed on one executor
  (`rig_critical`), the 500 Hz critical path, with SCHED_FIFO at ``--rt-priority`` and
  ``mlockall`` where permitted (one warning line where not);
- ``reference``, ``pam_a/position_loop``, ``pam_b/position_loop``: one process each;
- ``recorder`` (unless ``--no-record``): the graph's topics to the bag ``--bag``.

``--namespace NAME`` pushes the whole graph into ``/NAME`` (a second actuator in the same
domain); a graph already running in the domain and namespace is refused before anything
starts (`graph_claim`).  Discovery stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST``) unless the user set a range; the first lines say which is in force.

The rig starts disarmed (valves at ``rig.safe_v``): arm it with
``ros2 service call /daq_driver/arm std_srvs/srv/Trigger``.  Supervision is the simulated
graph's (`bringup.ProcessGraph`): SIGINT and SIGTERM are a stop request from the start, a
dead process stops the run, and every stop goes the driver's process first (it vents, then
closes the boards), then the other nodes, then the recorder.  A driver that dies without
venting is vented for by its dead-man guardian.  ``--duration`` ends the run after that many
seconds (0: until Ctrl-C).  The exit code says how the run ended (`run_end`).

`rig_options` and `rig_node_factories` build the same graph in one process (tests compose it
with the rig emulator).
"""
import argparse
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

from dualpam_bringup import rig_critical
from dualpam_bringup.graph.fifo_priority import rt_priority
from dualpam_bringup.graph.run_end import RunEnd, finished, with_exit_codes
from dualpam_bringup.live_view import add_foxglove_option, check_foxglove, live_view
from dualpam_bringup.node_table import GRAPH, graph_name
from dualpam_bringup.params_check import check_graph_parameters
from dualpam_bringup.sim_bringup import (
    DRIVER,
    GraphOptions,
    ProcessGraph,
    check_timeout,
    default_params_file,
    node_command,
    node_factories,
    recorder_command,
    report_end,
    run_ending,
)
from dualpam_drivers.daq.contec.caio import Caio
from dualpam_drivers.daq.rig_config import load_rig_file
from dualpam_drivers.errors import EXIT_USAGE, CommandError
from dualpam_drivers.namespace_option import add_namespace_option
from dualpam_drivers.ros.dds_transport import localhost_unless_chosen
from dualpam_drivers.ros.graph_claim import claim, domain_id
from dualpam_drivers.ros.stop_signals import StopRequest, stop_request
from dualpam_drivers.topics import push_namespace

__all__ = ['PROG', 'RIG_GRAPH', 'add_arguments', 'critical_command', 'default_rig_file',
           'rig_node_factories', 'rig_options', 'rig_processes', 'run', 'run_rig']

PROG = 'dualpam rig'
#: The graph on the rig, in start order: the simulated graph without the plant.
RIG_GRAPH = tuple((exe, ns) for exe, ns in GRAPH if exe != 'plant')


def _dead_driver(returncode: int) -> str:
    """What the supervisor says for a driver process that exited without venting."""
    if returncode == EXIT_USAGE:
        return ('the driver refused its parameters or could not open the boards: it powered '
                'nothing')
    return ('the driver died without venting: its dead-man guardian writes rig.safe_v on the '
            'AO board')


def default_rig_file() -> str:
    """config/rig.yaml beside config/dualpam.yaml (source tree or installed share)."""
    return str(Path(default_params_file()).with_name('rig.yaml'))


def rig_options(rig_file: str = '', params_files: Sequence[str] = (),
                overrides: Sequence[tuple] = (), **options) -> GraphOptions:
    """`GraphOptions` of the rig graph: `params_files` (default config/dualpam.yaml), then
    `rig_file` (default config/rig.yaml), then `overrides` ``((name, value), ...)`` for every
    node; `options` are further `GraphOptions` fields (not ``lockstep``: the rig is real time).
    """
    files = tuple(params_files) or (default_params_file(),)
    return GraphOptions(params_files=files + (rig_file or default_rig_file(),),
                        overrides=tuple(overrides), **options)


def rig_node_factories(options: GraphOptions) -> list:
    """``[factory(context) -> Node]`` of `RIG_GRAPH` in one process (driver first)."""
    return node_factories(options, graph=RIG_GRAPH)


def critical_command(options: GraphOptions, rt_priority: int) -> list:
    """argv of the driver + pressure-loops process (`rig_critical`)."""
    cmd = [sys.executable, '-m', 'dualpam_drivers.ros.executable', rig_critical.MODULE,
           '--rt-priority', str(int(rt_priority))]
    # the driver's ROS arguments: they reach every node of the process (each ignores the
    # others' names); the namespace is the process's own option, pushed onto each node
    driver = node_command(DRIVER, '/', replace(options, namespace='/'))
    return cmd + ['--namespace', options.namespace] + driver[driver.index('--ros-args'):]


def rig_processes(options: GraphOptions, rt_priority: int) -> dict:
    """``{name: argv}`` of the rig graph's processes, the critical one named `DRIVER`."""
    procs = {DRIVER: critical_command(options, rt_priority)}
    for exe, ns in RIG_GRAPH:
        if exe not in (DRIVER, 'pressure_loop'):
            procs[graph_name(exe, ns)] = node_command(exe, ns, options)
    return procs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dualpam rig``."""
    parser.add_argument('--config', default=default_rig_file(), metavar='YAML',
                        help='the rig file: boards, wiring, calibration, trip limits')
    parser.add_argument('--params-file', action='append', default=[], metavar='YAML',
                        help='ROS parameters file(s) of the controller (default: '
                             'config/dualpam.yaml); the rig file is loaded after them')
    parser.add_argument('--bag', type=Path, default=None, metavar='DIR',
                        help='where the recorder writes the bag (default: '
                             'rig_<UTC date and time> in the current directory)')
    parser.add_argument('--no-record', action='store_true', help='run without the recorder')
    parser.add_argument('--duration', type=float, default=0.0, metavar='S',
                        help='stop after S seconds of wall time; 0: until Ctrl-C')
    parser.add_argument('--rt-priority', type=rt_priority, default=rig_critical.DEFAULT_RT_PRIORITY,
                        metavar='N',
                        help='SCHED_FIFO priority 1-99 of the driver + pressure-loops process, '
                             'with mlockall; 0: neither (doc/rig.md, "Real-time scheduling")')
    parser.add_argument('--timeout', type=float, default=0.0, metavar='S',
                        help='wall-clock limit, s: stop (the driver first) and exit 1 if the '
                             'run has not ended by then; 0: none')
    add_namespace_option(parser)
    add_foxglove_option(parser)


def _ending(stop: StopRequest, needs: Mapping, duration_s: float,
            timeout_s: float) -> Callable[[], Optional[RunEnd]]:
    """``ending()``: the sim graph's (`bringup.run_ending`: a stop signal, a needed process
    that died, the wall-clock limit), else the duration (finished), else None to go on."""
    t0 = time.monotonic()
    base = run_ending(stop, needs, timeout_s)

    def ending():
        end = base()
        if end is None and duration_s > 0 and time.monotonic() - t0 >= duration_s:
            return finished()
        return end
    return ending


def run_rig(options: GraphOptions, rt_priority: int = rig_critical.DEFAULT_RT_PRIORITY,
            bag: Optional[Path] = None, duration_s: float = 0.0,
            timeout_s: float = 0.0) -> RunEnd:
    """Run the rig graph of `options` until it ends, vent first on every way out; returns how.

    `bag` None runs without the recorder; `duration_s` 0 runs until a stop signal;
    `timeout_s` (0: none) ends the run as a fault.
    """
    stop = stop_request()
    check_timeout(timeout_s)
    if not duration_s >= 0:
        raise CommandError(f'--duration must be 0 (until Ctrl-C) or more seconds, got '
                           f'{duration_s:g}')
    extra = {}
    if bag is not None:
        if bag.exists():
            raise CommandError(f'{bag} exists already; choose another --bag')
        extra['recorder'] = recorder_command(bag, options.namespace)
    with ProcessGraph(options, extra=extra, prog=PROG, nodes=rig_processes(options, rt_priority),
                      dead_driver=_dead_driver) as graph:
        needs = {name: graph.procs[name] for name in extra}
        end = graph.supervise(_ending(stop, needs, duration_s, timeout_s))
        codes = graph.stop()
    return with_exit_codes(end, codes)


def run(args: argparse.Namespace) -> int:
    """``dualpam rig``: check the rig file, start the graph, supervise, stop vent-first."""
    discovery = localhost_unless_chosen()    # before any participant exists, children too
    check_foxglove(args.foxglove)
    rig_file = args.config
    cfg = load_rig_file(rig_file)        # one line and exit 2 before anything starts
    Caio(cfg.library)                    # the library loads (the boards open in the driver)
    options = rig_options(rig_file, args.params_file, namespace=args.namespace)
    check_graph_parameters(options, RIG_GRAPH, prog=PROG)
    bag = None
    if not args.no_record:
        stamp = datetime.now(timezone.utc).strftime('%Y%m%d_%H%M%S')
        bag = args.bag or Path(f'rig_{stamp}')
    with claim(options.namespace, 'the rig'):
        arm = push_namespace(options.namespace, '/daq_driver') + '/arm'
        print(f'{PROG}: {cfg.ai_device} (AI) and {cfg.ao_device} (AO) through {cfg.library}; '
              f'recording to {bag if bag is not None else "nothing (--no-record)"}; the rig '
              f'starts disarmed: ros2 service call {arm} std_srvs/srv/Trigger', flush=True)
        print(f'{PROG}: ROS_DOMAIN_ID {domain_id()}, namespace {options.namespace}, '
              f'{discovery}', flush=True)
        with live_view(args.foxglove, options.namespace):
            end = run_rig(options, args.rt_priority, bag, args.duration, args.timeout)
    return report_end(PROG, end)
