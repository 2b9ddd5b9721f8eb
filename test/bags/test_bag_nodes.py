"""Integration: real recorder / player / publisher processes on this run's ROS domain."""
import signal
import statistics

import pytest
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from sim_bridge.bag import BagTruncatedError, BagWriter, decode, open_bag, recover_bag

from bag_helpers import (float_msgs, log_text, odom_msg, player_argv, publisher_argv,
                         recorder_argv, stop)

pytestmark = pytest.mark.timeout(60)


def record_known_publisher(procs, out, count, rate, specs, *params):
    rec = procs('recorder', recorder_argv(out, *params))
    pub = procs('publisher', publisher_argv(count, rate, *specs))
    assert pub.wait(timeout=40) == 0, log_text(pub)
    assert stop(rec) == 0, log_text(rec)
    return rec


def test_lossless_at_1000_hz_on_three_topics_and_independent_decode(procs, tmp_path):
    count = 2500                       # 2.5 s at 1000 Hz, three topics: 7500 messages
    specs = ['/a:float64', '/b:float64', '/r1/odom:odom']
    record_known_publisher(procs, tmp_path / 'bag', count, 1000, specs,
                           "topics:=['/a','/b','/r1/odom']")
    bag = open_bag(tmp_path / 'bag')
    assert bag.complete
    assert {t: i.count for t, i in bag.topics.items()} == {'/a': count, '/b': count,
                                                           '/r1/odom': count}
    assert [decode(m.type_name, m.data).data for m in bag.messages('/a')] == [
        float(i) for i in range(count)]
    # independent reader: the mcap package's own reader (its indexes and summary), each
    # message deserialized by rclpy into the class its schema names
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64
    classes = {'std_msgs/msg/Float64': Float64, 'nav_msgs/msg/Odometry': Odometry}
    seen = {'/a': [], '/b': [], '/r1/odom': []}
    with open(bag.files[0].path, 'rb') as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            seen[channel.topic].append(deserialize_message(message.data,
                                                           classes[schema.name]))
        assert reader.get_summary().statistics.message_count == 3 * count
    assert [m.data for m in seen['/b']] == [float(i) for i in range(count)]
    odom = seen['/r1/odom']
    expected = [odom_msg(i) for i in range(count)]
    assert [(m.pose.pose.position.x, m.twist.twist.angular.z, m.child_frame_id,
             m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) for m in odom] == [
        (e.pose.pose.position.x, e.twist.twist.angular.z, e.child_frame_id,
         e.header.stamp.sec, e.header.stamp.nanosec, e.header.frame_id) for e in expected]


def test_record_play_record_is_byte_identical(procs, tmp_path):
    specs = ['/a:float64', '/r1/odom:odom']
    record_known_publisher(procs, tmp_path / 'first', 300, 200, specs,
                           "topics:=['/a','/r1/odom']")
    rec = procs('recorder2', recorder_argv(tmp_path / 'second',
                                           "topics:=['/a','/r1/odom']"))
    play = procs('player', player_argv(tmp_path / 'first', 'wait_for_subscribers:=1',
                                       'rate:=2.0'))
    assert play.wait(timeout=30) == 0, log_text(play)
    assert stop(rec, signal.SIGTERM) == 0, log_text(rec)       # SIGTERM finalizes too
    first, second = open_bag(tmp_path / 'first'), open_bag(tmp_path / 'second')
    assert second.complete
    assert {t: (i.type, i.count) for t, i in first.topics.items()} == \
        {t: (i.type, i.count) for t, i in second.topics.items()} == {
            '/a': ('std_msgs/msg/Float64', 300), '/r1/odom': ('nav_msgs/msg/Odometry', 300)}
    for topic in first.topics:
        assert [m.data for m in first.messages(topic)] == [m.data for m in second.messages(topic)]
    assert second.topics['/a'].qos[0]['reliability'] == 'reliable'


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_playback_keeps_relative_timing(procs, tmp_path, rate):
    gaps_ns = [50_000_000, 150_000_000] * 8          # 16 gaps, 1.6 s of bag time
    with BagWriter(tmp_path / 'src') as w:
        w.add_topic('/t', 'std_msgs/msg/Float64')
        t = 5_000_000_000
        for i, data in enumerate(float_msgs(len(gaps_ns) + 1)):
            w.write('/t', data, t)
            t += gaps_ns[i] if i < len(gaps_ns) else 0
    rec = procs('recorder', recorder_argv(tmp_path / 'out', "topics:=['/t']"))
    play = procs('player', player_argv(tmp_path / 'src', 'wait_for_subscribers:=1',
                                       f'rate:={rate}'))
    assert play.wait(timeout=30) == 0, log_text(play)
    assert stop(rec) == 0
    times = [m.log_time_ns for m in open_bag(tmp_path / 'out').messages('/t')]
    assert len(times) == len(gaps_ns) + 1
    got = [b - a for a, b in zip(times, times[1:])]
    errors = [g - e / rate for g, e in zip(got, gaps_ns)]
    # tolerant (loaded machine): median error under 10 ms, total within 10 %
    assert abs(statistics.median(errors)) < 10e6, got
    assert abs((times[-1] - times[0]) - sum(gaps_ns) / rate) < 0.1 * sum(gaps_ns) / rate
    short, long_ = got[0::2], got[1::2]
    assert statistics.median(long_) > 2 * statistics.median(short)   # pattern preserved


def test_kill_9_then_recover_keeps_every_flushed_message(procs, tmp_path):
    rec = procs('recorder', recorder_argv(tmp_path / 'bag', "topics:=['/a']",
                                          'flush_period:=0.2'))
    pub = procs('publisher', publisher_argv(600, 300, '/a:float64'))
    assert pub.wait(timeout=40) == 0, log_text(pub)
    import time
    time.sleep(1.0)                     # > flush_period: everything received is on disk
    rec.send_signal(signal.SIGKILL)
    rec.wait(timeout=10)
    with pytest.raises(BagTruncatedError, match='bag_0.mcap'):
        open_bag(tmp_path / 'bag')
    partial = open_bag(tmp_path / 'bag', allow_truncated=True)
    assert [decode(m.type_name, m.data).data for m in partial.messages()] == [
        float(i) for i in range(600)]
    recover_bag(tmp_path / 'bag', tmp_path / 'fixed')
    fixed = open_bag(tmp_path / 'fixed')
    assert fixed.complete and fixed.topics['/a'].count == 600


def test_player_clock_and_no_double_clock(procs, tmp_path):
    with BagWriter(tmp_path / 'src') as w:
        w.add_topic('/t', 'std_msgs/msg/Float64')
        for i, data in enumerate(float_msgs(11)):
            w.write('/t', data, 7_000_000_000 + i * 100_000_000)
    rec = procs('recorder', recorder_argv(tmp_path / 'out', "topics:=['/t','/clock']"))
    play = procs('player', player_argv(tmp_path / 'src', 'wait_for_subscribers:=1',
                                       'clock:=true', 'clock_frequency:=50.0'))
    assert play.wait(timeout=30) == 0, log_text(play)
    # the re-recorded bag holds /clock: playing it with clock:=true must not add a second one
    rec2 = procs('recorder2', recorder_argv(tmp_path / 'again', "topics:=['/t','/clock']"))
    assert stop(rec) == 0
    out = open_bag(tmp_path / 'out')
    clocks = [decode(m.type_name, m.data).clock for m in out.messages('/clock')]
    ns = [c.sec * 1_000_000_000 + c.nanosec for c in clocks]
    assert 30 <= len(ns) <= 70                 # ~1 s at 50 Hz
    assert ns == sorted(ns) and 7e9 <= ns[0] and ns[-1] <= 8e9
    # wait_for_subscribers counts the /clock it generates: the recorder heard it from the start
    assert ns[0] < 7e9 + 100_000_000, ns[:3]
    play2 = procs('player2', player_argv(tmp_path / 'out', 'wait_for_subscribers:=1',
                                         'clock:=true'))
    assert play2.wait(timeout=30) == 0, log_text(play2)
    assert 'not generating one' in log_text(play2)
    assert stop(rec2) == 0
    again = open_bag(tmp_path / 'again')
    assert again.topics['/clock'].count == out.topics['/clock'].count


def test_recorder_refuses_existing_bag_dir(procs, tmp_path):
    with BagWriter(tmp_path / 'bag') as w:
        w.add_topic('/t', 'std_msgs/msg/Float64')
        w.write('/t', float_msgs(1)[0], 1)
    before = open(w.files[0], 'rb').read()
    rec = procs('recorder', recorder_argv(tmp_path / 'bag'))
    assert rec.wait(timeout=20) == 2
    assert f'invalid configuration: {tmp_path / "bag"}: output bag already exists' \
        in log_text(rec)
    assert 'Traceback' not in log_text(rec)
    assert open(w.files[0], 'rb').read() == before


@pytest.mark.parametrize('params,text', [
    (["include_regex:=a("], "include_regex: 'a(' is not a valid regular expression"),
    (["topics:=['/a','b']"], "topics: topics must be absolute names, got ['b']"),
    (['compression:=bz2'], 'compression: must be one of'),
    (['queue_depth:=0'], 'queue_depth: must be in [1, 1e+06], got 0')])
def test_recorder_bad_parameter_exits_2_naming_it(procs, tmp_path, params, text):
    rec = procs('recorder', recorder_argv(tmp_path / 'bag', *params))
    assert rec.wait(timeout=20) == 2
    log = log_text(rec)
    assert f'invalid configuration: {text}' in log and 'Traceback' not in log
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize('params,text', [
    (["bag:=/nonexistent/bag"], '/nonexistent/bag: no such bag'),
    (['rate:=0.0'], 'rate: must be in [0.001, 1000], got 0'),
    (["remap:=['/a=/b']"], "remap: remap rule '/a=/b' must have the form"),
    (["bag:=''"], 'bag: parameter is required'),
    (["topics:=['/zzz']"], "['/zzz'] not in bag")])
def test_player_bad_input_exits_2_with_reason(procs, tmp_path, params, text):
    with BagWriter(tmp_path / 'bag') as w:
        w.add_topic('/t', 'std_msgs/msg/Float64')
        w.write('/t', float_msgs(1)[0], 1)
    play = procs('player', player_argv(tmp_path / 'bag', *params))
    assert play.wait(timeout=20) == 2
    log = log_text(play)
    assert 'invalid configuration: ' in log and text in log and 'Traceback' not in log


def test_player_unknown_type_exits_2_naming_it(procs, tmp_path):
    import io
    from mcap.writer import Writer
    buf = io.BytesIO()
    w = Writer(buf)
    w.start(profile='ros2')
    sid = w.register_schema('nope_msgs/msg/Thing', 'ros2msg', b'float64 data')
    w.add_message(w.register_channel('/x', 'cdr', sid), 1, float_msgs(1)[0], 1)
    w.finish()
    (tmp_path / 'u.mcap').write_bytes(buf.getvalue())
    play = procs('player', player_argv(tmp_path / 'u.mcap'))
    assert play.wait(timeout=20) == 2
    assert "invalid configuration: unknown message type 'nope_msgs/msg/Thing'" \
        in log_text(play)


def test_kill_9_mid_stream_leaves_a_recoverable_exact_prefix(procs, tmp_path):
    import time
    rec = procs('recorder', recorder_argv(tmp_path / 'bag', "topics:=['/a']",
                                          'flush_period:=0.1', 'chunk_size:=2048'))
    pub = procs('publisher', publisher_argv(3000, 500, '/a:float64'))
    deadline = time.monotonic() + 30
    while 'recording /a' not in log_text(rec) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(2.0)                     # about 1000 of the 3000 messages published
    rec.send_signal(signal.SIGKILL)
    rec.wait(timeout=10)
    pub.kill()
    partial = open_bag(tmp_path / 'bag', allow_truncated=True)
    got = [decode(m.type_name, m.data).data for m in partial.messages()]
    assert 0 < len(got) < 3000
    assert got == [float(i) for i in range(len(got))]      # nothing lost before the cut
    recover_bag(tmp_path / 'bag', tmp_path / 'fixed')
    assert open_bag(tmp_path / 'fixed').topics['/a'].count == len(got)
