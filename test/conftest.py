"""Session-wide test setup for gear_dyn_ros.

Runs at import time, before any test module imports rclpy, so that every node
created by the tests (in-process or in subprocesses, which inherit os.environ)
talks only on loopback and on a DDS domain of its own.
"""

import os
import random

# Keep DDS discovery on this machine unless the user chose otherwise.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_STATIC_PEERS', '127.0.0.1')

# A fresh ROS_DOMAIN_ID per test session isolates concurrent sessions on one host.
# GEAR_DYN_KEEP_DOMAIN=1 keeps the caller's ROS_DOMAIN_ID; pytest-xdist workers
# keep the one their controller picked.
if not (os.environ.get('GEAR_DYN_KEEP_DOMAIN')
        or (os.environ.get('PYTEST_XDIST_WORKER') and os.environ.get('ROS_DOMAIN_ID'))):
    os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 101))


def pytest_report_header(config):
    return 'ROS_DOMAIN_ID={} ROS_AUTOMATIC_DISCOVERY_RANGE={} ROS_STATIC_PEERS={}'.format(
        os.environ.get('ROS_DOMAIN_ID', ''),
        os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', ''),
        os.environ.get('ROS_STATIC_PEERS', ''))
