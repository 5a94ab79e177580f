"""Shared test set-up: ROS traffic stays on this machine, in a DDS domain of this run's own."""
import os

import pytest

# Before any rclpy import: localhost-only discovery and a domain id derived from the pid, so
# parallel or leftover runs on the same machine never see each other's topics.  Ids 1-99:
# above about 101, Fast DDS's ports (7400 + 250 * id + ...) reach Linux's ephemeral range.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 99))


@pytest.fixture
def context():
    """An rclpy context of the test's own, initialised, shut down afterwards."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
