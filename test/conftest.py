"""Shared test set-up: ROS traffic stays on this machine, in a DDS domain of this run's own."""
import os

# Before any rclpy import: localhost-only discovery and a domain id derived from the pid, so
# parallel or leftover runs on the same machine never see each other's topics.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
