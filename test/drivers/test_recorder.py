"""The recorder node, live: what is published is what independent readers find in the bag."""
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64

from dualpam_drivers.bags import definitions as msg_definitions
from dualpam_drivers.bags.reader import open_bag
from dualpam_drivers.bags.record_options import RecordOptions
from dualpam_drivers.nodes.recorder import record
from dualpam_drivers.ros.bag_messages import decoded
from dualpam_drivers.ros.teardown import destroy_nodes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
N = 400


def _joint_state(i):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
    msg.name = ['bend']
    msg.position = [0.001 * i]
    return msg


def _wait_for_subscribers(publishers, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while any(p.get_subscription_count() == 0 for p in publishers):
        assert time.monotonic() < deadline, 'recorder never subscribed'
        time.sleep(0.02)


def _record_while(publish, context, out, node_options=None, **options):
    """Record into `out` with `options` while ``publish(done)`` runs in a thread of its own;
    the recording ends when it sets `done` (or after 20 s)."""
    done = threading.Event()
    thread = threading.Thread(target=publish, args=(done,))
    thread.start()
    try:
        record(RecordOptions(output=out, discovery_period_s=0.05, duration_s=20.0, **options),
               context=context, should_stop=done.is_set, **(node_options or {}))
    finally:
        thread.join()


def test_a_graph_only_recorder_keeps_its_graph_and_of_the_domain_its_nodes_entries(context,
                                                                                    tmp_path):
    """Beside it another graph and a root topic; of /rosout and /parameter_events the
    entries of its own graph's nodes only."""
    nodes = {ns: rclpy.create_node('daq_driver', namespace=ns, context=context)
             for ns in ('/arm1', '/arm2')}
    pubs = {ns: n.create_publisher(JointState, f'{ns}/joint_states', 10) for ns, n in nodes.items()}
    root = nodes['/arm2'].create_publisher(JointState, '/joint_states', 10)

    def publish(done):
        _wait_for_subscribers([pubs['/arm1']])
        time.sleep(0.5)                  # its other subscriptions meet the publishers too
        for i in range(20):
            for pub in (*pubs.values(), root):
                pub.publish(_joint_state(i))
            for ns, node in nodes.items():
                node.get_logger().info(f'line {i} of {ns}')
                node.set_parameters([rclpy.parameter.Parameter('use_sim_time', value=i % 2 == 1)])
            time.sleep(0.01)
        time.sleep(0.5)
        done.set()

    out = str(tmp_path / 'bag')
    _record_while(publish, context, out, {'namespace': '/arm1'}, graph_only=True)
    destroy_nodes(list(nodes.values()))
    seen = {}
    with Reader(out) as reader:
        for conn, _, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
            source = {'/rosout': lambda: msg.name,
                      '/parameter_events': lambda: msg.node}.get(conn.topic, lambda: None)()
            seen.setdefault(conn.topic, []).append(source)
    assert set(seen) == {'/arm1/joint_states', '/arm1/diagnostics',        # the recorder's
                         '/rosout', '/parameter_events'}
    assert len(seen['/arm1/joint_states']) == 20
    assert set(seen['/parameter_events']) == {'/arm1/daq_driver'}
    assert len(seen['/parameter_events']) >= 20
    assert set(seen['/rosout']) <= {'arm1.daq_driver', 'arm1.recorder'}
    assert seen['/rosout'].count('arm1.daq_driver') == 20


def test_live_record_matches_published(context, tmp_path):
    node = rclpy.create_node('pub', context=context)
    reliable = node.create_publisher(JointState, '/rec_test/joint_states', 10)
    best_effort = node.create_publisher(FluidPressure, '/rec_test/pressure',
                                        qos_profile_sensor_data)
    latched_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
    latched = node.create_publisher(Float64, '/rec_test/latched', latched_qos)
    latched.publish(Float64(data=42.0))   # before the recorder exists: latched delivery
    done = threading.Event()
    window = {}

    def publish():
        _wait_for_subscribers([reliable, best_effort])
        window['start'] = time.time_ns()
        for i in range(N):
            reliable.publish(_joint_state(i))
            msg = FluidPressure()
            msg.fluid_pressure = 101325.0 + i
            best_effort.publish(msg)
            time.sleep(0.001)
        window['end'] = time.time_ns()
        time.sleep(0.3)
        done.set()

    thread = threading.Thread(target=publish)
    thread.start()
    out = str(tmp_path / 'bag')
    record(RecordOptions(output=out, regex='^/rec_test/', discovery_period_s=0.05,
                         duration_s=20.0), context=context, should_stop=done.is_set)
    thread.join()
    destroy_nodes([node])

    with Reader(out) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
        values = {t: [] for t in counts}
        for conn, stamp, raw in reader.messages():
            values[conn.topic].append((stamp, TYPESTORE.deserialize_cdr(raw, conn.msgtype)))
    assert types == {'/rec_test/joint_states': 'sensor_msgs/msg/JointState',
                     '/rec_test/pressure': 'sensor_msgs/msg/FluidPressure',
                     '/rec_test/latched': 'std_msgs/msg/Float64'}
    # Reliable: nothing lost.  Best effort on localhost at 1 kHz: nothing lost either here.
    assert counts == {'/rec_test/joint_states': N, '/rec_test/pressure': N,
                      '/rec_test/latched': 1}
    assert [m.position[0] for _, m in values['/rec_test/joint_states']] == [
        0.001 * i for i in range(N)]
    assert [m.fluid_pressure for _, m in values['/rec_test/pressure']] == [
        101325.0 + i for i in range(N)]
    assert values['/rec_test/latched'][0][1].data == 42.0
    assert qos['/rec_test/joint_states'].reliability.name == 'RELIABLE'
    assert qos['/rec_test/pressure'].reliability.name == 'BEST_EFFORT'
    assert qos['/rec_test/latched'].durability.name == 'TRANSIENT_LOCAL'
    # Log time = receive time: inside the publishing window, after the header stamp.
    js = values['/rec_test/joint_states']
    log_times = np.array([t for t, _ in js])
    header_ns = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in js])
    assert np.all(log_times >= header_ns)
    assert np.all(log_times - header_ns < 200_000_000)
    assert window['start'] <= log_times[0] and log_times[-1] <= window['end'] + 200_000_000
    with open(os.path.join(out, 'bag_0.mcap'), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        publish_lag = [m.log_time - m.publish_time for _, c, m in reader.iter_messages(
            topics=['/rec_test/joint_states'])]
        mcap_values = [d.position[0] for *_, d in reader.iter_decoded_messages(
            topics=['/rec_test/joint_states'])]
    assert mcap_values == [0.001 * i for i in range(N)]
    assert min(publish_lag) >= 0 and max(publish_lag) < 200_000_000
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.metadata['topic_type_hash'] == msg_definitions.type_hash(schema.name)
        assert schema.data.decode() == msg_definitions.message_definition(schema.name)


def test_late_topic_is_picked_up(context, tmp_path):
    node = rclpy.create_node('late_pub', context=context)
    early = node.create_publisher(Float64, '/late_test/early', 10)
    state = {'late': None, 'sent': 0}

    def publish(done):
        _wait_for_subscribers([early])
        state['late'] = late = node.create_publisher(Float64, '/late_test/late', 10)
        _wait_for_subscribers([late])
        for i in range(50):
            late.publish(Float64(data=float(i)))
            early.publish(Float64(data=-float(i)))
            time.sleep(0.002)
        time.sleep(0.2)
        done.set()

    out = str(tmp_path / 'bag')
    _record_while(publish, context, out, topics=('/late_test/early', 'late_test/late'))
    destroy_nodes([node])
    with open_bag(out) as bag:
        assert {t.name: t.message_count for t in bag.topics.values()} == {
            '/late_test/early': 50, '/late_test/late': 50}
        assert [m.data for _, m in decoded(bag, '/late_test/late')] == [float(i) for i in range(50)]


def _start_recorder(out, topic):
    return subprocess.Popen(
        [sys.executable, '-m', 'dualpam_drivers.nodes.recorder', '--ros-args',
         '-p', f'output:={out}', '-p', f'topics:={topic}', '-p', 'discovery_period_s:=0.05'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=os.getcwd())


def _publish_until(pub, seconds, sent):
    """Publish JointStates at 500 Hz with the index in position[0]; returns when done."""
    period = 0.002
    t_next = time.monotonic()
    t_end = t_next + seconds
    while time.monotonic() < t_end:
        pub.publish(_joint_state(len(sent)))
        sent.append(time.time_ns())
        t_next += period
        time.sleep(max(0.0, t_next - time.monotonic()))


@pytest.mark.slow
@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGTERM], ids=lambda s: s.name)
def test_separate_process_killed_or_terminated(context, tmp_path, sig):
    """SIGKILL loses at most the last second; SIGTERM closes a complete bag losing nothing."""
    topic = f'/kill_test_{sig.name.lower()}/joint_states'
    out = str(tmp_path / 'bag')
    proc = _start_recorder(out, topic)
    node = rclpy.create_node('kill_pub', context=context)
    pub = node.create_publisher(JointState, topic, 10)
    sent = []
    try:
        _wait_for_subscribers([pub], timeout_s=20.0)
        _publish_until(pub, 2.5, sent)
        if sig == signal.SIGTERM:
            time.sleep(0.3)   # everything delivered before the stop
        t_signal = time.time_ns()
        proc.send_signal(sig)
        rc = proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        destroy_nodes([node])
    with Reader(out) as reader:
        got = [(stamp, TYPESTORE.deserialize_cdr(raw, c.msgtype).position[0])
               for c, stamp, raw in reader.messages()]
        meta_count = reader.message_count
    indices = [round(p / 0.001) for _, p in got]
    assert indices == list(range(indices[0], indices[0] + len(indices)))  # no gap
    if sig == signal.SIGKILL:
        assert rc == -signal.SIGKILL
        assert meta_count <= len(got)       # metadata.yaml lags the file by at most a flush
        lost_s = (t_signal - got[-1][0]) / 1e9
        assert lost_s <= 1.0, f'lost {lost_s:.3f} s'
    else:
        assert rc == 0, proc.stderr.read().decode()
        assert indices[-1] == len(sent) - 1
        assert meta_count == len(got)


def test_reindex_command(tmp_path, capsys):
    from dualpam_drivers.bags.writer import BagWriter
    from dualpam_drivers.nodes.recorder import main
    with BagWriter(tmp_path / 'bag', chunk_size=2048) as writer:
        ch = writer.add_topic('/x', 'std_msgs/msg/Float64')
        for i in range(1000):
            writer.write(ch, TYPESTORE.serialize_cdr(TYPESTORE.types['std_msgs/msg/Float64'](
                data=float(i)), 'std_msgs/msg/Float64'), 1000 + i)
    mcap_path = tmp_path / 'bag' / 'bag_0.mcap'
    os.truncate(mcap_path, os.path.getsize(mcap_path) * 6 // 10)
    with pytest.raises(SystemExit) as exit_:
        main(['recorder', '--reindex', str(tmp_path / 'bag')])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    kept = int(out.split('rebuilt with ')[1].split()[0])
    assert 'damaged file kept as bag_0.mcap.damaged' in out
    with open_bag(tmp_path / 'bag') as bag:
        assert bag.message_count == kept and 0 < kept < 1000
        assert [m.data for _, m in decoded(bag, '/x')] == [float(i) for i in range(kept)]
    # now intact: said so, and nothing changes (no second copy, same bytes)
    files = {p.name: p.read_bytes() for p in (tmp_path / 'bag').iterdir()}
    with pytest.raises(SystemExit) as exit_:
        main(['recorder', '--reindex', str(tmp_path / 'bag')])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == (f'{tmp_path / "bag"}: intact ({kept} messages); '
                                       'left untouched\n')
    assert {p.name: p.read_bytes() for p in (tmp_path / 'bag').iterdir()} == files
    with pytest.raises(SystemExit) as exit_:
        main(['recorder', '--reindex', str(tmp_path / 'missing')])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith('recorder: error: ') and 'not a bag directory' in err
    assert err.count('\n') == 1
