"""The whole hardware path closed on the twin: fake libcaio + rig emulator + the rig graph.

The DAQ driver runs the Contec backend (``backend: contec``, config/rig.yaml with the fake
board's library, the angle on an AI channel, the dead-man guardian on) and the reference, both
position loops and both pressure loops are the graph's own nodes, composed on one executor.
The emulator gates the fake board's clock: each sample is latched only once the previous one
has been answered on the AO board and both position loops have published its P_d, so the run
is as fast as the path answers and no machine load can make a part of it fall behind.  The rig
is armed through ``~/arm``, then ``/reference/start`` starts the paper's 20 deg / 8 s sinusoid
(centre 30 deg), and one period is run.

Expectation, independent of the graph: `dualpam_sim.experiments.closed_loop.simulate` (what
``dualpam experiment`` runs: the core cascade on the same plant, seed 0) on the same reference.
Tolerances, over t = 1-8 s (the first second is the start-up transient, where the rig's loops
started disarmed and the paths differ most): the angle within 1 deg of the core loop's at
every sample (measured 0.60 deg), and the tracking MAE within 0.1 deg of the core's (measured
1.2256 against 1.2250 deg).  Why not equal: the rig's pressure loops answer sample k with the
P_d of sample k - 1 (now and then, by callback order, k - 2), where the core loop uses sample
k's (one sample of that delay moves the angle by up to 0.5 deg, test_graph_equivalence), and
the AO board is 16 bit over +-10 V where the core quantises over 0-10 V.  The emulated plant is
the core loop's (seed [0, 0]: the same plant and sensor noise).
"""
import time

import numpy as np
import pytest
import rclpy
from sensor_msgs.msg import FluidPressure
from std_srvs.srv import Trigger

from dualpam_bringup.graph.in_process import GraphRecorder
from dualpam_bringup.rig_bringup import rig_node_factories, rig_options
from dualpam_control.core.references import Sinusoid
from dualpam_drivers.daq.rig_config import RigConfig, rig_values
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_sim.experiments.closed_loop import simulate
from dualpam_sim.physics.plant import Plant
from dualpam_sim.rig_emulator.emulator import RigEmulator

AI = 'AIO000'
PERIOD_NS = 2_000_000
N = 4000                                 # one 8 s period at 500 Hz
SKIP = 500                               # the first second
REF = Sinusoid(30.0, 20.0, 8.0, 7)


def rig_overrides(board):
    return {'rig.library': str(board.library), 'rig.guardian': True, 'rig.angle_source': 'ai',
            'rig.angle_cal_raw_2': 4.5}


@pytest.fixture(scope='module')
def core_loop():
    (record,) = simulate(REF, 'pid_af', repeats=1, seed=0, duration_s=N * PERIOD_NS * 1e-9)
    return record


def run_rig(board, domain_id):
    """Arm, start the reference, run N samples; the record, driver diagnostics, emulator."""
    rig = rig_overrides(board)
    cfg = RigConfig.from_values(rig_values(rig))
    # generous clock bounds: the gated clock runs as fast as the path answers, not at 500 Hz
    overrides = tuple(rig.items()) + (('rig.clock_timeout_samples', 5000),
                                      ('watchdog_timeout_ms', 10000.0), ('autostart', False))
    options = rig_options(overrides=overrides)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    board.gate(AI)
    # the core loop's plant of run 0 (seed [0, 0]): the same plant and sensor noise
    nodes, emulator = [], RigEmulator(board, cfg, Plant(n=1, seed=[0, 0]),
                                      answer_timeout_s=10.0)
    ex = make_executor('events', context)
    recorder = GraphRecorder(context=context)
    client = rclpy.create_node('client', context=context)
    try:
        nodes = [f(context) for f in rig_node_factories(options)]
        answers = [0, 0]                 # P_d messages of the position loops A, B
        for i, side in enumerate(wire.SIDES):
            client.create_subscription(
                FluidPressure, wire.side_topic(side, wire.PRESSURE_REFERENCE),
                lambda _m, i=i: answers.__setitem__(i, answers[i] + 1), 1000)
        for node in [recorder, client] + nodes:
            ex.add_node(node)

        def spin_until(predicate, timeout_s=120.0):
            end = time.monotonic() + timeout_s
            while not predicate():
                assert time.monotonic() < end, 'timed out'
                ex.spin_once(timeout_sec=0.01)

        def call(service):
            cli = client.create_client(Trigger, service)
            assert cli.wait_for_service(timeout_sec=10.0)
            future = cli.call_async(Trigger.Request())
            spin_until(future.done)
            return future.result()

        # the next sample only once both position loops have answered this one
        emulator.start(gated=True, ready=lambda: min(answers) >= board.latches(AI))
        spin_until(lambda: emulator.steps >= 20)
        reply = call('/daq_driver/arm')
        assert reply.success, reply.message
        assert call('/reference/start').success
        reference = nodes[1]
        spin_until(lambda: reference.t_start_ns is not None)
        start = emulator.steps
        spin_until(lambda: emulator.steps >= start + N + 5)
        driver = nodes[0]
        diagnostics = driver.backend.diagnostics()
        t_start_ns = reference.t_start_ns
    finally:
        emulator.stop()
        ex.shutdown()
        for node in reversed(nodes):     # the driver, last, vents and releases the boards
            if hasattr(node, 'close'):
                node.close()
        destroy_nodes([recorder, client] + nodes)
        rclpy.try_shutdown(context=context)
    return recorder.record(), t_start_ns, diagnostics, emulator


@pytest.mark.slow
def test_the_hardware_path_tracks_the_reference_like_the_core_loop(board, core_loop,
                                                                   quiet_domain_id):
    record, t_start_ns, diagnostics, emulator = run_rig(board, quiet_domain_id)
    assert emulator.late_answers == 0
    assert diagnostics['arming'] == 'armed'
    assert diagnostics['guardian'] is True
    assert not any(n for k, n in diagnostics.items() if k.startswith('trips.')), diagnostics
    k = (record.stamp_ns - t_start_ns) // PERIOD_NS
    keep = (k >= 0) & (k < N)
    k, theta, theta_d = k[keep], record.theta_deg[keep], record.theta_d_deg[keep]
    assert len(k) >= 0.99 * N                # the recorder may miss a best-effort sample
    # the same reference, sample by sample, from its start
    np.testing.assert_allclose(theta_d, core_loop.theta_d_deg[k], atol=1e-9)
    scored = k >= SKIP
    gap = np.abs(theta[scored] - core_loop.theta_deg[k[scored]])
    assert gap.max() <= 1.0, gap.max()
    mae_rig = np.mean(np.abs(theta[scored] - theta_d[scored]))
    mae_core = np.mean(np.abs(core_loop.theta_deg[SKIP:N] - core_loop.theta_d_deg[SKIP:N]))
    assert abs(mae_rig - mae_core) <= 0.1, (mae_rig, mae_core)
