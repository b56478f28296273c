"""Child ROS processes: a ROS domain no other run holds, and a clean stop."""

import fcntl
import os
import signal
import subprocess

# Shared by the tests and `skirt demo`, so two runs on one machine never share a domain.
DOMAIN_LOCK_DIR = os.path.join('/tmp', 'skirt_ros-ros-domains')
DOMAIN_IDS = range(1, 102)    # the ids safe on every platform; 0 is left to people


def reserve_domain_id(order=DOMAIN_IDS):
    """Lock a ROS domain id (tried in order) that no other run holds; return (id, lock file)."""
    os.makedirs(DOMAIN_LOCK_DIR, exist_ok=True)
    for domain_id in order:
        lock = open(os.path.join(DOMAIN_LOCK_DIR, f'{domain_id}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain_id, lock
    raise RuntimeError(f'no free ROS domain id: all of {min(order)}..{max(order)} are held '
                       f'by other runs (locks in {DOMAIN_LOCK_DIR})')


def stop_process(proc, timeout_s=20.0):
    """SIGINT, wait, kill after timeout_s; return the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
