"""Integration: player options (start_offset, topics, remap, loop), recording under sim
time, and the nodes' parameter validation, with real processes."""
import signal
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from sim_bridge.bag import BagWriter, decode, open_bag

from bag_helpers import float_msgs, log_text, player_argv, recorder_argv, stop

pytestmark = pytest.mark.timeout(60)
T0 = 3_000_000_000_000      # bag start [ns] (50 min), far from the wall clock


def float_bag(path, topics=('/t',), n=11, step_ns=100_000_000):
    with BagWriter(path) as w:
        for topic in topics:
            w.add_topic(topic, 'std_msgs/msg/Float64')
        for i, data in enumerate(float_msgs(n)):
            for topic in topics:
                w.write(topic, data, T0 + i * step_ns)


def floats(bag, topic):
    return [decode(m.type_name, m.data).data for m in bag.messages(topic)]


def test_start_offset_topic_filter_and_remap(procs, tmp_path):
    float_bag(tmp_path / 'src', topics=('/t', '/other'))
    rec = procs('recorder', recorder_argv(tmp_path / 'out', "topics:=['/u','/t','/other']"))
    play = procs('player', player_argv(tmp_path / 'src', 'wait_for_subscribers:=1',
                                       'start_offset:=0.5', "topics:=['/t']",
                                       "remap:=['/t:=/u']"))
    assert play.wait(timeout=30) == 0, log_text(play)
    assert stop(rec) == 0
    out = open_bag(tmp_path / 'out')
    assert set(out.topics) == {'/u'}
    assert floats(out, '/u') == [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]


def test_loop_repeats_until_sigint_then_exits_0(procs, tmp_path):
    float_bag(tmp_path / 'src', n=5, step_ns=50_000_000)        # 0.2 s per pass
    rec = procs('recorder', recorder_argv(tmp_path / 'out', "topics:=['/t']"))
    play = procs('player', player_argv(tmp_path / 'src', 'wait_for_subscribers:=1',
                                       'loop:=true'))
    deadline = time.monotonic() + 30
    while 'recording /t' not in log_text(rec) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    assert play.poll() is None                   # still looping
    assert stop(play) == 0, log_text(play)
    assert stop(rec) == 0
    got = floats(open_bag(tmp_path / 'out'), '/t')
    assert len(got) >= 15                        # at least three passes
    assert got[:10] == [0.0, 1.0, 2.0, 3.0, 4.0] * 2


def test_recording_under_sim_time_stamps_with_the_bag_clock(procs, tmp_path):
    float_bag(tmp_path / 'src')
    rec = procs('recorder', recorder_argv(tmp_path / 'out', "topics:=['/t']",
                                          'use_sim_time:=true'))
    play = procs('player', player_argv(tmp_path / 'src', 'wait_for_subscribers:=1',
                                       'clock:=true', 'clock_frequency:=200.0'))
    assert play.wait(timeout=30) == 0, log_text(play)
    assert stop(rec) == 0
    out = open_bag(tmp_path / 'out')
    times = [m.log_time_ns for m in out.messages('/t')]
    assert floats(out, '/t') == [float(i) for i in range(11)]
    # sim time from the played /clock: within the bag's span (clock lags <= 1 period)
    assert times == sorted(times)
    assert T0 - 1 <= times[0] and times[-1] <= T0 + 1_000_000_000
    assert times[-1] - times[0] > 0.8e9


@pytest.mark.parametrize('argv_of,name', [
    (lambda tmp: recorder_argv(tmp / 'out'), 'recorder'),
    (lambda tmp: player_argv(tmp / 'src', 'loop:=true'), 'player')])
def test_parameter_changes_are_rejected_with_a_reason(procs, tmp_path, argv_of, name):
    float_bag(tmp_path / 'src')
    node_proc = procs(name, argv_of(tmp_path))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('param_probe', context=context)
        client = AsyncParameterClient(node, name)
        assert client.wait_for_services(timeout_sec=20.0)
        param = 'compression' if name == 'recorder' else 'rate'
        value = 'lz4' if name == 'recorder' else 3.0
        future = client.set_parameters([Parameter(param, value=value)])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        result = future.result().results[0]
        assert not result.successful
        assert result.reason.startswith(f'Trying to set a read-only parameter: {param}')
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert stop(node_proc, signal.SIGINT) == 0
