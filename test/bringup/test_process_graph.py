"""The graph with every node in its own process, in real time at 500 Hz (the real DDS path).

- Every peer of the driver (the plant, the reference, each position loop, each pressure loop)
  is SIGKILLed 20 times in a row, under a CPU load this test starts and stops itself (a
  busy-looping process).  Every time, both PAMs are vented within the bound of doc/graph.md
  ("Safety: the driver"), counted from the kill (in samples the plant publishes after it;
  for the plant, in ms): each peer's median within the bound itself, every kill within it
  plus an allowance for the load.  They stay vented until the peer is back; the driver never
  stalls (every vent comes within `STALL_MS`) and never dies.  The plant's first death shows
  on ``/diagnostics`` as ERROR with its reason, which ends once the plant is back.  One graph
  stays up throughout: each killed node is replaced by a hot standby (`test/helpers/peer_zygote.py`)
  whose endpoints have already met the graph's, so a restart takes a few ms instead of
  seconds of discovery, and the 120 kills about a minute and a half;
- SIGTERM to the driver vents both PAMs before it exits, with exit code 0.

A probe node in the test process watches the simulated DAQ link (/plant/analog_inputs,
/plant/analog_outputs) with reliable subscriptions; the vent's time is when the probe got it,
which is never earlier than when the plant could have.
"""
import functools
import os
import queue
import signal
import statistics
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState

from dualpam_bringup.sim_bringup import GraphOptions, ProcessGraph
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes

from helpers import HELPERS

#: The watchdog's bound from the kill of a loop or the reference to the vent (doc/graph.md,
#: "Safety: the driver"), in samples the plant publishes after the kill, up to the one the
#: vent answers: the simulated plant's own time, 2 ms a sample.  A dead pressure loop
#: answered at most the sample before the kill, and the vent answers the 11th sample after
#: that one (watchdog_samples 10); a dead position loop or reference leaves the pressure
#: loop 5 more samples on an older P_d (reference_timeout_samples 5): the 16th.
DESIGN_SAMPLES = {'pressure_loop': 11, 'position_loop': 16, 'reference': 16}
#: Samples allowed on top in a single kill, for samples dropped under the load: the driver
#: and the pressure loops count the samples they take in, and their subscriptions keep the
#: newest 5 (sensor data QoS), so a node held up for longer drops some, and each one dropped
#: lengthens its count by a sample of the plant's.  10: a node held up for the 30 ms of
#: scheduling that the plant's bound allows takes in 15 samples and keeps 5.  (A CI run
#: measured 17 samples once for a pressure loop: 6 dropped.)  The median of a peer's kills
#: must meet the design bound itself.
DROPPED_SAMPLES = 10
#: A dead plant publishes no sample: its bound from the kill is in wall time, ms.  20 ms
#: without a sample, then at most one clock check (every 5 ms) and one more if that one came
#: late.  The median of its kills must meet it.
PLANT_DESIGN_MS = 20.0 + 2 * 5.0
#: A single kill of the plant: 30 ms more for scheduling on the loaded 2-core machine, which
#: here also delays the probe that receives the vent in this process (a quiet-machine run of
#: 120 kills measured 52.5 ms once against 20 ms of allowance).
PLANT_BOUND_MS = PLANT_DESIGN_MS + 30.0
#: Every vent arrives within this of the kill: the stalls of shared memory took 0.3-2.3 s.
STALL_MS = 150.0
#: The peers killed, and how often each.
PEERS = ('plant', 'reference', 'pam_a/position_loop', 'pam_b/position_loop',
         'pam_a/pressure_loop', 'pam_b/pressure_loop')
KILLS = 20
#: Standbys readied ahead of their kill (discovery takes 0-3 s, a kill cycle ~0.5 s).
STANDBYS = 4
#: After a kill, how long the outputs must stay vented (the peer is still dead), s.
HOLD_S = 0.1
#: Writes in a row that follow the commands: the graph is running again.
COMMANDING = 25
#: The CPU load: one busy-loop process (one of the 2 cores), ended after this at the latest, s.
LOAD_LIMIT_S = 300
VENT = (0.0, 0.0)
ZYGOTE = HELPERS / 'peer_zygote.py'


@pytest.fixture
def probe():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('probe', context=context)
    seen = {'ai': [], 'ao': [], 'driver': []}   # (stamp ns, [volts,] received at, system ns)
    qos = rclpy.qos.QoSProfile(depth=1000, reliability=rclpy.qos.ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, wire.ANALOG_INPUTS, lambda m: seen['ai'].append(
        (wire.stamp_ns(m.header), time.time_ns())), qos)
    node.create_subscription(JointState, wire.ANALOG_OUTPUTS, lambda m: seen['ao'].append(
        (wire.stamp_ns(m.header), tuple(m.position), time.time_ns())), qos)
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen['driver'].extend(
        (time.time_ns(), st.level, st.message) for st in m.status if st.name == '/daq_driver'),
        10)
    ex = make_executor('events', context)
    ex.add_node(node)

    def spin_until(pred, timeout_s):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if pred():
                return True
            ex.spin_once(timeout_sec=0.005)
        return pred()

    yield seen, spin_until
    ex.shutdown()
    destroy_nodes([node])
    rclpy.try_shutdown(context=context)


def commanding(seen, n=100, since_ns=0):
    """The last `n` writes, all received after `since_ns`, follow the commands (no vent)."""
    last = seen['ao'][-n:]
    return len(last) == n and all(v != VENT and r > since_ns for _, v, r in last)


def caught_up(seen, lag_ns=10_000_000):
    """The probe has received the plant's newest sample: its stamp is within `lag_ns` of now
    (so the receive times it records are not those of a backlog)."""
    return bool(seen['ai']) and time.time_ns() - seen['ai'][-1][0] < lag_ns


def start_graph():
    return ProcessGraph(GraphOptions(lockstep=False), stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL)


class Standbys:
    """Hot standbys from `test/helpers/peer_zygote.py` for the graph of identity `graph_id`, asked
    for in advance (`request`) because discovery takes a few seconds; `take(name)` gives a
    ready one of node `name` once every standby asked for is built (so that none takes CPU time from
    the next kill), else None.

    A standby is signalled through a pidfd opened when it reported itself built and checked
    to be a child of the zygote, so a signal can never reach a process that reused the pid;
    `close` lets the zygote stop its own children.
    """

    def __init__(self, graph_id):
        env = dict(os.environ, OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1')
        self.proc = subprocess.Popen([sys.executable, str(ZYGOTE), graph_id],
                                     stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, env=env)
        self._lines = queue.Queue()
        self._requested = 0
        self._built = {}                 # pid -> pidfd, not yet taken
        self._taken = []                 # pidfds taken
        self._ready = []                 # (pid, name), in the order they became ready
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self._lines.put(line.split())

    def request(self, name):
        self.proc.stdin.write(f'spawn {name}\n')
        self.proc.stdin.flush()
        self._requested += 1

    def _drain(self):
        while True:
            try:
                line = self._lines.get_nowait()
            except queue.Empty:
                return
            assert len(line) == 3, f'the zygote said {" ".join(line)!r}'
            word, pid, name = line
            if word == 'built':
                self._built[int(pid)] = self._pidfd(int(pid))
            else:
                assert word == 'ready', (word, pid, name)
                self._ready.append((int(pid), name))

    def _pidfd(self, pid):
        fd = os.pidfd_open(pid)
        with open(f'/proc/{pid}/stat') as f:    # the ppid follows the parenthesised name
            ppid = int(f.read().rpartition(')')[2].split()[1])
        assert ppid == self.proc.pid, f'pid {pid} is not a standby'
        return fd

    def take(self, name):
        """A pidfd of a ready standby of `name`, or None (never blocks: the probe spins)."""
        self._drain()
        mine = [pid for pid, of in self._ready if of == name]
        if not mine or len(self._built) < self._requested:
            return None
        self._ready.remove((mine[0], name))
        self._requested -= 1
        fd = self._built.pop(mine[0])
        self._taken.append(fd)
        return fd

    def close(self):
        """The zygote stops its children (stdin at EOF); every pidfd is closed."""
        self.proc.stdin.close()
        self.proc.wait(timeout=30)
        for fd in [*self._built.values(), *self._taken]:
            os.close(fd)


def busy_load(limit_s):
    """One busy-looping process (a core's worth of load) that ends by itself after `limit_s`."""
    code = ('import sys, time\nend = time.monotonic() + float(sys.argv[1])\n'
            'while time.monotonic() < end: pass')
    return subprocess.Popen([sys.executable, '-c', code, str(limit_s)])


def reported(seen, since_ns, reason):
    """The driver reported, after `since_ns`, ERROR for `reason` (``vented by the watchdog:
    <reason>...``), or (`reason` None) a level below ERROR."""
    for t, level, message in seen['driver']:
        if t <= since_ns:
            continue
        if reason is None and level < DiagnosticStatus.ERROR:
            return True
        if reason is not None and level == DiagnosticStatus.ERROR and message.startswith(
                f'vented by the watchdog: {reason}'):
            return True
    return False


def got(box, get):
    """True once ``get()`` has returned something other than None, kept in list `box`."""
    if not box:
        value = get()
        if value is not None:
            box.append(value)
    return bool(box)


def vent_after(seen, t_kill_ns):
    """The vent that began the outputs' final vented run after the kill, as
    ``(received - kill [ms], its stamp)``, or None while the outputs still follow commands."""
    after = [(s, v, r) for s, v, r in seen['ao'] if r > t_kill_ns]
    if not after or after[-1][1] != VENT:
        return None
    i = len(after) - 1
    while i > 0 and after[i - 1][1] == VENT:
        i -= 1
    stamp, _, received = after[i]
    return (received - t_kill_ns) * 1e-6, stamp


def kind(name):
    return name.rpartition('/')[2]


@pytest.mark.slow
def test_every_peer_killed_20_times_under_load_is_vented_within_the_bound(probe):
    seen, spin_until = probe
    plan = [name for name in PEERS for _ in range(KILLS)]   # the victims, in order
    load, standbys, delays, samples = None, None, {}, {}
    with start_graph() as graph:
        try:
            assert spin_until(lambda: commanding(seen), 60), 'graph never started commanding'
            standbys = Standbys(graph.options.graph_id)
            for name in plan[:STANDBYS]:
                standbys.request(name)
            load = busy_load(LOAD_LIMIT_S)
            signal_to = {name: graph.procs[name].send_signal for name in PEERS}
            for k, name in enumerate(plan):
                since = time.time_ns()
                taken = []
                assert spin_until(lambda: commanding(seen, COMMANDING, since) and caught_up(seen)
                                  and got(taken, lambda: standbys.take(name)), 60), \
                    f'{name}: the graph did not resume, or no standby'
                t_kill = time.time_ns()
                signal_to[name](signal.SIGKILL)
                assert spin_until(lambda: vent_after(seen, t_kill) is not None, 5), \
                    f'{name}: never vented after the kill'
                spin_until(lambda: False, HOLD_S)
                delay_ms, stamp = vent_after(seen, t_kill)
                delays.setdefault(name, []).append(delay_ms)
                samples.setdefault(name, []).append(
                    sum(t_kill < s <= stamp for s, _ in seen['ai']))
                assert graph.procs['daq_driver'].poll() is None, 'the driver died'
                if k == plan.index('plant'):     # the plant's first death: ERROR, and why
                    assert spin_until(lambda: reported(seen, t_kill, 'no samples for '), 5), \
                        f'no ERROR on /diagnostics: {seen["driver"][-3:]}'
                signal_to[name] = functools.partial(signal.pidfd_send_signal, taken[0])
                signal_to[name](signal.SIGUSR1)           # the standby takes over
                if k == plan.index('plant'):     # ... and no ERROR once the plant is back
                    t_back = time.time_ns()
                    assert spin_until(lambda: reported(seen, t_back, None), 5), \
                        f'still ERROR on /diagnostics: {seen["driver"][-3:]}'
                if k + STANDBYS < len(plan):
                    standbys.request(plan[k + STANDBYS])
                del seen['ai'][:-1000], seen['ao'][:-1000]
        finally:
            if load is not None:
                load.kill()
                load.wait()
            if standbys is not None:
                standbys.close()
    report = '; '.join(
        f'{n}: {statistics.median(d):.1f}/{max(d):.1f} ms (median/max), up to '
        f'{max(samples[n])} samples ({sum(x > DESIGN_SAMPLES.get(kind(n), 0) for x in samples[n])}'
        f' of {len(d)} beyond the design bound)' for n, d in delays.items())
    print(report)                        # the figures of doc/graph.md (pytest -s)
    for name, d in delays.items():
        assert len(d) == KILLS, report
        if name == 'plant':
            assert statistics.median(d) <= PLANT_DESIGN_MS, \
                f'plant: median beyond the design bound, {PLANT_DESIGN_MS:g} ms; {report}'
            assert max(d) <= PLANT_BOUND_MS, f'plant: bound {PLANT_BOUND_MS:g} ms; {report}'
        else:
            design = DESIGN_SAMPLES[kind(name)]
            assert statistics.median(samples[name]) <= design, \
                f'{name}: median beyond the design bound, {design} samples; {report}'
            bound = design + DROPPED_SAMPLES
            assert max(samples[name]) <= bound, f'{name}: bound {bound} samples; {report}'
            assert max(d) <= STALL_MS, f'{name}: bound {STALL_MS:g} ms; {report}'


@pytest.mark.slow
def test_sigterm_to_the_driver_vents_before_it_exits(probe):
    seen, spin_until = probe
    with start_graph() as graph:
        assert spin_until(lambda: commanding(seen), 60), 'graph never started commanding'
        graph.kill('daq_driver', signal.SIGTERM)
        assert graph.procs['daq_driver'].wait(timeout=10) == 0
        spin_until(lambda: False, 0.3)
        assert seen['ao'][-1][1] == VENT
