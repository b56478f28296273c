"""
Shared pytest setup: ROS isolation for every test that touches rclpy.

Discovery is limited to this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST),
and each test module gets a ROS_DOMAIN_ID that no other pytest run here holds.
"""

import fcntl
import os

import pytest

# 1-101 are the domain ids safe on every platform; 0 (the default) is left to people.
DOMAIN_IDS = range(1, 102)
LOCK_DIR = os.path.join('/tmp', 'skirt_ros-ros-domains')


def lock_domain_id():
    """Reserve a ROS domain id machine-wide; return (id, open lock file), or fail."""
    os.makedirs(LOCK_DIR, exist_ok=True)
    for domain_id in DOMAIN_IDS:
        lock = open(os.path.join(LOCK_DIR, f'{domain_id}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain_id, lock
    raise RuntimeError(f'all ROS domain ids {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1} are '
                       f'held by other test runs (locks in {LOCK_DIR})')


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
