"""Every node executable ends cleanly on SIGINT, SIGTERM and SIGHUP: at start-up and while running.

Each of the seven console scripts (the installed copy: run ``./run dualpam --help`` first) is
started as ``ros2 run`` starts it, then signalled:

- at start-up: the moment the process catches the three signals, which must come before rclpy is
  even loaded (a signal during the imports used to end the process with a traceback or -2/-15);
- while running (visible in the ROS graph), and then a second time once the process has
  finished its work and ignores them: the second signal ``ros2 launch`` sends after the
  terminal's Ctrl-C reached the whole process group (it used to kill the finalising
  interpreter: exit code -2, no traceback).

Every run must exit with code 0 and no traceback; the DAQ driver must vent both PAMs (its log
line at start-up, where no subscriber can have matched yet; an AO message with the vent volts
at a test subscriber while running). A driver started with SIGHUP ignored (``nohup``) keeps
running through a hangup. A driver started by ``ros2 run`` (a stand-in named ``ros2``) stops and
vents when ``ros2 run`` is terminated; started by any other parent, it keeps running.
"""
import os
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from dualpam_bringup.node_table import NODES
from dualpam_drivers.bags.writer import BagWriter
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.parent_death import is_ros2_run
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes

from helpers import BIN

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
VENT_V = [0.0, 0.0]                      # the driver's default vent_v on both valves
PLAYED = '/signal_test/played'
#: The plant publishes its samples where no driver listens, so each node here runs alone.
PLANT_ALONE = ['-r', f'{wire.ANALOG_INPUTS}:=/signal_test/analog_inputs',
               '-r', f'{wire.CLOCK}:=/signal_test/clock']


def _mask(pid, field):
    """The signals in ``/proc/<pid>/status`` field `field` (``SigCgt``, ``SigIgn``)."""
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith(field + ':'):
                bits = int(line.split()[1], 16)
                return {s for s in SIGNALS if bits >> (s - 1) & 1}
    return set()


def _ignores_all(pid):
    try:
        return _mask(pid, 'SigIgn') == set(SIGNALS)
    except FileNotFoundError:
        return False


def _rclpy_loaded(pid):
    with open(f'/proc/{pid}/maps') as f:
        return 'rclpy' in f.read()


def _wait_for(pred, proc, timeout_s=20.0, period_s=0.0005):
    """Poll `pred()` until true; False if `proc` exits or time runs out first."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            if pred():
                return True
        except FileNotFoundError:
            return False
        if proc.poll() is not None:
            return False
        time.sleep(period_s)
    return False


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """A tiny bag for the player (played in a loop)."""
    path = tmp_path_factory.mktemp('signals') / 'bag'
    with BagWriter(path) as writer:
        channel = writer.add_topic(PLAYED, 'std_msgs/msg/Float64')
        for i in range(20):
            writer.write(channel, serialize_message(Float64(data=float(i))),
                         1_000_000_000 + i * 10_000_000)
    return path


def _argv(exe, bag, out_dir):
    args = {'plant': PLANT_ALONE + ['-p', 'lockstep:=true'],
            'recorder': ['-p', f'output:={out_dir / "recorded"}', '-p', f'topics:={PLAYED}'],
            'player': ['-p', f'bag:={bag}', '-p', 'loop:=true', '-p', 'delay_s:=0.0'],
            'foxglove_bridge': ['-p', 'port:=0']}
    return [str(BIN / exe), '--ros-args', *args.get(exe, ['-p', 'lockstep:=true'])]


def _start(exe, bag, out_dir, hangup_ignored=False):
    out_dir.mkdir(parents=True)
    err = open(out_dir / 'stderr', 'w+')
    # SIGHUP as a terminal leaves it (at its default) even if this run ignores it (nohup)
    hangup = signal.SIG_IGN if hangup_ignored else signal.SIG_DFL
    proc = subprocess.Popen(_argv(exe, bag, out_dir), stdout=subprocess.DEVNULL, stderr=err,
                            cwd=out_dir, preexec_fn=lambda: signal.signal(signal.SIGHUP, hangup),
                            env={**os.environ, 'PYTHONFAULTHANDLER': '1'})
    proc.err = err
    return proc


def _finish(proc, timeout_s=20.0):
    """Exit code and stderr of `proc`; if it hangs, its threads' stacks (SIGABRT: it runs with
    PYTHONFAULTHANDLER), then it is killed."""
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    proc.err.seek(0)
    text = proc.err.read()
    proc.err.close()
    return proc.returncode, text


@pytest.mark.slow
@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
@pytest.mark.parametrize('exe', sorted(NODES))
def test_a_signal_during_start_up_ends_the_node_cleanly(exe, sig, bag, tmp_path):
    # On a loaded machine this process may look only after the child has loaded rclpy; such
    # a run proves nothing about the imports, so it is tried again (at most 3 runs).
    for attempt in range(3):
        proc = _start(exe, bag, tmp_path / f'run{attempt}')
        try:
            assert _wait_for(lambda: _mask(proc.pid, 'SigCgt') == set(SIGNALS), proc), \
                'the process never caught SIGINT, SIGTERM and SIGHUP'
            early = not _rclpy_loaded(proc.pid)
            proc.send_signal(sig)
        finally:
            code, err = _finish(proc)                    # killed if it still runs
        assert code == 0 and 'Traceback' not in err, err
        if exe == 'daq_driver':
            assert 'both PAMs vented' in err
        if early:
            break
    assert early, 'the signals were caught only after rclpy was loaded'


@pytest.mark.slow
def test_a_driver_started_under_nohup_keeps_running_through_a_hangup(bag, tmp_path):
    proc = _start('daq_driver', bag, tmp_path / 'run', hangup_ignored=True)
    try:
        caught = {signal.SIGINT, signal.SIGTERM}
        assert _wait_for(lambda: _mask(proc.pid, 'SigCgt') == caught, proc), \
            'the process never caught SIGINT and SIGTERM'
        assert _mask(proc.pid, 'SigIgn') == {signal.SIGHUP}
        proc.send_signal(signal.SIGHUP)
        time.sleep(0.5)
        assert proc.poll() is None, 'a hangup ended a driver started under nohup'
        proc.send_signal(signal.SIGINT)
    finally:
        code, err = _finish(proc)                        # killed if it still runs
    assert code == 0 and 'Traceback' not in err and 'both PAMs vented' in err, err


#: A stand-in for ``ros2 run``: starts ``argv[2:]`` as its child, prints the child's pid, waits.
_PARENT = f"""#!{sys.executable}
import subprocess, sys
child = subprocess.Popen(sys.argv[2:])
print(child.pid, flush=True)
child.wait()
"""


def _gone(pid):
    """True once `pid` has exited (absent, or a zombie nobody reaped)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rpartition(')')[2].split()[0] == 'Z'
    except FileNotFoundError:
        return True


@pytest.mark.slow
@pytest.mark.parametrize('parent, follows', [('ros2', True), ('launcher', False)])
def test_a_driver_started_by_ros2_run_stops_and_vents_when_ros2_run_is_terminated(
        parent, follows, bag, tmp_path):
    script = tmp_path / parent
    script.write_text(_PARENT)
    script.chmod(0o755)
    err = open(tmp_path / 'stderr', 'w+')
    proc = subprocess.Popen([str(script), 'run', *_argv('daq_driver', bag, tmp_path)],
                            stdout=subprocess.PIPE, stderr=err, text=True)
    node = int(proc.stdout.readline())
    try:
        assert _wait_for(lambda: _rclpy_loaded(node), proc), 'the driver never started'
        proc.send_signal(signal.SIGTERM)                 # ros2 run dies; it passes nothing on
        proc.wait(timeout=10)
        end = time.monotonic() + (20.0 if follows else 3.0)    # a stop takes 1-3 s here
        while not _gone(node) and time.monotonic() < end:
            time.sleep(0.01)
        assert _gone(node) == follows
    finally:
        if not _gone(node):
            os.kill(node, signal.SIGKILL)
    err.seek(0)
    text = err.read()
    err.close()
    assert ('both PAMs vented' in text) == follows and 'Traceback' not in text, text


def test_only_ros2_run_is_taken_for_ros2_run():
    assert is_ros2_run(['/usr/bin/python3', '/opt/ros/jazzy/bin/ros2', 'run', 'dualpam', 'x'])
    assert is_ros2_run(['ros2', 'run', 'dualpam', 'daq_driver', '--ros-args'])
    assert is_ros2_run(('ros2', 'run', 'dualpam', 'daq_driver'))          # any sequence
    assert not is_ros2_run(['/opt/ros/jazzy/bin/ros2', 'launch', 'dualpam', 'rig.launch.py'])
    assert not is_ros2_run(['/bin/bash', 'run'])
    assert not is_ros2_run(['/usr/bin/python3', '/tmp/ros2run', 'run'])
    assert not is_ros2_run([])


@pytest.mark.slow
@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_a_signal_while_running_and_a_second_one_end_every_node_cleanly(sig, bag, tmp_path,
                                                                         context):
    probe = rclpy.create_node('signal_probe', context=context)
    ex = make_executor('events', context)
    ex.add_node(probe)
    ao = []
    sub = probe.create_subscription(
        JointState, wire.ANALOG_OUTPUTS, lambda m: ao.append(list(m.position)),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    procs = {exe: _start(exe, bag, tmp_path / exe) for exe in sorted(NODES)}

    def spin_until(pred, timeout_s):
        end = time.monotonic() + timeout_s
        while not pred() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        return pred()

    def running():
        names = {name for name, _ in probe.get_node_names_and_namespaces()}
        return set(NODES) <= names and sub.get_publisher_count() >= 1

    try:
        assert spin_until(running, 30.0), {n for n, _ in probe.get_node_names_and_namespaces()}
        spin_until(lambda: False, 0.3)               # let the AO publisher match us as well
        assert not ao, 'the driver wrote valve volts before it had a sample'
        for proc in procs.values():
            proc.send_signal(sig)
        pending, resignalled = dict(procs), set()
        end = time.monotonic() + 20.0
        while pending and time.monotonic() < end:
            for exe, proc in list(pending.items()):
                if proc.poll() is not None:
                    del pending[exe]                 # gone before it was seen ignoring
                elif _ignores_all(proc.pid):
                    proc.send_signal(sig)            # the second signal, while finalising
                    resignalled.add(exe)
                    del pending[exe]
            ex.spin_once(timeout_sec=0.001)
        results = {exe: _finish(proc) for exe, proc in procs.items()}
        spin_until(lambda: ao, 2.0)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
        ex.shutdown()
        destroy_nodes([probe])
    for exe, (code, err) in results.items():
        assert code == 0 and 'Traceback' not in err, f'{exe}: exit code {code}\n{err}'
    assert resignalled == set(NODES), f'{set(NODES) - resignalled} never ignored the signals'
    assert ao == [VENT_V], ao                       # the driver vented on its way out
