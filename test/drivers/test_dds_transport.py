"""Node processes use UDP, never Fast DDS's shared memory (`dualpam_drivers.ros.dds_transport`).

Shared memory lets a SIGKILLed peer stall every process that publishes to it for a second
(doc/graph.md, "A peer's death never stalls the driver"), so the node runtime turns it off
and keeps the discovery range.  The choice is checked on environments (no rclpy), then on a
real node process: it maps no shared-memory segment of Fast DDS, while this test process
(rmw's own LOCALHOST range) does, and the two still talk.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray

from dualpam_drivers.ros import dds_transport
from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes


def test_default_and_subnet_ranges_get_udp_builtin_transports():
    for env in ({}, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '7'},
                {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}):
        before = dict(env)
        assert dds_transport.select(env) == 'UDPv4'
        assert env == {**before, 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}


def test_localhost_range_becomes_a_udp_profile_of_the_same_range():
    for env in ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}, {'ROS_LOCALHOST_ONLY': '1'}):
        assert dds_transport.select(env) == 'LOCALHOST over UDPv4'
        assert env == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                       'FASTRTPS_DEFAULT_PROFILES_FILE': dds_transport.profile_path()}
    text = Path(dds_transport.profile_path()).read_text(encoding='utf-8')
    assert text == dds_transport.LOCALHOST_PROFILE
    assert '<type>UDPv4</type>' in text and 'SHM' not in text
    assert '<useBuiltinTransports>false</useBuiltinTransports>' in text
    assert text.count('<address>127.0.0.1</address>') == 3      # interface, unicast, peer


def test_a_users_own_choice_is_left_alone():
    for env in ({'FASTDDS_BUILTIN_TRANSPORTS': 'SHM'},
                {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/my_profile.xml'},
                {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'},
                {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT'},
                {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '10.0.0.2'},
                {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}):
        before = dict(env)
        assert dds_transport.select(env) is None
        assert env == before


def _fastdds_segments(pid):
    """Fast DDS shared-memory segments that process `pid` maps."""
    with open(f'/proc/{pid}/maps') as f:
        return {line.split()[-1] for line in f if '/dev/shm/fastrtps' in line}


@pytest.fixture
def reference_process():
    """The reference node in a process of its own, as the graph starts it."""
    # rmw's LOCALHOST range, as conftest.py sets it, with no transport chosen (an in-process
    # test may have chosen one for this process already)
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('FASTDDS', 'FASTRTPS', 'RMW_FASTRTPS'))}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    proc = subprocess.Popen([sys.executable, '-m', 'dualpam_drivers.ros.executable',
                             'dualpam_control.nodes.reference'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    yield proc
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=10)


@pytest.mark.slow
def test_a_node_process_maps_no_shared_memory_and_still_talks(context, reference_process):
    node = rclpy.create_node('transport_probe', context=context)
    heard = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: heard.extend(
        s.name for s in m.status), 10)
    ex = make_executor('events', context)
    ex.add_node(node)
    end = time.monotonic() + 20
    while '/reference' not in heard and time.monotonic() < end:   # 1 Hz diagnostics
        ex.spin_once(timeout_sec=0.05)
    assert '/reference' in heard                      # over UDP, from rmw's LOCALHOST range
    assert not _fastdds_segments(reference_process.pid)
    ex.shutdown()
    destroy_nodes([node])
