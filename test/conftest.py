"""Shared fixtures: every test run gets a ROS domain of its own.

The domain is chosen once per pytest process, before any test imports rclpy, and is held
with an exclusive file lock so that parallel or repeated runs on the same machine never
hear each other. Child processes started by integration tests inherit it through the
environment.
"""
import fcntl
import os
import random
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
_LOCK_DIR = Path(os.environ.get('TMPDIR', '/tmp'))
_domain_lock = None  # kept open for the whole run: the lock is the reservation


def _reserve_domain_id():
    global _domain_lock
    candidates = list(range(1, 102))
    random.Random(os.getpid()).shuffle(candidates)
    for domain_id in candidates:
        handle = open(_LOCK_DIR / f'formation-ros-domain-{domain_id}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _domain_lock = handle
        return domain_id
    raise RuntimeError('no free ROS_DOMAIN_ID in 1..101: too many test runs at once?')


def pytest_configure(config):
    if 'FORMATION_TEST_DOMAIN_ID' not in os.environ:
        os.environ['FORMATION_TEST_DOMAIN_ID'] = str(_reserve_domain_id())
    os.environ['ROS_DOMAIN_ID'] = os.environ['FORMATION_TEST_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')


@pytest.fixture(scope='session')
def ros_domain_id():
    """The ROS_DOMAIN_ID reserved for this test run (inherited by child processes)."""
    return int(os.environ['ROS_DOMAIN_ID'])


@pytest.fixture(scope='session')
def repo_root():
    return REPO_ROOT
