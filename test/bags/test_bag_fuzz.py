"""Corrupt bags never give a traceback: a seeded fuzz of every command, recovery exactness,
and what a missing or disagreeing metadata.yaml does.

The fuzz (sim_bridge.tools.fuzz_bags) runs the commands' own main() in this process, on a
small synthetic run-like bag: bag_info (and --recover), the player node, plot_bag and
replay_check. replay_check's node part (starting controllers and feeding them steps) is
replaced by one that answers with the recorded messages, and plot_bag draws no figures:
everything that reads the bag runs as it is (a replay of a real run is tested in
test_bag_replay_regression.py, the figures in test/plots). scripts/fuzz_bags.sh runs the
same fuzz on the real scripts and a recorded run.
"""
import contextlib
import ctypes
import io
import math
import os
import random
import sys
import tempfile
import time
import traceback
from pathlib import Path

import pytest
import yaml
from mcap.stream_reader import breakup_chunk
from mcap.records import Chunk, Message
from mcap.data_stream import ReadDataStream

from sim_bridge.bag import (BagFormatError, BagNotFoundError, BagWriter, open_bag,
                            recover_bag)
from sim_bridge.tools import fuzz_bags
from sim_bridge.tools.fuzz_bags import Command, RunResult, KINDS, fuzz, mcap_layout

SEED = 20240611
STEP_NS = 25_000_000


def _header(msg, t_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def write_run_like_bag(path, steps=40):
    """A lockstep-run-like bag: /clock and, per robot, odom, joint_states, cmd_vel,
    formation_error, load_mass; zstd chunks of ~2 KiB as the recorder writes them."""
    from geometry_msgs.msg import TwistStamped, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String
    topics = {'/clock': 'rosgraph_msgs/msg/Clock', '/r2/formation_leader': 'std_msgs/msg/String'}
    for r in ('r1', 'r2'):
        topics.update({f'/{r}/odom': 'nav_msgs/msg/Odometry',
                       f'/{r}/joint_states': 'sensor_msgs/msg/JointState',
                       f'/{r}/cmd_vel': 'geometry_msgs/msg/TwistStamped',
                       f'/{r}/formation_error': 'geometry_msgs/msg/Vector3Stamped',
                       f'/{r}/load_mass': 'std_msgs/msg/Float64'})
    with BagWriter(path, chunk_size=2048) as w:
        for name, type_name in topics.items():
            w.add_topic(name, type_name)
        w.write('/r2/formation_leader', serialize_message(String(data='r1')), 1)
        for k in range(steps):
            t = k * STEP_NS
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(t, 1_000_000_000)
            w.write('/clock', serialize_message(clock), t + 1)
            for i, r in enumerate(('r1', 'r2')):
                odom = _header(Odometry(), t)
                odom.pose.pose.position.x = 0.1 * k - 5.0 * i
                odom.pose.pose.orientation.w = 1.0
                joints = _header(JointState(), t)
                joints.name, joints.position, joints.velocity = \
                    ['rear_wheel', 'steering'], [0.0, 0.01 * k], [float(k), 0.0]
                cmd = _header(TwistStamped(), t)
                cmd.twist.linear.x = 1.0 + 0.01 * k
                error = _header(Vector3Stamped(), t)
                error.vector.x, error.vector.y = 5.0 * math.exp(-0.1 * k) * i, 0.5 * i
                for name, msg in (('odom', odom), ('joint_states', joints), ('cmd_vel', cmd),
                                  ('formation_error', error),
                                  ('load_mass', Float64(data=100.0))):
                    w.write(f'/{r}/{name}', serialize_message(msg), t + 2 + i)
    return Path(path)


@pytest.fixture(scope='module')
def valid_bag(tmp_path_factory):
    return write_run_like_bag(tmp_path_factory.mktemp('valid') / 'bag')


# ------------------------------------------------------------------ in-process commands
@contextlib.contextmanager
def _captured():
    """All output of the block, Python's and C's (rcutils logs to fd 2), as one text."""
    libc = ctypes.CDLL(None)
    buffer = io.StringIO()
    with tempfile.TemporaryFile() as sink:
        sys.stdout.flush(), sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(sink.fileno(), 1), os.dup2(sink.fileno(), 2)
        result = {}
        try:
            with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(buffer):
                yield result
        finally:
            libc.fflush(None)
            os.dup2(saved[0], 1), os.dup2(saved[1], 2)
            os.close(saved[0]), os.close(saved[1])
            sink.seek(0)
            result['text'] = buffer.getvalue() + sink.read().decode('utf-8', 'replace')


def in_process(main, argv_of):
    """Command.run calling main(argv) here; an escaping exception is a traceback."""
    def run(bag, out, timeout):
        start = time.monotonic()
        with _captured() as captured:
            try:
                code = main([str(a) for a in argv_of(bag, out)])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
            except BaseException:  # noqa: BLE001 - the crash the fuzz looks for
                traceback.print_exc()
                code = 1
        return RunResult(code, captured['text'], time.monotonic() - start)
    return run


class _EchoSession:
    """Stands in for the replay's node part: 'answers' with the recorded messages."""

    def __init__(self, plan, *args, **kwargs):
        self.harness = type('Harness', (), {})()
        self.harness.produced = {t: dict(by) for t, by in plan.run.outputs.items()}
        self.notes, self.restarts = [], 0

    def __getattr__(self, name):
        return lambda *args, **kwargs: None


def in_process_commands(monkeypatch, repo_root):
    import matplotlib
    matplotlib.use('Agg')
    from sim_bridge.analysis import plot_cli
    from sim_bridge.bag import info
    from sim_bridge.bag_nodes import player
    from sim_bridge.run import replay
    monkeypatch.setattr(replay, '_ReplaySession', _EchoSession)
    for name in ('formation_paths', 'position_errors', 'angle_errors', 'inner_loop_tracking',
                 'identified_parameters', 'load_masses'):     # drawing reads no bag
        monkeypatch.setattr(plot_cli.figures, name, lambda *args, **kwargs: None)
    monkeypatch.setenv('REPO_ROOT', str(repo_root))
    e = fuzz_bags
    return {
        'bag_info': Command('bag_info', in_process(info.main, lambda b, o: [b]), 1,
                            e._messages_line),
        'recover': Command('recover', in_process(
            info.main, lambda b, o: [b, '--recover', o / 'recovered']), 1, e._recovered),
        'play_bag': Command('play_bag', in_process(
            player.main, lambda b, o: ['player', '--ros-args', '-p', f'bag:={b}', '-p',
                                       'rate:=100.0']), 2, e._played),
        'plot_bag': Command('plot_bag', in_process(
            plot_cli.main, lambda b, o: [b, '--out', o / 'plot']), 2, e._metrics),
        'replay_check': Command('replay_check', in_process(
            replay.main, lambda b, o: [b, '--scenario', 'quick', '--quiet']), 2,
            e._replay_verdict),
    }


def test_seeded_fuzz_of_every_kind_and_command_never_crashes(valid_bag, tmp_path,
                                                            monkeypatch, repo_root):
    commands = in_process_commands(monkeypatch, repo_root)
    report = fuzz(valid_bag, commands, tmp_path, list(KINDS), count=1, seed=SEED,
                  timeout=60, time_limit=120)
    assert not report.baseline_failures
    assert report.not_run == 0
    assert not report.crashes, '\n'.join(f'{o.command} {o.kind} ({o.target}): {o.reason}'
                                          for o in report.crashes)
    verdicts = {(o.command, o.kind): o.verdict for o in report.outcomes}
    assert len(verdicts) == len(KINDS) * len(commands)
    # pinned: a cut bag is summarized (bag_info) and recovered, refused by the others
    for kind in ('truncate-chunk', 'truncate-before-footer'):
        assert verdicts['bag_info', kind] == verdicts['recover', kind] == 'recovered'
        for name in ('play_bag', 'plot_bag', 'replay_check'):
            assert verdicts[name, kind] == 'clear error'
    for name in commands:          # the .mcap is the record: a bad index is read around
        assert verdicts[name, 'metadata-missing'] == 'recovered'
        assert verdicts[name, 'metadata-counts'] == 'recovered'
        assert verdicts[name, 'missing-path'] == 'clear error'
        assert verdicts[name, 'not-a-bag'] == 'clear error'
        assert verdicts[name, 'empty-mcap'] == 'clear error'


def test_outcome_rules():
    """The classifier's rules on made-up results (pure)."""
    target = fuzz_bags.Target(Path('/x/bag'), 'test')
    cmd = Command('bag_info', None, 1, fuzz_bags._messages_line)

    def verdict(code, text, changed=False):
        return fuzz_bags.classify(cmd, 'k', target, RunResult(code, text), 10, changed,
                                  Path('/nowhere')).verdict
    assert verdict(1, 'bag_info: /x/bag/bag_0.mcap: corrupt chunk') == 'clear error'
    assert verdict(1, 'bag_info: something failed') == 'crash'          # names no file
    assert verdict(2, 'bag_info: /x/bag: wrong code') == 'crash'
    assert verdict(1, 'Traceback (most recent call last):\n  ...\nKeyError: 1') == 'crash'
    assert verdict(None, '') == 'crash'                                 # timed out
    assert verdict(0, 'Messages:          10') == 'recovered'           # same as valid
    assert verdict(0, 'Messages:          4') == 'crash'                # silently fewer
    assert verdict(0, 'Messages:          4\nwarning: truncated') == 'recovered'
    assert verdict(0, 'Messages:          12\nwarning: truncated') == 'crash'   # more?
    assert verdict(0, 'Messages:          10', changed=True) == 'crash'


# ------------------------------------------------------------------ recovery exactness
def _chunk_message_counts(data):
    """[(chunk end offset, messages in it)] of a valid .mcap's bytes."""
    layout = mcap_layout(data)
    counts = []
    for start, end in layout.chunks:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[start + 9:end])))
        counts.append((end, sum(isinstance(r, Message) for r in breakup_chunk(chunk))))
    return counts


def _messages(bag):
    return [(m.topic, m.log_time_ns, m.publish_time_ns, bytes(m.data)) for m in bag.messages()]


def test_recovering_a_cut_bag_gives_exactly_the_messages_before_the_cut(valid_bag, tmp_path):
    source = valid_bag / 'bag_0.mcap'
    data = source.read_bytes()
    original = _messages(open_bag(valid_bag))
    chunks = _chunk_message_counts(data)
    assert len(chunks) >= 4
    rng = random.Random(SEED)
    cuts = [chunks[1][0], chunks[2][0] - 1] + [rng.randrange(9, len(data)) for _ in range(8)]
    for i, cut in enumerate(cuts):
        bag = tmp_path / f'cut{i}'
        bag.mkdir()
        (bag / 'bag_0.mcap').write_bytes(data[:cut])      # as a killed recorder leaves it
        expected = sum(n for end, n in chunks if end <= cut)
        meta = recover_bag(bag, tmp_path / f'fixed{i}')
        fixed = open_bag(tmp_path / f'fixed{i}')
        assert fixed.complete and meta['message_count'] == expected, cut
        assert _messages(fixed) == original[:expected], cut          # bytes equal, in order
        assert (bag / 'bag_0.mcap').read_bytes() == data[:cut]       # source untouched
        assert meta['skipped'] and 'truncated' in meta['skipped'][-1][1]


def test_bag_info_summarizes_a_cut_bag_and_names_the_recovery(valid_bag, tmp_path, capsys):
    from sim_bridge.bag.info import main
    data = (valid_bag / 'bag_0.mcap').read_bytes()
    (tmp_path / 'cut').mkdir()
    (tmp_path / 'cut' / 'bag_0.mcap').write_bytes(data[:len(data) // 2])
    assert main([str(tmp_path / 'cut')]) == 0
    out, err = capsys.readouterr()
    assert 'Complete:          NO (truncated' in out
    assert f'scripts/bag_info.sh {tmp_path / "cut"} --recover NEW_BAG' in err
    assert 'no metadata.yaml' in err                 # a killed recorder writes none
    assert main([str(tmp_path / 'cut'), '--recover', str(tmp_path / 'new')]) == 0
    out, err = capsys.readouterr()
    assert out.startswith('recovered ') and 'skipped: ' in out and err == ''


def test_a_damaged_chunk_is_an_error_and_recovery_skips_only_it(valid_bag, tmp_path, capsys):
    from sim_bridge.bag.info import main
    data = bytearray((valid_bag / 'bag_0.mcap').read_bytes())
    chunks = _chunk_message_counts(bytes(data))
    start = mcap_layout(bytes(data)).chunks[2][0]
    data[start + 60] ^= 0x5A                              # inside the third chunk's data
    (tmp_path / 'bad').mkdir()
    (tmp_path / 'bad' / 'bag_0.mcap').write_bytes(bytes(data))
    with pytest.raises(BagFormatError, match=f'corrupt chunk at byte {start}.*--recover'):
        open_bag(tmp_path / 'bad')
    assert main([str(tmp_path / 'bad')]) == 1
    assert f'corrupt chunk at byte {start}' in capsys.readouterr().err
    meta = recover_bag(tmp_path / 'bad', tmp_path / 'fixed')
    original = _messages(open_bag(valid_bag))
    before = sum(n for _, n in chunks[:2])
    kept = original[:before] + original[before + chunks[2][1]:]
    assert _messages(open_bag(tmp_path / 'fixed')) == kept
    assert [text.split(':')[0] for _, text in meta['skipped']] == [
        f'corrupt chunk at byte {start}']


# ------------------------------------------------------------------ metadata.yaml
def _with_metadata(valid_bag, tmp_path, edit):
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(valid_bag, bag)
    path = bag / 'metadata.yaml'
    document = yaml.safe_load(path.read_text())
    result = edit(document['rosbag2_bagfile_information'])
    path.write_text(result if isinstance(result, str) else yaml.safe_dump(document))
    return bag


def test_metadata_yaml_that_disagrees_is_reported_and_the_files_are_read(valid_bag, tmp_path):
    """The .mcap files are the record, metadata.yaml their index: a disagreement is a
    warning naming what differs, and what is read is the files' content."""
    original = _messages(open_bag(valid_bag))

    def counts(info):
        info['topics_with_message_count'][0]['message_count'] += 5

    def drop(info):
        info['topics_with_message_count'].pop()

    def extra(info):
        info['topics_with_message_count'].append(
            {'topic_metadata': {'name': '/ghost', 'type': 'std_msgs/msg/Float64'},
             'message_count': 3})

    def wrong_type(info):
        info['topics_with_message_count'][0]['topic_metadata']['type'] = 'std_msgs/msg/String'

    def newer(info):
        info['version'] = 99
    cases = {'counts': (counts, 'message counts differ: /clock has 40, listed 45'),
             'drop': (drop, 'topics in the files but not listed: /r2/load_mass'),
             'extra': (extra, 'listed topics the files do not have: /ghost'),
             'type': (wrong_type, "/clock is rosgraph_msgs/msg/Clock, listed as "
                                  "'std_msgs/msg/String'"),
             'version': (newer, 'version 99 is newer than 9')}
    assert open_bag(valid_bag).warnings == []
    for name, (edit, text) in cases.items():
        bag = _with_metadata(valid_bag, tmp_path / name, edit)
        reader = open_bag(bag)
        assert len(reader.warnings) == 1 and text in reader.warnings[0], reader.warnings
        assert f'{bag}/metadata.yaml disagrees with the .mcap files' in reader.warnings[0]
        assert _messages(reader) == original
    (tmp_path / 'missing').mkdir()
    (tmp_path / 'missing' / 'bag_0.mcap').write_bytes((valid_bag / 'bag_0.mcap').read_bytes())
    reader = open_bag(tmp_path / 'missing')
    assert _messages(reader) == original and 'no metadata.yaml' in reader.warnings[0]
    assert open_bag(valid_bag / 'bag_0.mcap').warnings == []      # a lone file needs none


def test_metadata_yaml_that_cannot_be_used_is_an_error_saying_what_to_do(valid_bag, tmp_path):
    def wrong_file(info):
        info['relative_file_paths'] = ['other_0.mcap']
    bag = _with_metadata(valid_bag, tmp_path / 'name', wrong_file)
    with pytest.raises(BagNotFoundError, match=f'{bag}/other_0.mcap: listed in .* but '
                       'missing; the directory has bag_0.mcap that it does not list.*'
                       f'scripts/bag_info.sh {bag}/bag_0.mcap --recover NEW_BAG'):
        open_bag(bag)
    for name, edit in {'garbage': lambda info: '\x00\x01: [', 'list': lambda info: '- a\n',
                       'version': lambda info: info.update(version='nine'),
                       'no version': lambda info: info.pop('version')}.items():
        bag = _with_metadata(valid_bag, tmp_path / name, edit)
        with pytest.raises(BagFormatError, match='metadata.yaml: not a rosbag2 metadata.yaml'
                           '.*move metadata.yaml aside.*--recover NEW_BAG'):
            open_bag(bag)
    # the recovery the message names works and rewrites a consistent bag
    meta = recover_bag(bag / 'bag_0.mcap', tmp_path / 'rewritten')
    assert open_bag(tmp_path / 'rewritten').warnings == [] and not meta['skipped']
