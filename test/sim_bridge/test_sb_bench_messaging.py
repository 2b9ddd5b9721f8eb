"""The messaging-floor benchmark runs and steps (its rate is reported, never asserted)."""
import pytest

from sim_bridge.tools import bench_messaging

pytestmark = pytest.mark.integration


def test_the_stand_in_graph_steps_in_lockstep():
    result = bench_messaging.measure(2, seconds=1.0)
    assert result['robots'] == 2 and result['steps_per_s'] > 0.0
    assert result['rtf'] == pytest.approx(result['steps_per_s'] * 0.025)


def test_the_stand_in_graph_steps_with_one_process_per_node():
    result = bench_messaging.measure(2, seconds=1.0, hosting='node')
    assert result['processes'] == 7 and result['steps_per_s'] > 0.0
    # the start-up floor: from starting the six relays' processes until every chain was
    # connected, so at least the start of a Python process (and within the 120 s limit)
    assert 0.05 < result['startup_s'] < 120.0
