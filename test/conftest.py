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


# ------------------------------------------------------------------ process helpers
import signal
import subprocess
import sys
import time


class NodeProcess:
    """A ROS node started as its own process, its output kept for assertions."""

    def __init__(self, argv, log_path):
        self.argv = argv
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return open(self.log_path, errors='replace').read()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> int:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)


@pytest.fixture
def start_process(tmp_path):
    """start_process(module, *args, name=...) -> NodeProcess running ``python -m module
    args``; every process is stopped afterwards."""
    started = []

    def _start(module, *args, name=None):
        name = name or f'{module.rsplit(".", 1)[-1]}_{len(started)}'
        proc = NodeProcess([sys.executable, '-m', module, *args], tmp_path / f'{name}.log')
        started.append(proc)
        return proc

    yield _start
    for proc in started:
        proc.stop()


@pytest.fixture
def start_node(start_process):
    """start_node(module, *ros_args) -> NodeProcess; every process is stopped afterwards."""
    def _start(module, *ros_args, name=None):
        return start_process(module, '--ros-args', *ros_args, name=name)
    return _start


@pytest.fixture
def ros_node():
    """An rclpy node in this test process (rclpy initialised for the test only)."""
    import rclpy
    rclpy.init()
    node = rclpy.create_node(f'test_probe_{os.getpid()}')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def _spin_until(node, predicate, timeout: float, step: float = 0.02) -> bool:
    import rclpy
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        rclpy.spin_once(node, timeout_sec=step)
    return predicate()


@pytest.fixture
def spin_until():
    """spin_until(node, predicate, timeout) -> bool: spin until predicate() or timeout [s]."""
    return _spin_until
