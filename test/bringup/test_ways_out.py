"""Every way out of ``dualpam sim`` and ``dualpam main`` vents first, and the vent is recorded.

Each test starts the command as a user would (a process of its own, the installed copy: run
``./run dualpam --help`` first), waits until the valves are powered (a probe in this process
sees real, non-vent commands on /plant/analog_outputs), then ends the run one way: SIGINT or
SIGTERM to the top process, a killed node (with and without ``--respawn``), a node that raises,
the wall-clock limit, a killed recorder.  It asserts:

- the exit code (`dualpam_bringup.graph.run_end`: 128 + the signal for a signal, 1 for a fault)
  and no traceback, one line saying how the run ended;
- the vent (0 V on both valves, config/dualpam.yaml's ``vent_v``) was *published* (the probe's
  last analog-output message) and *recorded*: the last /plant/analog_outputs message of the
  bag, read back with `rosbags` (an independent reader), after real commands.

``dualpam sim`` records nothing itself, so those tests run a recorder beside it, stopped only
after the command has exited (as `dualpam main` stops its own); they end the run only once the
recorder's /diagnostics report 2 s of messages taken since the valves were powered.  Waits are
bounds with a wide margin (a loaded 2-core machine), never timings.
"""
import signal
import subprocess
import sys
import time

import psutil
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from dualpam_bringup.node_table import NODES
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import diagnostic_values, make_executor
from dualpam_drivers.ros.teardown import destroy_nodes

from helpers import BIN

VENT = [0.0, 0.0]                        # config/dualpam.yaml: vent_v 0.0 on both valves
#: Real commands the probe must see before a run counts as running (0.2 s at 500 Hz).
POWERED = 100
#: Messages the recorder must report taken (its /diagnostics ``messages``) after the valves were
#: powered, before a run counts as recorded: 2 s of analog outputs at 500 Hz, far more than its
#: /rosout alone brings. The probe seeing the recorder's subscription says nothing of when the
#: recorder matched the publisher: on a loaded machine that has taken over 2 s.
RECORDING = 1000
#: Bound for a graph to start and power its valves, s (a few seconds unloaded).
START_S = 90.0
#: Bound for a command to end after it was told to, s (the stop stages take 5 s at most each).
END_S = 60.0
RECORDED = '/plant/analog_outputs,/rosout'
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Probe:
    """Watches the analog outputs and the graph from this process."""

    def __init__(self, context):
        self.node = rclpy.create_node('ways_out_probe', context=context)
        self.ao = []
        self.node.create_subscription(
            JointState, wire.ANALOG_OUTPUTS, lambda m: self.ao.append(list(m.position)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.recorder_taken = []     # the recorder's ``messages`` count, one per report
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics, 10)
        self._ex = make_executor('events', context)
        self._ex.add_node(self.node)

    def spin_until(self, pred, timeout_s):
        end = time.monotonic() + timeout_s
        while not pred() and time.monotonic() < end:
            self._ex.spin_once(timeout_sec=0.02)
        return pred()

    def powered_since(self, index=0, count=POWERED):
        """True once `count` real commands came after message `index`."""
        return sum(v != VENT for v in self.ao[index:]) >= count

    def _diagnostics(self, msg):
        for status in msg.status:
            if status.name == '/recorder':
                self.recorder_taken.append(diagnostic_values(status)['messages'])

    def recorder_took_since(self, report, count):
        """True once the recorder's latest report gives `count` more messages taken than the
        last of its first `report` reports (than 0 if `report` is 0)."""
        before = self.recorder_taken[report - 1] if report > 0 else 0
        return bool(self.recorder_taken) and self.recorder_taken[-1] - before >= count

    def close(self):
        self._ex.shutdown()
        destroy_nodes([self.node])


@pytest.fixture
def probe(context):
    p = Probe(context)
    yield p
    p.close()


def _hangup_default():
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


class Command:
    """A command line run in the background; stdout and stderr go to files."""

    def __init__(self, argv, path):
        path.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.out, self.err = path / 'stdout', path / 'stderr'
        with open(self.out, 'w') as out, open(self.err, 'w') as err:
            # with SIGHUP at its default, as from a terminal, even if this run ignores it (nohup)
            self.proc = subprocess.Popen(argv, stdout=out, stderr=err, cwd=path,
                                         preexec_fn=_hangup_default)

    def stderr(self):
        return self.err.read_text()

    def wait(self, timeout_s=END_S):
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.end()
            raise

    def end(self):
        """Stop it if it still runs (SIGTERM, then SIGKILL): never leave a graph behind."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=END_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def child(self, module, namespace=None):
        """The live child process running node module `module` (in `namespace`)."""
        for p in psutil.Process(self.proc.pid).children():
            cmd = p.cmdline()
            if module in cmd and (namespace is None or f'__ns:={namespace}' in cmd):
                return p
        return None


def dualpam(*args, path):
    return Command([str(BIN / 'dualpam'), *args], path)


def recorder(path):
    """A recorder of the analog outputs and /rosout, beside a ``dualpam sim``."""
    return Command([sys.executable, '-m', 'dualpam_drivers.ros.executable',
                    NODES['recorder'][0], '--ros-args', '-p', f'output:={path / "bag"}',
                    '-p', f'topics:={RECORDED}'], path)


def stop_recorder(rec):
    rec.proc.send_signal(signal.SIGINT)
    assert rec.wait() == 0, rec.stderr()[-2000:]


def recorded(bag):
    """(analog-output volts in order, /rosout texts) of a bag, read with rosbags."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    ao, logs = [], []
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == wire.ANALOG_OUTPUTS:
                ao.append([float(v) for v in msg.position])
            elif conn.topic == '/rosout':
                logs.append(f'{msg.name}: {msg.msg}')
    return ao, logs


def assert_vented_last(ao, where):
    """Real commands were written, and the last write is the vent."""
    assert any(v != VENT for v in ao), f'{where}: no real command at all'
    assert ao[-1] == VENT, f'{where}: the last analog outputs are {ao[-1]}, not the vent'


def assert_one_clean_line(err, expected):
    assert 'Traceback' not in err, err[-3000:]
    assert expected in err, err[-3000:]


def wait_running(probe, command, rec):
    """Wait until `command` powers the valves and `rec` (if any) records them; '' if they do,
    else what did not happen."""
    if not probe.spin_until(lambda: command.proc.poll() is not None or probe.powered_since(),
                            START_S) or command.proc.poll() is not None:
        return 'the graph never ran with powered valves'
    report = len(probe.recorder_taken)
    if rec is not None and not probe.spin_until(
            lambda: command.proc.poll() is not None or probe.recorder_took_since(report, RECORDING),
            START_S):
        return (f'the recorder did not take {RECORDING} messages after the valves were '
                f'powered (its last reports of messages taken: {probe.recorder_taken[-3:]})')
    return '' if command.proc.poll() is None else 'the graph ended before it was recorded'


def start_sim(tmp_path, probe, *args, with_recorder=True):
    """A recorder (if asked) and ``dualpam sim ARGS``, running with powered valves."""
    rec = recorder(tmp_path / 'recorder') if with_recorder else None
    sim = dualpam('sim', *args, path=tmp_path / 'sim')
    trouble = wait_running(probe, sim, rec)
    if trouble:
        sim.end()
        if rec is not None:
            rec.end()
        pytest.fail(f'{trouble}:\n{sim.stderr()[-3000:]}')
    return sim, rec


def finish(probe, sim, rec):
    """Wait for the command, stop the recorder; (exit code, stderr, recorded AO, logs).

    A command that does not end in time fails the test and leaves no process behind (its
    recorder is stopped too).
    """
    try:
        code = sim.wait()
    except BaseException:
        if rec is not None:
            rec.end()
        raise
    finally:
        sim.end()
    probe.spin_until(lambda: False, 0.3)          # what is still in flight to the probe
    ao, logs = [], []
    if rec is not None:
        stop_recorder(rec)
        ao, logs = recorded(rec.path / 'bag')
    return code, sim.stderr(), ao, logs


# --- dualpam sim ---------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize('mode, sig', [
    pytest.param(mode, sig, id=f'{name}-{sig.name}')
    for name, mode in (('separate', ()), ('one', ('--processes', 'one')))
    for sig in SIGNALS] + [pytest.param((), signal.SIGHUP, id='separate-SIGHUP')])
def test_a_stop_signal_to_dualpam_sim_vents_first_and_the_vent_is_recorded(
        mode, sig, probe, tmp_path):
    sim, rec = start_sim(tmp_path, probe, *mode)
    sim.proc.send_signal(sig)
    code, err, ao, logs = finish(probe, sim, rec)
    assert code == 128 + sig, err[-3000:]
    assert_one_clean_line(err, f'dualpam sim: stopped by {sig.name}')
    assert_vented_last(probe.ao, 'published')
    assert_vented_last(ao, 'recorded')
    assert 'daq_driver: driver stopping: both PAMs vented' in logs


@pytest.mark.slow
def test_a_dead_node_is_reported_and_stops_the_graph_after_the_driver_vented(probe, tmp_path):
    sim, rec = start_sim(tmp_path, probe)
    sim.child(NODES['position_loop'][0], '/pam_a').kill()
    code, err, ao, logs = finish(probe, sim, rec)
    assert code == 1, err[-3000:]
    assert_one_clean_line(err, 'dualpam sim: pam_a/position_loop died (killed by SIGKILL); '
                               'stopping the graph, the driver first')
    assert 'dualpam sim: error: pam_a/position_loop died (killed by SIGKILL)' in err
    assert_vented_last(probe.ao, 'published')
    assert_vented_last(ao, 'recorded')
    assert 'daq_driver: driver stopping: both PAMs vented' in logs


@pytest.mark.slow
def test_a_dead_driver_is_vented_for_on_the_simulated_link(probe, tmp_path):
    sim, rec = start_sim(tmp_path, probe)
    n_before = len(probe.ao)
    sim.child(NODES['daq_driver'][0]).kill()
    code, err, ao, logs = finish(probe, sim, rec)
    assert code == 1, err[-3000:]
    assert_one_clean_line(err, 'dualpam sim: daq_driver died (killed by SIGKILL)')
    assert 'wrote the vent (0 V on both valves) on the simulated link' in err
    assert VENT in probe.ao[n_before:]            # written after the driver's death
    assert_vented_last(probe.ao, 'published')
    assert_vented_last(ao, 'recorded')
    assert 'daq_driver: driver stopping: both PAMs vented' not in logs   # it could not


@pytest.mark.slow
@pytest.mark.parametrize('name, module, ns', [
    ('pam_a/position_loop', NODES['position_loop'][0], '/pam_a'),
    ('daq_driver', NODES['daq_driver'][0], None)])
def test_with_respawn_a_dead_node_is_restarted_in_place(name, module, ns, probe, tmp_path):
    sim, _ = start_sim(tmp_path, probe, '--respawn', with_recorder=False)
    try:
        others = {p.pid for p in psutil.Process(sim.proc.pid).children()}
        victim = sim.child(module, ns)
        victim.kill()
        line = f'dualpam sim: {name} died (killed by SIGKILL); restarted it (restart 1)'
        assert probe.spin_until(lambda: line in sim.stderr(), END_S), sim.stderr()[-3000:]
        n_restart = len(probe.ao)
        assert probe.spin_until(lambda: probe.powered_since(n_restart), START_S), \
            'the commands never resumed after the restart'
        new = sim.child(module, ns)
        assert new is not None and new.pid != victim.pid
        assert {p.pid for p in psutil.Process(sim.proc.pid).children()} == \
            others - {victim.pid} | {new.pid}           # the rest kept running
        sim.proc.send_signal(signal.SIGINT)
        code, err, _, _ = finish(probe, sim, None)
    finally:
        sim.end()
    assert code == 128 + signal.SIGINT, err[-3000:]
    assert 'Traceback' not in err
    assert_vented_last(probe.ao, 'published')


@pytest.mark.slow
def test_the_wall_clock_limit_stops_the_graph_after_the_driver_vented(probe, tmp_path):
    # the limit counts from the command's start: seven node processes take up to about 10 s
    # to come up on 2 busy cores, and the recorder must see powered valves before the end
    sim, rec = start_sim(tmp_path, probe, '--timeout', '20')
    code, err, ao, logs = finish(probe, sim, rec)
    assert code == 1, err[-3000:]
    assert_one_clean_line(err, 'dualpam sim: error: the run did not end within its limit of '
                               '20 s')
    assert_vented_last(probe.ao, 'published')
    assert_vented_last(ao, 'recorded')
    assert 'daq_driver: driver stopping: both PAMs vented' in logs


#: ``dualpam sim --processes one`` whose plant physics (the plant node's one-actuator fast
#: path) raises once the file argv[1] exists.
FAILING_SIM = '''
import os, sys
from dualpam_sim.physics.plant import Plant
from dualpam_bringup import cli
step = Plant.step_one
def failing_step(self, ao_a, ao_b):
    if os.path.exists(sys.argv[1]):
        raise RuntimeError('injected plant fault')
    return step(self, ao_a, ao_b)
Plant.step_one = failing_step
sys.exit(cli.main(['sim', '--processes', 'one']))
'''


@pytest.mark.slow
def test_a_node_that_raises_in_one_process_vents_and_ends_in_one_line(probe, tmp_path):
    rec = recorder(tmp_path / 'recorder')
    flag = tmp_path / 'fail_now'
    sim = Command([sys.executable, '-c', FAILING_SIM, str(flag)], tmp_path / 'sim')
    trouble = wait_running(probe, sim, rec)
    if trouble:
        sim.end()
        rec.end()
        pytest.fail(f'{trouble}:\n{sim.stderr()[-3000:]}')
    flag.touch()                                  # the plant's next step raises
    code, err, ao, logs = finish(probe, sim, rec)
    assert code == 1, err[-3000:]
    assert_one_clean_line(err, 'dualpam sim: error: a node failed: RuntimeError: injected '
                               'plant fault (at')
    assert_vented_last(probe.ao, 'published')
    assert_vented_last(ao, 'recorded')
    assert 'daq_driver: driver stopping: both PAMs vented' in logs


@pytest.mark.slow
def test_respawn_needs_separate_processes(tmp_path):
    done = subprocess.run([str(BIN / 'dualpam'), 'sim', '--processes', 'one', '--respawn'],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        'dualpam sim: error: --respawn restarts node processes: it needs --processes '
        'separate, not --processes one']


# --- dualpam main --------------------------------------------------------------------------

def start_main(tmp_path, probe, *args):
    """``dualpam main`` on a long reference (60 s), running with powered valves."""
    params = tmp_path / 'long.yaml'
    params.write_text('/reference:\n  ros__parameters:\n    kind: sinusoid\n'
                      '    period_s: 2.0\n    cycles: 30\n')
    job = dualpam('main', '--out', str(tmp_path / 'run'), '--params-file', str(params), *args,
                  path=tmp_path / 'main')
    if not probe.spin_until(lambda: job.proc.poll() is not None or probe.powered_since(),
                            START_S) or job.proc.poll() is not None:
        job.end()
        pytest.fail(f'the main job never ran with powered valves:\n{job.stderr()[-3000:]}')
    return job


@pytest.mark.slow
@pytest.mark.parametrize('mode, sig', [((), signal.SIGINT),
                                       (('--processes', 'separate'), signal.SIGTERM)],
                         ids=['one-SIGINT', 'separate-SIGTERM'])
def test_a_stop_signal_to_dualpam_main_vents_first_and_the_bag_holds_the_vent(
        mode, sig, probe, tmp_path):
    job = start_main(tmp_path, probe, *mode)
    job.proc.send_signal(sig)
    code, err, _, _ = finish(probe, job, None)
    assert code == 128 + sig, err[-3000:]
    assert_one_clean_line(err, f'dualpam main: stopped by {sig.name}')
    assert_vented_last(probe.ao, 'published')
    ao, logs = recorded(tmp_path / 'run' / 'bag')
    assert_vented_last(ao, 'recorded')
    assert 'daq_driver: driver stopping: both PAMs vented' in logs
    assert not (tmp_path / 'run' / 'score').exists()          # an interrupted run: not scored


@pytest.mark.slow
def test_a_dead_recorder_stops_the_main_job_at_once_venting_first(probe, tmp_path):
    job = start_main(tmp_path, probe)
    job.child(NODES['recorder'][0]).kill()
    n_kill = len(probe.ao)
    code, err, _, _ = finish(probe, job, None)
    assert code == 1, err[-3000:]
    assert_one_clean_line(err, 'dualpam main: error: the recorder died (killed by SIGKILL)')
    assert 'the run is pointless without its bag' in err
    assert probe.ao[n_kill:], 'the graph wrote nothing after the recorder died'
    assert_vented_last(probe.ao, 'published')
    assert not (tmp_path / 'run' / 'score').exists()
