"""Every bad input gives a clear error naming the file and the problem; nothing is changed."""
import io
import os
import shutil

import pytest
from mcap.writer import Writer

from sim_bridge.bag import (BagFormatError, BagNotFoundError, BagProfileError,
                            BagTruncatedError, BagWriter, UnknownMessageTypeError, decode,
                            open_bag, recover_bag)
from sim_bridge.bag.reader import message_class

from bag_helpers import float_msgs

N = 400


def write_floats(path, n=N, chunk_size=2048):
    with BagWriter(path, chunk_size=chunk_size, compression='none') as w:
        w.add_topic('/f', 'std_msgs/msg/Float64')
        for i, data in enumerate(float_msgs(n)):
            w.write('/f', data, 10 + i)
    return w.files[0]


def values(bag):
    return [decode(m.type_name, m.data).data for m in bag.messages()]


def test_missing_paths(tmp_path):
    with pytest.raises(BagNotFoundError, match=str(tmp_path / 'nothing')):
        open_bag(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagNotFoundError, match='no .mcap file'):
        open_bag(tmp_path / 'empty')
    path = write_floats(tmp_path / 'b')
    os.remove(path)
    with pytest.raises(BagNotFoundError, match='b_0.mcap: listed in .*metadata.yaml but missing'):
        open_bag(tmp_path / 'b')


@pytest.mark.parametrize('keep_fraction', [0.3, 0.6, 0.97])
def test_truncated_file_is_an_error_and_a_readable_prefix(tmp_path, keep_fraction):
    path = write_floats(tmp_path / 'b')
    data = open(path, 'rb').read()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * keep_fraction)])
    with pytest.raises(BagTruncatedError) as err:
        open_bag(cut)
    assert str(cut) in str(err.value) and 'truncated' in str(err.value)
    partial = open_bag(cut, allow_truncated=True)
    assert not partial.complete
    got = values(partial)
    assert got == [float(i) for i in range(len(got))]          # an exact prefix
    assert len(got) >= int(N * keep_fraction) - 100    # loses about one 2 KiB chunk (~48)
    meta = recover_bag(cut, tmp_path / 'recovered')
    fixed = open_bag(tmp_path / 'recovered')
    assert fixed.complete and values(fixed) == got and meta['message_count'] == len(got)
    assert cut.read_bytes() == data[:int(len(data) * keep_fraction)]   # source untouched


def test_file_cut_before_any_chunk_has_no_messages(tmp_path):
    data = open(write_floats(tmp_path / 'b'), 'rb').read()
    (tmp_path / 'head.mcap').write_bytes(data[:40])
    assert open_bag(tmp_path / 'head.mcap', allow_truncated=True).message_count == 0


def test_corrupt_chunk_bytes_fail_the_crc(tmp_path):
    path = write_floats(tmp_path / 'b')
    data = bytearray(open(path, 'rb').read())
    data[len(data) // 3] ^= 0xFF
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    with pytest.raises(BagFormatError) as err:
        open_bag(bad)
    assert str(bad) in str(err.value) and ('corrupt' in str(err.value))


def test_not_an_mcap_file(tmp_path):
    bad = tmp_path / 'x.mcap'
    bad.write_bytes(b'this is not an mcap file at all')
    with pytest.raises(BagFormatError, match='not an MCAP file: bad magic'):
        open_bag(bad)


def test_corrupt_metadata_yaml(tmp_path):
    write_floats(tmp_path / 'b')
    (tmp_path / 'b' / 'metadata.yaml').write_text('just: [a, list')
    with pytest.raises(BagFormatError, match='metadata.yaml: not a rosbag2 metadata.yaml'):
        open_bag(tmp_path / 'b')


def test_non_ros2_profile_and_encodings(tmp_path):
    def mcap(profile, schema_encoding, message_encoding):
        buf = io.BytesIO()
        w = Writer(buf)
        w.start(profile=profile)
        sid = w.register_schema('std_msgs/msg/Float64', schema_encoding, b'float64 data')
        cid = w.register_channel('/f', message_encoding, sid)
        w.add_message(cid, 1, float_msgs(1)[0], 1)
        w.finish()
        return buf.getvalue()
    cases = [('', 'ros2msg', 'cdr', "profile is ''"),
             ('ros1', 'ros1msg', 'ros1', "profile is 'ros1'"),
             ('ros2', 'jsonschema', 'cdr', "encoding 'jsonschema', not one of"),
             ('ros2', 'ros2msg', 'json', "message encoding 'json'")]
    for i, (profile, se, me, text) in enumerate(cases):
        path = tmp_path / f'p{i}.mcap'
        path.write_bytes(mcap(profile, se, me))
        with pytest.raises(BagProfileError) as err:
            open_bag(path)
        assert str(path) in str(err.value) and text in str(err.value)


def test_unknown_message_type(tmp_path):
    with BagWriter(tmp_path / 'w') as w:
        with pytest.raises(UnknownMessageTypeError, match='nope_msgs'):
            w.add_topic('/x', 'nope_msgs/msg/Thing')
    # a bag (e.g. from another machine) holding a type not installed here
    with BagWriter(tmp_path / 'u') as w:
        w.add_topic('/x', 'std_msgs/msg/Float64', schema_text='float64 data')
        w.write('/x', float_msgs(1)[0], 5)
    bag = open_bag(tmp_path / 'u')
    message = next(bag.messages())
    with pytest.raises(UnknownMessageTypeError, match='nope_msgs/msg/Thing'):
        decode('nope_msgs/msg/Thing', message.data)
    with pytest.raises(UnknownMessageTypeError, match='std_msgs/msg/Nope'):
        message_class('std_msgs/msg/Nope')


def test_recover_refuses_existing_destination(tmp_path):
    src = write_floats(tmp_path / 'b')
    shutil.copytree(tmp_path / 'b', tmp_path / 'c')
    with pytest.raises(FileExistsError, match='already exists'):
        recover_bag(src, tmp_path / 'c')
    assert open_bag(tmp_path / 'c').message_count == N


def test_unchunked_file_like_rosbag2_fastwrite_reads_and_recovers(tmp_path):
    buf = io.BytesIO()
    w = Writer(buf, use_chunking=False)
    w.start(profile='ros2')
    sid = w.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data\n')
    cid = w.register_channel('/f', 'cdr', sid)
    for i, data in enumerate(float_msgs(50)):
        w.add_message(cid, 100 + i, data, 100 + i)
    w.finish()
    whole = tmp_path / 'fast.mcap'
    whole.write_bytes(buf.getvalue())
    assert values(open_bag(whole)) == [float(i) for i in range(50)]
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(buf.getvalue()[:len(buf.getvalue()) // 2])
    got = values(open_bag(cut, allow_truncated=True))
    assert 10 < len(got) < 50 and got == [float(i) for i in range(len(got))]
