"""``dualpam rig`` on the fake board and the rig emulator: armed, powered, stopped vent-first.

The command runs as a user would (the installed copy: run ``./run dualpam --help`` first),
with a rig file naming the fake libcaio (angle on an AI channel, guardian on) and the emulator
stepping the twin on the fake board's free-running clock in this process.  The test arms the
rig through ``/daq_driver/arm`` (retried while the watchdog still holds the valves vented at
start), waits until the valves are powered (the AO board puts out the controller's volts, not
safe_v), then sends SIGINT and checks, from the fake board's own record and the processes:

- exit code 130 and one line saying how the run ended, no traceback;
- the last AO write is safe_v (0 V on both valves), made by the driver's process (the
  guardian was released, not left to vent), while the position loops and the reference were
  still running: the driver's process was stopped first;
- the recorder closed a bag.

Also: with ``--foxglove`` the live view serves the driver's arming state, latched (a client
that subscribes late still gets ``disarmed``) and as it changes (``armed``); the critical
process's real-time request, without the rights to it, is one warning line.
Waits are bounds with wide margins, never timings.
"""
import math
import os
import resource
import signal
import socket
import subprocess
import time

import psutil
import pytest
import rclpy
import yaml
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import FluidPressure
from std_srvs.srv import Trigger

from dualpam_bringup.rig_critical import realtime
from dualpam_drivers.daq.rig_config import load_rig_file
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.topics import DRIVER_ARMING_STATE
from dualpam_sim.rig_emulator.emulator import RigEmulator

from helpers import BIN, ROOT
from helpers.foxglove_client import Client, connect_to

AO = 'AIO001'


def rig_file(board, path):
    doc = yaml.safe_load((ROOT / 'config' / 'rig.yaml').read_text())
    rig = doc['/**/daq_driver']['ros__parameters']['rig']
    rig.update({'library': str(board.library), 'angle_source': 'ai', 'angle_cal_raw_2': 4.5,
                'guardian': True, 'clock_timeout_samples': 1000, 'max_backlog_samples': 500})
    # this test is about bring-up and stopping, on a shared, loaded machine without
    # SCHED_FIFO: bounds that its load cannot trip (the defaults do, now and then)
    doc['/**/daq_driver']['ros__parameters'].update(watchdog_samples=500,
                                                 watchdog_timeout_ms=1000.0)
    path.write_text(yaml.safe_dump(doc))
    return path


class WatchedEmulator(RigEmulator):
    """The emulator, keeping the highest command to PAM A that the twin was stepped with, V
    (every sample's, where the test itself only looks now and then)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.highest_a_v = -math.inf

    def step(self) -> None:
        super().step()
        self.highest_a_v = max(self.highest_a_v, self.valve_volts[0])


def ended(proc):
    """The process has exited (a zombie not yet reaped by its parent counts)."""
    try:
        return proc.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def arm(context, timeout_s=60.0):
    """Once both position loops publish P_d (the whole graph is up: arming earlier lets the
    pressure loops fall silent for want of P_d, and the watchdog trips), call /daq_driver/arm
    until it succeeds; the reply."""
    node = rclpy.create_node('arming_client', context=context)
    ex = make_executor('single', context)
    ex.add_node(node)
    seen = [0, 0]
    for i, side in enumerate(wire.SIDES):
        node.create_subscription(FluidPressure, wire.side_topic(side, wire.PRESSURE_REFERENCE),
                                 lambda _m, i=i: seen.__setitem__(i, seen[i] + 1), 10)
    try:
        end = time.monotonic() + timeout_s
        while min(seen) < 100:           # 0.2 s of P_d from both sides
            assert time.monotonic() < end, f'P_d messages seen: {seen}'
            ex.spin_once(timeout_sec=0.05)
        client = node.create_client(Trigger, '/daq_driver/arm')
        while True:
            assert client.wait_for_service(timeout_sec=max(end - time.monotonic(), 0.1))
            future = client.call_async(Trigger.Request())
            ex.spin_until_future_complete(future, timeout_sec=10.0)
            reply = future.result()
            if reply is not None and reply.success:
                return reply
            assert time.monotonic() < end, reply and reply.message
            time.sleep(0.2)
    finally:
        ex.shutdown()
        destroy_nodes([node])


@pytest.mark.slow
def test_dualpam_rig_runs_armed_and_stops_vent_first(board, context, tmp_path):
    cfg_path = rig_file(board, tmp_path / 'rig.yaml')
    cfg = load_rig_file(cfg_path)
    emulator = WatchedEmulator(board, cfg)
    emulator.start()
    bag = tmp_path / 'bag'
    log = tmp_path / 'rig.log'
    env = dict(os.environ, **board.env)          # no discovery range chosen: the rig's default
    for name in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY',
                 'FASTRTPS_DEFAULT_PROFILES_FILE'):
        env.pop(name, None)
    with open(log, 'w') as out:
        proc = subprocess.Popen([str(BIN / 'dualpam'), 'rig', '--config', str(cfg_path), '--bag',
                                 str(bag), '--rt-priority', '0', '--timeout', '120'],
                                stdout=out, stderr=subprocess.STDOUT, env=env)

    def wait(predicate, timeout_s, what):
        end = time.monotonic() + timeout_s
        while not predicate():
            assert time.monotonic() < end, f'timed out waiting for {what}: ' + \
                log.read_text()[-3000:]
            time.sleep(0.01)
    try:
        wait(lambda: board.ao_writes(AO) > 0 or proc.poll() is not None, 60, 'the driver')
        assert proc.poll() is None, log.read_text()[-3000:]
        children = {' '.join(p.cmdline()): p for p in psutil.Process(proc.pid).children()}
        critical = next(p for c, p in children.items() if 'rig_critical' in c)
        others = [p for c, p in children.items()
                  if 'position_loop' in c or 'nodes.reference' in c]
        assert len(others) == 3, list(children)
        assert emulator.pressure_kpa[0] < 5.0 and emulator.highest_a_v < 5.0, \
            'PAM A not vented before arming'
        assert arm(context).success
        # powered: the loops fill PAM A towards the reference (about 30 deg), through a
        # command above the valve's 5 V centre; by the time the test sees 20 kPa, PAM A's
        # pressure loop may be exhausting it again, but the board holds the loops' volts, not
        # the vent's 0 V
        wait(lambda: emulator.pressure_kpa[0] > 20.0, 30, 'pressure in PAM A')
        assert emulator.highest_a_v > 5.0
        assert board.ao(AO)[:2] != (0.0, 0.0)
        proc.send_signal(signal.SIGINT)
        gone = {}
        end = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < end:
            for p in others:
                if p.pid not in gone and ended(p):
                    gone[p.pid] = time.monotonic_ns()
            time.sleep(0.002)
        proc.wait(timeout=30)
    finally:
        emulator.stop()
        if proc.poll() is None:
            proc.kill()
    err = log.read_text()
    assert proc.returncode == 130, err[-3000:]
    assert 'Traceback' not in err, err[-3000:]
    lines = err.splitlines()
    assert lines[1] == (f"dualpam rig: ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}, namespace /, "
                        'discovery range LOCALHOST, this machine only (the default here; set '
                        'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET to reach the lab network)'), lines[:3]
    assert err.count('dualpam rig: stopped by SIGINT') == 1, err[-3000:]
    dev = board.dev(AO)
    assert tuple(dev.ao_volts[:2]) == (0.0, 0.0)
    assert dev.ao_write_pid == critical.pid      # the driver vented, not the guardian
    assert gone and all(dev.ao_write_ns < t for t in gone.values())
    assert 'driver stopping: both PAMs vented' in err
    assert (bag / 'metadata.yaml').is_file()


@pytest.mark.slow
def test_the_live_view_serves_the_rigs_arming_state(board, context, tmp_path):
    cfg_path = rig_file(board, tmp_path / 'rig.yaml')
    emulator = RigEmulator(board, load_rig_file(cfg_path))
    emulator.start()
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    log = tmp_path / 'rig.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen([str(BIN / 'dualpam'), 'rig', '--config', str(cfg_path),
                                 '--no-record', '--rt-priority', '0', '--timeout', '120',
                                 '--foxglove', str(port)],
                                stdout=out, stderr=subprocess.STDOUT,
                                env=dict(os.environ, **board.env))
    typestore = get_typestore(Stores.ROS2_JAZZY)
    try:
        with connect_to(port) as ws:
            client = Client(ws)
            client.wait_for(lambda: DRIVER_ARMING_STATE in client.channels, 60.0)
            channel = client.channels[DRIVER_ARMING_STATE]
            assert (channel['encoding'], channel['schemaName']) == ('cdr', 'std_msgs/msg/String')
            client.pump(2.0)                 # long after the state was published
            sub = client.subscribe([DRIVER_ARMING_STATE])[DRIVER_ARMING_STATE]

            def states():
                return [typestore.deserialize_cdr(raw, 'std_msgs/msg/String').data
                        for _, raw in client.data[sub]]
            client.wait_for(lambda: states(), 10.0)
            assert states()[0] == 'disarmed'
            assert arm(context).success
            client.wait_for(lambda: 'armed' in states(), 10.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        emulator.stop()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, log.read_text()[-3000:]


def test_the_real_time_request_without_rights_is_one_warning_line(monkeypatch):
    """As without CAP_SYS_NICE and with the default 8 MiB locked-memory limit of a user."""
    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    monkeypatch.setattr(os, 'geteuid', lambda: 1000)
    monkeypatch.setattr(resource, 'getrlimit', lambda _: (8 << 20, 8 << 20))
    assert realtime(0) is None               # nothing asked for
    assert realtime(10) == (
        'dualpam rig: warning: not permitted: SCHED_FIFO 10 (Operation not permitted), '
        'mlockall (locked-memory limit 8192 KiB, not unlimited); the driver and pressure loops '
        'run with normal scheduling (doc/rig.md, "Real-time scheduling")')
