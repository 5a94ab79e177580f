"""`dualpam node <exe> [--ros-args ...]`: runs one node as `ros2 run dualpam <exe>` does."""
import signal
import subprocess
import sys
import time

import pytest
import rclpy

from dualpam_drivers.ros.runtime import make_executor
from dualpam_drivers.ros.teardown import destroy_nodes


def dualpam(*args, **kwargs):
    return subprocess.Popen([sys.executable, '-m', 'dualpam_bringup.cli', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


@pytest.mark.slow
def test_unknown_executable_is_a_clear_error():
    out, err = dualpam('node', 'no_such_node').communicate(timeout=30)
    assert 'unknown executable' in err and 'position_loop' in err


@pytest.mark.slow
def test_node_runs_with_ros_args_and_stops_cleanly_on_sigint():
    proc = dualpam('node', 'position_loop', '--ros-args', '-r', '__ns:=/pam_b',
                   '-p', 'side:=b', '-p', 'kp0_kpa_per_deg:=1')     # an integer for a float
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor('events', context)
    probe = rclpy.create_node('probe', context=context)
    try:
        ex.add_node(probe)
        end = time.monotonic() + 30
        while time.monotonic() < end and ('position_loop', '/pam_b') not in \
                probe.get_node_names_and_namespaces():
            ex.spin_once(timeout_sec=0.05)
        assert ('position_loop', '/pam_b') in probe.get_node_names_and_namespaces()
    finally:
        ex.shutdown()
        destroy_nodes([probe])
        rclpy.try_shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=10)
    assert code == 0, proc.stderr.read()


@pytest.mark.slow
def test_invalid_parameter_exits_with_one_line_and_code_2():
    proc = dualpam('node', 'daq_driver', '--ros-args', '-p', 'watchdog_samples:=0')
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert 'watchdog_samples' in err and 'Traceback' not in err
