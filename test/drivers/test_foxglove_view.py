"""The Foxglove view's pure parts: the tracking error by stamp, names, the endpoint, the port."""
import math
import re
import socket

import pytest
from rosbags.typesys import Stores, get_typestore

from dualpam_drivers.foxglove_view import (
    DEFAULT_HOST,
    ERROR_NAME,
    TrackingError,
    bridged_topics_regex,
    check_port_free,
    endpoint,
    error_message,
    parameter_key,
    split_parameter_key,
    tuned_nodes,
)


def test_error_is_reference_minus_angle_in_deg_whichever_comes_first():
    error = TrackingError()
    assert error.put(0, 10, 0.5) is None                 # theta of sample 10
    assert error.put(0, 12, 0.1) is None                 # theta of sample 12
    assert error.put(1, 12, 0.3) == pytest.approx(math.degrees(0.2))
    assert error.put(1, 10, 0.25) == pytest.approx(math.degrees(-0.25))
    assert error.put(1, 14, 1.0) is None                 # theta_d first this time
    assert error.put(0, 14, 0.0) == pytest.approx(math.degrees(1.0))
    assert error.put(0, 14, 0.0) is None                 # each pair once


def test_an_unpaired_input_waits_a_bounded_time():
    error = TrackingError()
    for k in range(3000):
        error.put(0, k, 0.0)
    assert error.put(1, 0, 1.0) is None                  # long forgotten
    assert error.put(1, 2999, 1.0) == pytest.approx(math.degrees(1.0))


def test_slots_are_the_graphs_angle_and_reference():
    assert TrackingError.slot('/joint_states', '/') == 0
    assert TrackingError.slot('/reference', '/') == 1
    assert TrackingError.slot('/arm1/joint_states', '/arm1') == 0
    assert TrackingError.slot('/joint_states', '/arm1') is None
    assert TrackingError.slot('/pam_a/pressure', '/') is None


@pytest.mark.parametrize('ns, inside, outside', [
    ('/', ['/joint_states', '/pam_a/kp', '/plant/analog_outputs', '/pam_b/valve_command',
           '/daq_driver/arming_state', '/diagnostics', '/clock', '/reference'],
     ['/parameter_events', '/rosout', '/arm1/joint_states', '/other', '/plant/analog_inputs']),
    ('/arm1', ['/arm1/joint_states', '/arm1/pam_a/pressure', '/arm1/plant/analog_outputs'],
     ['/joint_states', '/parameter_events', '/rosout', '/arm1/plant/analog_inputs']),
])
def test_the_view_forwards_its_graphs_topics_only(ns, inside, outside):
    pattern = re.compile(bridged_topics_regex(ns))
    assert all(pattern.search(t) for t in inside)
    assert not any(pattern.search(t) for t in outside)


def test_parameter_names_round_trip_and_name_a_served_node():
    nodes = tuned_nodes('/arm1')
    assert nodes == ('/arm1/pam_a/position_loop', '/arm1/pam_a/pressure_loop',
                     '/arm1/pam_b/position_loop', '/arm1/pam_b/pressure_loop')
    key = parameter_key(nodes[0], 'kp0_kpa_per_deg')
    assert key == '/arm1/pam_a/position_loop.kp0_kpa_per_deg'
    assert split_parameter_key(key, nodes) == (nodes[0], 'kp0_kpa_per_deg')
    for bad in ('/daq_driver.vent_v', '/arm1/pam_a/position_loop', 'kp0_kpa_per_deg',
                '/arm1/pam_a/position_loop.'):
        with pytest.raises(ValueError, match='no parameter of'):
            split_parameter_key(bad, nodes)


@pytest.mark.parametrize('text, parsed', [
    ('8765', (DEFAULT_HOST, 8765)), ('0.0.0.0:9000', ('0.0.0.0', 9000)),
    ('localhost:1', ('localhost', 1)), ('[::1]:65535', ('::1', 65535)),
])
def test_endpoint_defaults_to_this_machine(text, parsed):
    assert endpoint(text) == parsed


@pytest.mark.parametrize('text, why', [
    ('', 'port'), ('0', 'port'), ('65536', 'port'), ('host:', 'port'), (':8765', 'host'),
    ('a:b', 'port'), ('-1', 'port'),
])
def test_endpoint_refuses_with_the_reason(text, why):
    with pytest.raises(ValueError, match=why):
        endpoint(text)


def test_a_port_in_use_is_named():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(OSError, match=f'port {port} on 127.0.0.1 is in use'):
            check_port_free('127.0.0.1', port)
    check_port_free('127.0.0.1', port)                   # free again
    with pytest.raises(OSError, match='cannot listen on 192.0.2.1'):
        check_port_free('192.0.2.1', port)               # not an address of this machine


@pytest.mark.parametrize('frame_id', ['', 'a', '06afbf3e495b456f', 'abcdefg'])
def test_the_error_message_is_a_joint_state_an_independent_reader_decodes(frame_id):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    data = error_message(12_345_000_000_002, frame_id, -1.25)
    msg = typestore.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12_345, 2)
    assert msg.header.frame_id == frame_id
    assert list(msg.name) == [ERROR_NAME]
    assert list(msg.position) == [-1.25]
    assert len(msg.velocity) == len(msg.effort) == 0
    assert typestore.serialize_cdr(msg, 'sensor_msgs/msg/JointState') == data
