"""The ``recorder`` node: record the graph's topics to a rosbag2-compatible MCAP bag.

``ros2 run dualpam recorder --ros-args -p output:=runs/my_run`` records every topic (or a list,
or a regular expression) until SIGINT or SIGTERM, then closes a complete bag; with
``-p graph_only:=true`` only the dualpam graph of its own namespace (``-r __ns:=/arm1``).
``recorder --reindex BAG`` rebuilds the summary and ``metadata.yaml`` of a damaged bag, and
says so and changes nothing for an intact one (`dualpam_drivers.bags.reader.recover_bag`).

The node declares its read-only parameters (`dualpam_drivers.bags.record_options`) and runs
one loop: every ``drain_period_s`` the take-everything pass (`dualpam_drivers.ros.bag_recorder`,
which says why there are no subscription callbacks), every ``discovery_period_s`` the search
for new topics (`dualpam_drivers.bags.topic_selection`) and for the nodes whose parameters go
into the bag (`dualpam_drivers.bags.parameter_snapshot`); its parameter services are served by
a SingleThreadedExecutor spun for zero time ten times a second.
"""
import argparse
import dataclasses
import os
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from dualpam_drivers.bags.parameter_snapshot import snapshot_nodes
from dualpam_drivers.bags.reader import BagError, recover_bag
from dualpam_drivers.bags.record_options import RECORD_PARAMS, RecordOptions, default_bag_name
from dualpam_drivers.errors import EXIT_USAGE
from dualpam_drivers.ros.bag_recorder import Recorder
from dualpam_drivers.ros.parameter_snapshot import ParameterSnapshot
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import CycleMonitor, run_self_looping_node

__all__ = ['RecorderNode', 'main', 'record']

_SERVICE_PERIOD_S = 0.1


class RecorderNode(Node):
    """The ``recorder`` node: read-only parameters (``RECORD_PARAMS``) and the record loop."""

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__('recorder', context=context, **kwargs)
        try:
            self._params = ValidatedParameters(self, RECORD_PARAMS,
                                               RecordOptions.from_parameters, lambda o: None)
            options = self._params.config
            if not options.output:
                options = dataclasses.replace(options, output=default_bag_name())
            self.recorder = Recorder(self, options)
        except BaseException:
            self.destroy_node()
            raise
        self._snapshot = ParameterSnapshot(self, self.recorder.writer,
                                           snapshot_nodes(options, self.get_namespace()))
        self._monitor = CycleMonitor(self, self.get_namespace(), extra=self._diagnostics)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        self.get_logger().info(f'bag: {os.path.abspath(options.output)}')

    def _diagnostics(self) -> dict:
        return {'topics': self.recorder.topic_count,
                'messages': sum(self.recorder.taken.values()),
                'bag': os.path.abspath(self.recorder.options.output)}

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Record until the context shuts down, ``duration_s`` passes or ``should_stop()``."""
        options = self.recorder.options
        t0 = time.monotonic()
        next_discovery = next_service = t0
        while self.context.ok() and not should_stop():
            now = time.monotonic()
            if options.duration_s and now - t0 >= options.duration_s:
                break
            if now >= next_discovery:
                self.recorder.discover()
                self._snapshot.poll()
                next_discovery = now + options.discovery_period_s
            t_cycle = self._monitor.begin()
            self.recorder.drain()
            self._monitor.end(t_cycle)
            if now >= next_service:
                self._executor.spin_once(timeout_sec=0)
                next_service = now + _SERVICE_PERIOD_S
            time.sleep(max(0.0, options.drain_period_s - (time.monotonic() - now)))

    def close(self) -> None:
        """Close the bag, then the node."""
        try:
            self.recorder.close()
        finally:
            self._executor.remove_node(self)
            self._executor.shutdown(timeout_sec=0)
            self.destroy_node()


def record(options: RecordOptions, context: Context | None = None,
           should_stop: Callable[[], bool] = lambda: False, **node_options) -> str:
    """Record in this thread with a node of its own; returns the closed bag's path.

    Parameters
    ----------
    options : RecordOptions
        ``output`` is required here.
    context : rclpy.context.Context, optional
        An initialised context (the default one when omitted).
    should_stop : callable
        Polled every drain period; recording ends when it returns True (or after
        ``options.duration_s``, or when the context shuts down).
    node_options
        Further arguments of the node (``namespace``: the graph of ``graph_only``).
    """
    if not options.output:
        raise ValueError('record(): options.output (the bag directory) is required')
    overrides = [Parameter(name, value=value)
                 for name, value in options.parameter_values().items()]
    node = RecorderNode(context=context, parameter_overrides=overrides, **node_options)
    try:
        node.run(should_stop)
    finally:
        node.close()
    return options.output


def _reindex(path: str) -> int:
    try:
        done = recover_bag(path)
    except BagError as exc:
        print(f'recorder: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    if done.intact:
        print(f'{path}: intact ({done.messages} messages); left untouched')
    elif done.backup is None:
        print(f'{path}: MCAP file intact ({done.messages} messages); metadata.yaml rewritten')
    else:
        skipped = (f'; not kept: {", ".join(done.skipped_topics)} (type not writable)'
                   if done.skipped_topics else '')
        print(f'{path}: rebuilt with {done.messages} messages (damaged file kept as '
              f'{os.path.basename(done.backup)}){skipped}')
    return 0


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``ros2 run dualpam recorder``; `args` is a full argv (``args[0]`` the
    program name), ``sys.argv`` by default.  Exits with 0, or 2 with a one-line error."""
    raise SystemExit(_run(sys.argv if args is None else list(args)))


def _run(argv: list[str]) -> int:
    plain = rclpy.utilities.remove_ros_args(argv)[1:]
    parser = argparse.ArgumentParser(
        prog='recorder', description='Record topics to a rosbag2 MCAP bag. Options are ROS '
        'parameters: --ros-args -p output:=DIR -p topics:=/a,/b -p regex:=... '
        '(see doc/recording.md).')
    parser.add_argument('--reindex', metavar='BAG',
                        help='rebuild summary and metadata.yaml of a damaged bag, then exit')
    parsed = parser.parse_args(plain)
    if parsed.reindex:
        return _reindex(parsed.reindex)
    # SIGINT/SIGTERM end the loop; the bag is then closed
    return run_self_looping_node(
        lambda context: RecorderNode(context=context), argv, 'recorder',
        (ValueError, FileExistsError, rclpy.exceptions.ParameterException))

if __name__ == '__main__':
    main()
