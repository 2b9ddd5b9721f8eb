"""Writer output is a rosbag2 bag: metadata.yaml v9, ros2 profile, channel metadata, the
rosbag2 record, Statistics, indexes; read back by our reader and by the mcap package's
own reader (messages deserialized by rclpy)."""
import os

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message

from sim_bridge.bag import BagExistsError, BagWriter, decode, open_bag
from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag import schema

from bag_helpers import RELIABLE, float_msgs, odom_msg

N = 300


def write_bag(path, compression='zstd', **kw):
    with BagWriter(path, compression=compression, chunk_size=4096, **kw) as w:
        w.add_topic('/f', 'std_msgs/msg/Float64', [RELIABLE])
        w.add_topic('/r1/odom', 'nav_msgs/msg/Odometry', [RELIABLE, dict(
            RELIABLE, reliability='best_effort')])
        for i, data in enumerate(float_msgs(N)):
            t = 1_000_000_000 + i * 10_000_000
            w.write('/f', data, t, t - 5)
            if i % 3 == 0:
                w.write('/r1/odom', serialize_message(odom_msg(i)), t + 1)
    return w


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_metadata_yaml_version_9_with_counts_and_files(tmp_path, compression):
    w = write_bag(tmp_path / 'run', compression)
    assert sorted(os.listdir(w.path)) == ['metadata.yaml', 'run_0.mcap']
    info = yaml.safe_load((tmp_path / 'run' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == N + N // 3
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {'/f': N, '/r1/odom': N // 3}
    odom = [t['topic_metadata'] for t in info['topics_with_message_count']
            if t['topic_metadata']['name'] == '/r1/odom'][0]
    assert odom['type'] == 'nav_msgs/msg/Odometry' and odom['serialization_format'] == 'cdr'
    assert odom['type_description_hash'] == schema.type_hash('nav_msgs/msg/Odometry')
    assert [q['reliability'] for q in odom['offered_qos_profiles']] == ['reliable', 'best_effort']
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['files'] == [{'path': 'run_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': 1_000_000_000},
                              'duration': {'nanoseconds': (N - 1) * 10_000_000},
                              'message_count': N + N // 3}]
    assert info['starting_time']['nanoseconds_since_epoch'] == 1_000_000_000
    assert info['duration']['nanoseconds'] == (N - 1) * 10_000_000


def test_mcap_records_as_rosbag2_writes_them(tmp_path):
    w = write_bag(tmp_path / 'run')
    with open(w.files[0], 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == N + N // 3
        by_topic = {c.topic: c for c in summary.channels.values()}
        assert summary.statistics.channel_message_counts[by_topic['/f'].id] == N
        assert summary.chunk_indexes and all(ci.message_index_offsets
                                             for ci in summary.chunk_indexes)
        for channel in summary.channels.values():
            s = summary.schemas[channel.schema_id]
            assert channel.message_encoding == 'cdr' and s.encoding == 'ros2msg'
            type_name = {'/f': 'std_msgs/msg/Float64', '/r1/odom': 'nav_msgs/msg/Odometry'}[
                channel.topic]
            assert s.name == type_name
            assert s.data.decode() == schema.schema_text(type_name)
            assert channel.metadata['topic_type_hash'] == schema.type_hash(type_name)
            assert bag_qos.profiles_from_yaml(channel.metadata['offered_qos_profiles'])[0] \
                == bag_qos.normalize(RELIABLE)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        serialized = yaml.safe_load(records['rosbag2']['serialized_metadata'])[
            'rosbag2_bagfile_information']
        assert serialized['message_count'] == N + N // 3
        assert serialized['files'][0]['path'] == 'run_0.mcap'
        assert serialized['version'] == 9


def test_independent_reader_decodes_the_values_written(tmp_path):
    w = write_bag(tmp_path / 'run', 'lz4')
    floats, odoms = [], []
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64
    classes = {'std_msgs/msg/Float64': Float64, 'nav_msgs/msg/Odometry': Odometry}
    with open(w.files[0], 'rb') as f:
        for schema_, channel, message in make_reader(f).iter_messages():
            decoded = deserialize_message(message.data, classes[schema_.name])
            (floats if channel.topic == '/f' else odoms).append((message, decoded))
    assert [d.data for _, d in floats] == [float(i) for i in range(N)]
    assert [m.publish_time for m, _ in floats] == [
        1_000_000_000 + i * 10_000_000 - 5 for i in range(N)]
    assert [d.pose.pose.position.x for _, d in odoms] == [float(i) for i in range(0, N, 3)]
    assert [d.child_frame_id for _, d in odoms] == [f'c{i}' for i in range(0, N, 3)]


def test_our_reader_round_trip(tmp_path):
    w = write_bag(tmp_path / 'run')
    bag = open_bag(w.path)
    assert bag.complete and bag.message_count == N + N // 3
    assert {k: (v.type, v.count) for k, v in bag.topics.items()} == {
        '/f': ('std_msgs/msg/Float64', N), '/r1/odom': ('nav_msgs/msg/Odometry', N // 3)}
    msgs = list(bag.messages(['/r1/odom']))
    assert [decode(m.type_name, m.data).pose.pose.position.x for m in msgs] == [
        float(i) for i in range(0, N, 3)]
    single = open_bag(w.files[0])
    assert single.metadata_yaml is None and single.rosbag2_metadata['ros_distro'] == 'jazzy'
    assert [m.data for m in single.messages()] == [m.data for m in bag.messages()]
    with pytest.raises(KeyError, match='/nope'):
        list(bag.messages('/nope'))


def test_split_by_size_and_duration(tmp_path):
    by_size = write_bag(tmp_path / 'size', max_bag_size=3000)
    by_time = write_bag(tmp_path / 'time', max_bag_duration_ns=1_000_000_000)
    assert len(by_size.files) > 2
    assert len(by_time.files) == 3      # 3 s of messages, 1 s per file
    for w in (by_size, by_time):
        info = yaml.safe_load(open(os.path.join(w.path, 'metadata.yaml')))[
            'rosbag2_bagfile_information']
        assert [f['path'] for f in info['files']] == [os.path.basename(p) for p in w.files]
        assert sum(f['message_count'] for f in info['files']) == N + N // 3
        bag = open_bag(w.path)
        assert [decode('std_msgs/msg/Float64', m.data).data for m in bag.messages('/f')] == [
            float(i) for i in range(N)]
    for f in by_time.files:
        with open(f, 'rb') as handle:
            stats = make_reader(handle).get_summary().statistics
            assert stats.message_end_time - stats.message_start_time < 1_000_000_000


def test_existing_bag_refused_without_overwrite_and_left_unchanged(tmp_path):
    w = write_bag(tmp_path / 'run')
    before = {p: open(p, 'rb').read() for p in w.files}
    with pytest.raises(BagExistsError) as err:
        BagWriter(tmp_path / 'run')
    assert str(tmp_path / 'run') in str(err.value) and 'overwrite' in str(err.value)
    assert {p: open(p, 'rb').read() for p in w.files} == before
    write_bag(tmp_path / 'run', overwrite=True)
    assert open_bag(tmp_path / 'run').message_count == N + N // 3


def test_overwrite_never_deletes_a_directory_that_is_not_a_bag(tmp_path):
    (tmp_path / 'precious').mkdir()
    (tmp_path / 'precious' / 'notes.txt').write_text('keep me')
    with pytest.raises(BagExistsError, match='not a bag directory'):
        BagWriter(tmp_path / 'precious', overwrite=True)
    assert (tmp_path / 'precious' / 'notes.txt').read_text() == 'keep me'


@pytest.mark.parametrize('kwargs,match', [
    ({'compression': 'gzip'}, 'compression'), ({'max_bag_size': -1}, 'max_bag_size'),
    ({'chunk_size': 0}, 'chunk_size'), ({'max_bag_duration_ns': 1.5}, 'max_bag_duration_ns')])
def test_bad_writer_options_rejected_before_touching_disk(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        BagWriter(tmp_path / 'x', **kwargs)
    assert not (tmp_path / 'x').exists()


def test_bad_write_arguments_leave_bag_valid(tmp_path):
    w = BagWriter(tmp_path / 'x')
    w.add_topic('/f', 'std_msgs/msg/Float64')
    data = float_msgs(1)[0]
    with pytest.raises(KeyError, match='/g'):
        w.write('/g', data, 1)
    with pytest.raises(TypeError, match='bytes'):
        w.write('/f', 1.0, 1)
    for bad_time in (-1, float('nan'), 1.0, None):
        with pytest.raises(ValueError, match='log_time_ns'):
            w.write('/f', data, bad_time)
    with pytest.raises(ValueError, match='absolute'):
        w.add_topic('f', 'std_msgs/msg/Float64')
    with pytest.raises(ValueError, match='already has type'):
        w.add_topic('/f', 'std_msgs/msg/Int32')
    w.write('/f', data, 7)
    w.close()
    bag = open_bag(tmp_path / 'x')
    assert bag.message_count == 1 and bag.start_ns == 7


def test_info_text_lists_topics_counts_and_duration(tmp_path, capsys):
    from sim_bridge.bag.info import main
    w = write_bag(tmp_path / 'run')
    assert main([w.path]) == 0
    out = capsys.readouterr().out
    assert 'Messages:          400' in out
    assert f'Duration:          {(N - 1) * 0.01:.9f}s' in out
    assert 'Topic: /r1/odom | Type: nav_msgs/msg/Odometry | Count: 100' in out
    assert 'ROS Distro:        jazzy' in out
    assert main([str(tmp_path / 'missing')]) == 1
    assert 'no such bag' in capsys.readouterr().err
