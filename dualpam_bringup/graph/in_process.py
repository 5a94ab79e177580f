"""Run the node graph in this process and collect the run as a `RunRecord` (for tests, scoring).

`run_in_process` composes the seven nodes of `bringup.GRAPH` (plus any extra nodes) on one
executor in a fresh rclpy context, runs until the plant has produced its `duration_s`, and
returns a `dualpam_control.evaluation.run_record.RunRecord` built by `GraphRecorder`, an
independent subscriber of the graph's topics that lines every signal up by the stamp of the
sample it answers (t = stamp, s).  In lockstep the run is deterministic for a seed.  However
the run ends (its duration, the timeout, an exception in a node or in `on_progress`), the
nodes close first, so the driver vents both PAMs, and the vent is delivered before the nodes
are destroyed.
"""
import math
import time
from typing import Callable, Optional, Sequence

import numpy as np
import rclpy
from rclpy.executors import Executor
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, JointState

from dualpam_bringup.sim_bringup import GraphOptions, node_factories
from dualpam_control.evaluation.reference_info import recorded_reference
from dualpam_control.evaluation.run_record import RunRecord
from dualpam_drivers import rig, units
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.topics import in_graph

__all__ = ['CLOSE_SPINS', 'GraphRecorder', 'run_in_process']

#: Executor spins (5 ms each at most) that deliver what the nodes published while closing.
CLOSE_SPINS = 20


class GraphRecorder(Node):
    """Subscribes (reliable, deep queue) to every sampled topic of the graph in `graph_ns` and
    keeps values by stamp; with `graph_id`, only the messages of that graph (a foreign one is
    counted in `foreign`)."""

    def __init__(self, graph_ns: str = '/', graph_id: str = '', p_atm_pa: float = rig.P_ATM_PA,
                 **kwargs):
        super().__init__('graph_recorder', **kwargs)
        self._p_atm = p_atm_pa
        self._ns, self._graph_id = graph_ns, graph_id
        self.rows = {}
        self.foreign = 0
        qos = rclpy.qos.QoSProfile(depth=1000, reliability=rclpy.qos.ReliabilityPolicy.RELIABLE)
        self._sub(JointState, wire.JOINT_STATES, 'theta', qos,
                  lambda m: units.rad_to_deg(wire.first_position(m)))
        self._sub(JointState, wire.REFERENCE, 'theta_d', qos,
                  lambda m: units.rad_to_deg(wire.first_position(m)))
        self._sub(JointState, wire.ANALOG_OUTPUTS, 'ao', qos, lambda m: tuple(m.position))
        for i, side in enumerate(wire.SIDES):
            self._sub(FluidPressure, wire.side_topic(side, wire.PRESSURE), f'p{i}', qos,
                      self._kpa)
            self._sub(FluidPressure, wire.side_topic(side, wire.PRESSURE_REFERENCE),
                      f'pref{i}', qos, self._kpa)
            self._sub(JointState, wire.side_topic(side, wire.VALVE_COMMAND), f'v{i}', qos,
                      wire.first_position)
        self._sub(JointState, wire.side_topic('a', wire.GAIN), 'kp', qos,
                  lambda m: tuple(m.position))

    def _kpa(self, msg):
        return units.pa_abs_to_kpa_gauge(msg.fluid_pressure, self._p_atm)

    def _sub(self, msg_type, topic, key, qos, convert):
        def cb(msg):
            if self._graph_id and msg.header.frame_id != self._graph_id:
                self.foreign += 1
                return
            self.rows.setdefault(wire.stamp_ns(msg.header), {})[key] = convert(msg)
        self.create_subscription(msg_type, in_graph(self._ns, topic), cb, qos)

    def record(self, **metadata) -> RunRecord:
        """The samples with an angle, sorted by stamp, as a `RunRecord` (NaN where a signal
        was missing for a sample); `metadata` are further `RunRecord` fields."""
        stamps = np.array(sorted(s for s, r in self.rows.items() if 'theta' in r),
                          dtype=np.int64)
        rows = [self.rows[s] for s in stamps]

        def col(key, width=None):
            if width is None:
                return np.array([r.get(key, math.nan) for r in rows], dtype=float)
            return np.array([r.get(key, (math.nan,) * width) for r in rows],
                            dtype=float).reshape(len(rows), width)
        kp = col('kp', 2)
        return RunRecord(
            stamp_ns=stamps, t_s=units.ns_to_s(stamps), theta_d_deg=col('theta_d'),
            theta_deg=col('theta'), p_kpa=np.stack([col('p0'), col('p1')], axis=-1),
            p_ref_kpa=np.stack([col('pref0'), col('pref1')], axis=-1),
            valve_v=np.stack([col('v0'), col('v1')], axis=-1), ao_v=col('ao', 2),
            kp_kpa_per_deg=kp[:, 0] / units.kp_kpa_per_deg_to_pa_per_rad(1.0),
            kp_amplification=kp[:, 1], **metadata)


def _parameters(node: Node) -> dict:
    """A node's parameters by name, as plain values."""
    return {name: p.value for name, p in node.get_parameters_by_prefix('').items()}


def run_in_process(options: GraphOptions, extra_nodes: Sequence[Callable] = (),
                   on_progress: Optional[Callable] = None, timeout_s: float = 300.0,
                   executor: str = 'events',
                   plant: Optional[object] = None) -> tuple[RunRecord, dict]:
    """Run the graph of `options` (a `bringup.GraphOptions` with ``duration_s`` > 0) here.

    Parameters
    ----------
    options : GraphOptions
    extra_nodes : sequence of callables
        ``factory(context) -> Node`` added to the same executor (clients, probes).
    on_progress : callable, optional
        ``on_progress(nodes, extra)`` after every dispatched callback; `nodes` are the graph's
        nodes in `bringup.GRAPH` order (``nodes[0]`` the plant), `extra` the extra nodes.
    timeout_s : float
        Wall-clock limit, s (raises TimeoutError, after the driver vented).
    executor : str
        ``events`` or ``single`` (`ros_runtime.EXECUTORS`).
    plant : dualpam_sim.physics.plant.Plant, optional
        A ready plant for the plant node (default: built from its parameters).

    Returns
    -------
    (RunRecord, dict)
        The run, with the reference, method, K_P(0) and seed the graph started with, and
        ``{'wall_s', 'faults': {node: {kind: count}}, 'driver': summary}``.
    """
    if not options.duration_s > 0:
        raise ValueError('run_in_process needs options.duration_s > 0')
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes, extra, recorder, ex = [], [], None, None
    try:
        recorder = GraphRecorder(options.namespace, options.graph_id, context=context)
        nodes = [f(context) for f in node_factories(options, plant)]
        by_name = {n.get_fully_qualified_name(): n for n in nodes}
        loop = _parameters(by_name[options.node_namespace('/pam_a') + '/position_loop'])
        metadata = dict(
            reference=recorded_reference(_parameters(
                by_name[options.node_namespace('/').rstrip('/') + '/reference'])),
            method=loop['method'], kp0_kpa_per_deg=loop['kp0_kpa_per_deg'], seed=options.seed,
            source='node graph in one process' + (' (lockstep)' if options.lockstep else ''),
            time_origin='stamp 0')
        extra = [f(context) for f in extra_nodes]
        ex = make_executor(executor, context)
        for n in [recorder] + nodes + extra:
            ex.add_node(n)
        plant = nodes[0]
        t0 = time.monotonic()
        while not plant.done:
            if time.monotonic() - t0 > timeout_s:
                raise TimeoutError(f'graph run did not finish within {timeout_s} s '
                                   f'(plant at sample {plant.k})')
            ex.spin_once(timeout_sec=0.05)
            if on_progress is not None:
                on_progress(nodes, extra)
        wall = time.monotonic() - t0
        for _ in range(CLOSE_SPINS):     # deliver what is still in flight
            ex.spin_once(timeout_sec=0.005)
        info = {'wall_s': wall,
                'faults': {n.get_fully_qualified_name(): dict(n.monitor.total_faults)
                           for n in nodes},
                'driver': nodes[1].latency_summary()}
        return recorder.record(**metadata), info
    finally:
        _close(nodes, ex, [recorder] + nodes + extra if recorder is not None else nodes + extra)
        rclpy.try_shutdown(context=context)


def _close(nodes: list, ex: Optional[Executor], every: list) -> None:
    """Close the graph's nodes (the driver vents both PAMs), deliver what that published to the
    nodes still here (the plant, the recorder, probes), shut the executor down (it lets go of
    the nodes' entities while they exist), then destroy every node (`teardown.destroy_nodes`:
    they are all of the context's)."""
    for node in reversed(nodes):
        close = getattr(node, 'close', None)
        if close is not None:
            close()
    if ex is not None:
        for _ in range(CLOSE_SPINS):
            ex.spin_once(timeout_sec=0.005)
        ex.shutdown()
    destroy_nodes(every)
