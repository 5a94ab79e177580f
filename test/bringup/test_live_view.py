"""``dualpam sim --foxglove``: a real Foxglove WebSocket client (``websockets``) against the
running graph: topics decoded by rosbags equal to what the graph published, the tracking
error, parameters set through the loops' own validation, the shipped layout's topics; a port
in use refused before anything starts."""
import json
import math
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections import defaultdict

import pytest
import rclpy
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from dualpam_drivers.foxglove_view import ERROR_CHANNEL, ERROR_NAME
from dualpam_drivers.ros.teardown import destroy_nodes
from dualpam_drivers.topics import DRIVER_ARMING_STATE

from helpers import ROOT
from helpers.foxglove_client import Client, connect_to

pytestmark = pytest.mark.slow

KP0 = '/pam_a/position_loop.kp0_kpa_per_deg'
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
LOOPS = ('/pam_a/position_loop', '/pam_a/pressure_loop', '/pam_b/position_loop',
         '/pam_b/pressure_loop')


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='module')
def sim(tmp_path_factory):
    """``dualpam sim --processes one --foxglove 127.0.0.1:PORT`` in real time, and a probe
    node that subscribes to the graph in this process."""
    port = _free_port()
    log = tmp_path_factory.mktemp('live_view') / 'stderr'
    with open(log, 'w') as err:
        proc = subprocess.Popen([sys.executable, '-m', 'dualpam_bringup.cli', 'sim',
                                 '--processes', 'one', '--foxglove', f'127.0.0.1:{port}'],
                                stdout=subprocess.DEVNULL, stderr=err)
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = rclpy.create_node('live_view_probe', context=context)
    published = defaultdict(dict)            # topic -> {stamp ns: CDR bytes}
    for topic in ('/joint_states', '/reference'):
        probe.create_subscription(
            JointState, topic, lambda data, topic=topic: published[topic].__setitem__(
                _raw_stamp(data), data), 500, raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    spinning = threading.Thread(target=executor.spin, daemon=True)
    spinning.start()
    try:
        yield port, probe, published, executor
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        executor.shutdown()
        spinning.join(timeout=5)
        destroy_nodes([probe])
        rclpy.try_shutdown(context=context)
    assert proc.returncode == 130, log.read_text()[-2000:]


@pytest.fixture
def client(sim):
    """A `Client` of the running graph's server."""
    with connect_to(sim[0]) as ws:
        yield Client(ws)


def _raw_stamp(data):
    """The header stamp of a CDR message that starts with a std_msgs/Header, ns (cheap: the
    probe keeps up with 500 Hz on a loaded machine)."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_topics_and_the_error_stream_as_the_graph_published_them(sim, client):
    published = sim[2]
    topics = ('/joint_states', '/reference', ERROR_CHANNEL)
    client.wait_for(lambda: all(t in client.channels for t in topics))
    for topic in topics:
        channel = client.channels[topic]
        assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
        assert channel['schemaName'] == 'sensor_msgs/msg/JointState'
        assert channel['schema'].startswith('# This is a message that holds data')
    ids = client.subscribe(topics)
    client.pump(4.0)
    decoded = {t: {_stamp(m): (m, raw) for m, raw in (
        (TYPESTORE.deserialize_cdr(raw, 'sensor_msgs/msg/JointState'), raw)
        for _, raw in client.data[ids[t]])} for t in topics}
    angles = decoded['/joint_states']
    assert len(angles) >= 500, len(angles)
    assert max(angles) - min(angles) >= 1_000_000_000          # at least 1 s of samples
    time.sleep(0.5)                                            # the probe's last ones
    seen = sorted(s for s in angles if s in published['/joint_states'])
    assert len(seen) >= 500 and seen[-1] - seen[0] >= 1_000_000_000, (len(seen), len(angles))
    for stamp in seen:                                         # the bytes as published
        assert angles[stamp][1] == published['/joint_states'][stamp]
    errors = decoded[ERROR_CHANNEL]
    assert len(errors) >= 500, len(errors)
    paired = 0
    for stamp, (msg, _) in errors.items():
        assert list(msg.name) == [ERROR_NAME]
        theta = TYPESTORE.deserialize_cdr(published['/joint_states'].get(stamp, b''),
                                          'sensor_msgs/msg/JointState') \
            if stamp in published['/joint_states'] else None
        theta_d = published['/reference'].get(stamp)
        if theta is None or theta_d is None:
            continue
        theta_d = TYPESTORE.deserialize_cdr(theta_d, 'sensor_msgs/msg/JointState')
        assert msg.position[0] == pytest.approx(
            math.degrees(theta_d.position[0] - theta.position[0]), abs=1e-9)
        paired += 1
    assert paired >= 250, (paired, len(errors))


def _node_call(probe, kind, service, request):
    client = probe.create_client(kind, service)
    try:
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(request)
        end = time.monotonic() + 10
        while not future.done() and time.monotonic() < end:
            time.sleep(0.02)
        return future.result()
    finally:
        probe.destroy_client(client)


def _node_value(probe, node, name):
    reply = _node_call(probe, GetParameters, f'{node}/get_parameters',
                       GetParameters.Request(names=[name]))
    return parameter_value_to_python(reply.values[0])


def _values(reply):
    return {p['name']: p['value'] for p in reply['parameters']}


def test_parameters_set_from_the_client_go_through_the_nodes_validation(sim, client):
    probe = sim[1]
    node = '/pam_a/position_loop'
    def all_params():
        client.replies.clear()
        client.send(op='getParameters', parameterNames=[], id='all')
        values = _values(client.reply('parameterValues', 'all'))
        return values if {k.rpartition('.')[0] for k in values} == set(LOOPS) else None
    values = client.wait_for(all_params, 60.0)
    assert values[KP0] == pytest.approx(_node_value(probe, node, 'kp0_kpa_per_deg'))

    # a valid gain: applied on the node
    client.send(op='setParameters', parameters=[{'name': KP0, 'value': 0.125}], id='ok')
    assert _values(client.reply('parameterValues', 'ok'))[KP0] == 0.125
    assert _node_value(probe, node, 'kp0_kpa_per_deg') == 0.125

    # an invalid one: refused with the reason ros2 param set gets, nothing changes
    direct = _node_call(probe, SetParameters, f'{node}/set_parameters', SetParameters.Request(
        parameters=[Parameter('kp0_kpa_per_deg', value=0.0).to_parameter_msg()]))
    assert not direct.results[0].successful
    client.send(op='setParameters', parameters=[{'name': KP0, 'value': 0.0}], id='bad')
    assert _values(client.reply('parameterValues', 'bad'))[KP0] == 0.125
    status = client.reply('status', 'bad')
    assert status['level'] == 2
    assert status['message'] == f'{node}: {direct.results[0].reason}'
    assert _node_value(probe, node, 'kp0_kpa_per_deg') == 0.125

    # a batch with one bad value: nothing of it applied
    client.send(op='setParameters', id='batch', parameters=[
        {'name': KP0, 'value': 0.25}, {'name': f'{node}.ki_kpa_per_deg_s', 'value': -1.0}])
    assert 'ki_kpa_per_deg_s' in client.reply('status', 'batch')['message']
    assert _node_value(probe, node, 'kp0_kpa_per_deg') == 0.125

    # a set across two nodes: refused as a whole
    client.send(op='setParameters', id='two', parameters=[
        {'name': KP0, 'value': 0.25}, {'name': '/pam_b/position_loop.kp0_kpa_per_deg',
                                       'value': 0.25}])
    assert 'one node only' in client.reply('status', 'two')['message']
    assert _node_value(probe, node, 'kp0_kpa_per_deg') == 0.125

    # a read-only limit stays read-only
    limit = f'{node}.p_max_kpa'
    before = _node_value(probe, node, 'p_max_kpa')
    client.send(op='setParameters', parameters=[{'name': limit, 'value': before - 1.0}],
                id='ro')
    assert 'read-only' in client.reply('status', 'ro')['message']
    assert _values(client.reply('parameterValues', 'ro'))[limit] == before
    assert _node_value(probe, node, 'p_max_kpa') == before


def _layout_topics(layout):
    """Every topic a message path of the layout names (``/topic.field...``)."""
    topics = set()

    def walk(value):
        if isinstance(value, dict):
            for v in value.values():
                walk(v)
        elif isinstance(value, list):
            for v in value:
                walk(v)
        elif isinstance(value, str) and value.startswith('/') and ' ' not in value:
            topics.add(value.split('.')[0].split('{')[0])
    walk(layout['configById'])
    return topics


def test_every_topic_of_the_shipped_layout_is_served(client):
    layout = json.loads((ROOT / 'config' / 'foxglove' / 'dualpam.json').read_text())
    topics = _layout_topics(layout)
    assert {'/joint_states', '/reference', ERROR_CHANNEL, '/pam_a/kp',
            '/daq_driver/arming_state', '/diagnostics'} <= topics
    # the arming state is the rig's driver's alone (a backend with arming): not in the sim
    client.wait_for(lambda: topics - {DRIVER_ARMING_STATE} <= set(client.channels) or None,
                    30.0)
    assert DRIVER_ARMING_STATE not in client.channels


@pytest.mark.parametrize('command', [['sim'], ['main'], ['rig']])
def test_a_port_in_use_is_one_line_and_nothing_starts(command, tmp_path):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([sys.executable, '-m', 'dualpam_bringup.cli', *command,
                               '--foxglove', str(port)], capture_output=True, text=True,
                              timeout=120, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f'dualpam {command[0]}: error: --foxglove: port {port} on 127.0.0.1 is in use '
        '(choose another, or stop what listens there)'], done.stderr
    assert done.stdout == ''
    assert list(tmp_path.iterdir()) == []                      # no run directory, no bag


def test_a_latched_topic_reaches_a_late_subscriber(client):
    """The graph identity was published once, at the start: a subscriber long after the bridge
    forwarded it (2 s after the channel's advertisement) still gets it."""
    client.wait_for(lambda: '/daq_driver/graph_id' in client.channels)
    client.pump(2.0)
    ids = client.subscribe(['/daq_driver/graph_id', '/joint_states'])
    client.wait_for(lambda: client.data[ids['/daq_driver/graph_id']]
                    and client.data[ids['/joint_states']], 10.0)
    graph_id = TYPESTORE.deserialize_cdr(client.data[ids['/daq_driver/graph_id']][0][1],
                                         'std_msgs/msg/String').data
    angle = TYPESTORE.deserialize_cdr(client.data[ids['/joint_states']][0][1],
                                      'sensor_msgs/msg/JointState')
    assert graph_id == angle.header.frame_id != ''


def test_a_topic_is_subscribed_only_while_a_client_watches_it(sim):
    """The loops publish K_P only while subscribed: the view subscribes to /pam_a/kp while a
    client watches its channel, and lets go when the client leaves."""
    probe = sim[1]

    def kp_readers():
        return probe.count_subscribers('/pam_a/kp')

    def settles(expected, timeout_s=10.0):
        end = time.monotonic() + timeout_s
        while kp_readers() != expected and time.monotonic() < end:
            time.sleep(0.05)
        return kp_readers()
    with connect_to(sim[0]) as ws:
        client = Client(ws)
        client.wait_for(lambda: '/pam_a/kp' in client.channels)
        client.pump(1.0)
        assert settles(0) == 0
        ids = client.subscribe(['/pam_a/kp'])
        client.wait_for(lambda: len(client.data[ids['/pam_a/kp']]) > 100, 10.0)
        assert settles(1) == 1
        amplification = TYPESTORE.deserialize_cdr(client.data[ids['/pam_a/kp']][-1][1],
                                                  'sensor_msgs/msg/JointState')
        assert list(amplification.name) == ['kp_pa_per_rad', 'kp_amplification']
        assert amplification.position[1] >= 1.0                 # K_P(k) >= K_P(0)
    assert settles(0) == 0
