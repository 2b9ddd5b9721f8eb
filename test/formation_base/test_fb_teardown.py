"""A node process whose ROS teardown hangs still exits soon after a signal, saying why."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from formation_base.node_main import TEARDOWN_LIMIT_S
from sim_bridge.run.supervision import teardown_was_cut

pytestmark = pytest.mark.integration


def test_a_hung_teardown_is_cut_after_the_limit_with_the_stack_in_the_log(tmp_path):
    script = Path(__file__).with_name('hanging_teardown_node.py')
    log = tmp_path / 'node.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen([sys.executable, str(script)], stdout=out,
                                stderr=subprocess.STDOUT, env=dict(os.environ))
        time.sleep(2.0)                    # up and spinning
        began = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    took = time.monotonic() - began
    text = log.read_text()
    assert code == 1, text
    assert TEARDOWN_LIMIT_S <= took < TEARDOWN_LIMIT_S + 5.0, took
    assert teardown_was_cut(text) and 'in destroy_node' in text, text


def test_a_node_that_bounds_its_way_out_is_cut_when_on_stop_hangs(tmp_path):
    script = Path(__file__).with_name('hanging_exit_node.py')
    log = tmp_path / 'node.log'
    began = time.monotonic()
    with open(log, 'w') as out:
        proc = subprocess.Popen([sys.executable, str(script)], stdout=out,
                                stderr=subprocess.STDOUT, env=dict(os.environ))
        code = proc.wait(timeout=60)      # finishes by itself, then hangs in on_stop
    took = time.monotonic() - began
    text = log.read_text()
    assert code == 1, text
    assert took < 30.0, took
    assert teardown_was_cut(text) and 'in on_stop' in text, text
