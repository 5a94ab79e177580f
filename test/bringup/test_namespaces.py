"""Several graphs in one DDS domain (process tests): a second graph in a taken namespace is
refused and the first runs on untouched; two graphs under two namespaces run side by side at
500 Hz in real time, each recorded to a bag that holds its own graph only."""
import os
import re
import signal
import subprocess
import time

import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from dualpam_drivers.ros.graph_claim import running_graph

from helpers import BIN

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
#: What the driver logs when its watchdog vents, and when it resumes.
VENT, RESUME = 'venting both PAMs', 'resuming'
SAMPLED = ('sensor_msgs/msg/JointState', 'sensor_msgs/msg/FluidPressure')


def _dualpam(*args, **popen):
    return subprocess.Popen([str(BIN / 'dualpam'), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **popen)


def _wait_for_graph(namespace, proc, timeout_s=60.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        assert proc.poll() is None, proc.stdout.read()
        if running_graph(namespace, wait_s=1.0) is not None:
            return
    raise AssertionError(f'no graph came up in {namespace}')


def _quiet(log):
    """The driver never vented beyond start-up, and no node saw a foreign message."""
    assert log.count(VENT) <= 1 and log.count(RESUME) <= 1, log[-3000:]
    assert 'another graph' not in log, log[-3000:]


@pytest.mark.slow
def test_a_second_graph_in_a_taken_namespace_is_refused_and_the_first_runs_on():
    first = _dualpam('sim', '--processes', 'one', '--duration', '10')
    try:
        _wait_for_graph('/', first)
        second = subprocess.run([str(BIN / 'dualpam'), 'sim', '--processes', 'one',
                                 '--duration', '3'], capture_output=True, text=True, timeout=60)
        out, _ = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
    assert second.returncode == 2 and second.stdout == ''
    (line,) = second.stderr.splitlines()
    assert re.fullmatch(
        rf"dualpam sim: error: ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}, namespace / is "
        rf"taken by a graph started on this machine \(process {first.pid}\); a graph there "
        r"would answer its samples: stop it, or choose another namespace \(--namespace NAME\) "
        r"or domain \(ROS_DOMAIN_ID=N\)", line), line
    assert first.returncode == 0, out[-3000:]
    assert 'dualpam sim: 5000 samples' in out
    _quiet(out)


def _bag(path):
    """``{topic: (type, sources, count)}`` of a bag, read with rosbags: the sources are the
    frame_ids of sampled messages, the nodes of /rosout and /parameter_events, else None."""
    source = {'/rosout': lambda m: '/' + m.name.replace('.', '/'),
              '/parameter_events': lambda m: m.node}
    out = {}
    with Reader(path) as reader:
        for conn in reader.connections:
            of = source.get(conn.topic) or (
                (lambda m: m.header.frame_id) if conn.msgtype in SAMPLED else None)
            sources, count = (set() if of else None), 0
            for _, _, raw in reader.messages(connections=[conn]):
                count += 1
                if of is not None:
                    sources.add(of(TYPESTORE.deserialize_cdr(raw, conn.msgtype)))
            out[conn.topic] = (conn.msgtype, sources, count)
    return out


@pytest.mark.slow
def test_two_graphs_under_two_namespaces_run_side_by_side_each_in_its_own_bag(tmp_path):
    seconds = 15
    recorders, graphs = {}, {}
    try:
        for ns in ('arm1', 'arm2'):
            recorders[ns] = _dualpam('node', 'recorder', '--ros-args', '-r', f'__ns:=/{ns}',
                                     '-p', 'graph_only:=true', '-p',
                                     f'output:={tmp_path / ns}', start_new_session=True)
        for ns in ('arm1', 'arm2'):
            graphs[ns] = _dualpam('sim', '--processes', 'one', '--namespace', ns, '--duration',
                                  str(seconds), '--start-subscribers', '2', '--start-delay', '1')
        logs = {ns: proc.communicate(timeout=120)[0] for ns, proc in graphs.items()}
    finally:
        for proc in graphs.values():
            if proc.poll() is None:
                proc.kill()
        for proc in recorders.values():
            proc.send_signal(signal.SIGINT)
        for proc in recorders.values():
            proc.wait(timeout=30)
    samples = seconds * 500
    identities = set()
    for ns, log in logs.items():
        assert graphs[ns].returncode == 0, log[-3000:]
        assert f'dualpam sim: {samples} samples' in log, log[-3000:]
        _quiet(log)
        topics = _bag(tmp_path / ns)
        domain = {t: topics.pop(t) for t in ('/rosout', '/parameter_events')}
        assert {t for t in topics if not t.startswith(f'/{ns}/')} == set()
        for topic, (_, nodes, _) in domain.items():      # of the domain's, its nodes only
            assert all(n.startswith(f'/{ns}/') for n in nodes), (topic, nodes)
        assert f'/{ns}/daq_driver' in domain['/rosout'][1]      # the driver's log lines
        for topic in ('joint_states', 'reference', 'pam_a/pressure', 'pam_b/valve_command',
                      'plant/analog_inputs', 'plant/analog_outputs', 'pam_a/pressure_reference',
                      'diagnostics', 'daq_driver/graph_id'):
            assert f'/{ns}/{topic}' in topics, (ns, topic, sorted(topics))
        assert topics[f'/{ns}/joint_states'][2] >= 0.99 * samples
        (frame,) = set().union(*(frames for _, frames, _ in topics.values() if frames))
        identities.add(frame)
    assert len(identities) == 2                      # each bag: its own graph's identity only

    scored = subprocess.run([str(BIN / 'dualpam'), 'score', str(tmp_path / 'arm2'), '--out',
                             str(tmp_path / 'score'), '--namespace', 'arm2', '--window', '2',
                             '14', '--no-plots'], capture_output=True, text=True, timeout=120)
    assert scored.returncode == 0, scored.stderr
    assert 'scored 1 run(s)' in scored.stdout
