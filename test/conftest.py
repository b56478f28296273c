"""
Shared pytest setup: ROS isolation for every test that touches rclpy.

Discovery is limited to this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST),
and each test module gets a ROS_DOMAIN_ID that no other pytest run here holds.
"""

import os

import pytest
from skirt_ros.processes import DOMAIN_IDS, reserve_domain_id


# DOMAIN_IDS = 1-101, the ids safe on every platform; 0 (the default) is left to people.
def lock_domain_id():
    """Reserve a ROS domain id machine-wide; return (id, open lock file), or fail."""
    return reserve_domain_id(DOMAIN_IDS)


_session_lock = None


def pytest_configure(config):
    """Isolate the whole run (and its subprocesses) before any test imports rclpy."""
    global _session_lock
    for name in ('linter', 'flake8', 'pep257', 'copyright'):
        config.addinivalue_line('markers', f'{name}: ROS lint test')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    domain_id, _session_lock = lock_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)


@pytest.fixture(scope='module')
def ros_domain_id():
    """Give the test module its own ROS_DOMAIN_ID (set in os.environ, so subprocesses too)."""
    domain_id, lock = lock_domain_id()
    previous = os.environ.get('ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    try:
        yield domain_id
    finally:
        if previous is None:
            os.environ.pop('ROS_DOMAIN_ID', None)
        else:
            os.environ['ROS_DOMAIN_ID'] = previous
        lock.close()


@pytest.fixture
def ros_context(ros_domain_id):
    """Yield an initialised rclpy Context on the module's domain; shut it down after."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()
