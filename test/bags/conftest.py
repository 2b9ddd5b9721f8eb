"""Fixture for the bag tests: real node processes, always cleaned up."""
import os
import subprocess

import pytest


@pytest.fixture
def procs(tmp_path):
    """start(name, argv) -> Popen with output in tmp_path/<name>.log; all killed at the end."""
    started = []

    def start(name, argv):
        log = open(tmp_path / f'{name}.log', 'w')
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())
        proc.log_path = tmp_path / f'{name}.log'
        started.append((proc, log))
        return proc

    yield start
    for proc, log in started:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        log.close()
