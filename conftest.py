"""Session-wide test setup: every test run gets a DDS domain of its own.

Node tests (in-process rclpy and node subprocesses) would otherwise see the traffic of a
stack, or of another test run, on the same machine and the default domain 0.
"""
import os

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
