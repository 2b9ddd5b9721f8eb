"""plot_bag --animate on a synthetic bag (the project's BagWriter, real message types): the
GIF has the frame count of duration / speed * fps, its frames change, the terrain comes
from /plant/markers, and bad input is one clear line with exit code 2."""
import math
import shutil

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from PIL import Image, ImageChops
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Header, String
from visualization_msgs.msg import Marker, MarkerArray

from sim_bridge.analysis import animation
from sim_bridge.analysis.bagread import read_bag, read_terrain
from sim_bridge.analysis.plot_cli import main
from sim_bridge.bag import BagWriter

DURATION = 4.0          # [s]
T = np.round(np.arange(0.0, DURATION + 1e-9, 0.1), 10)   # 10 Hz
SPEED, FPS = 4.0, 5     # a frame every 0.8 s of the run
SMALL = '160x120'       # [px], enough to see that frames differ, fast to encode


def header(t):
    h = Header(frame_id='map')
    h.stamp.sec = int(math.floor(t))
    h.stamp.nanosec = int(round((t - h.stamp.sec) * 1e9))
    return h


def odometry(t, x, y, theta):
    msg = Odometry(header=header(t), child_frame_id='base')
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z = math.sin(theta / 2)
    msg.pose.pose.orientation.w = math.cos(theta / 2)
    return msg


def marker(mid, kind, x, y, sx, sy, text=''):
    m = Marker(ns='plant', id=mid, type=kind, action=Marker.ADD, text=text)
    m.header.frame_id = 'map'
    m.pose.position.x, m.pose.position.y, m.pose.orientation.w = x, y, 1.0
    m.scale.x, m.scale.y, m.scale.z = sx, sy, 1.0
    m.color.r, m.color.g, m.color.b, m.color.a = 0.5, 0.45, 0.4, 0.8
    return m


def write_bag(path, with_odom=True):
    """r1 drives along x at 2 m/s, r2 follows 5 m behind (rho 5, phi 0), turning its
    wheels; the plant's markers: two robot bodies with labels and two canyon walls."""
    with BagWriter(path) as writer:
        topics = {'/r2/formation_leader': 'std_msgs/msg/String',
                  '/r2/joint_states': 'sensor_msgs/msg/JointState',
                  '/plant/markers': 'visualization_msgs/msg/MarkerArray'}
        if with_odom:
            topics.update({f'/{r}/{k}': 'nav_msgs/msg/Odometry' for r in ('r1', 'r2')
                           for k in ('odom', 'virtual_odom')})
        for topic, type_name in topics.items():
            writer.add_topic(topic, type_name)

        def put(topic, msg, t):
            ns = int(round(t * 1e9))
            writer.write(topic, serialize_message(msg), ns, ns)
        put('/r2/formation_leader', String(data='r1'), 0.0)
        for t in T:
            if with_odom:
                put('/r1/odom', odometry(t, 2.0 * t, 0.0, 0.0), t)
                put('/r1/virtual_odom', odometry(t, 2.0 * t, 0.0, 0.0), t)
                put('/r2/odom', odometry(t, 2.0 * t - 5.0, 1.0 - 0.2 * t, -0.1), t)
                put('/r2/virtual_odom', odometry(t, 2.0 * t - 5.0, 0.0, 0.0), t)
            put('/r2/joint_states', JointState(header=header(t), name=['rear_wheel', 'steering'],
                                               position=[0.0, 0.3 * math.sin(t)],
                                               velocity=[0.0, 0.0]), t)
            if round(t * 10) % 5 == 0:
                put('/plant/markers', MarkerArray(markers=[
                    marker(0, Marker.CUBE, 2 * t + 0.95, 0.0, 3.0, 1.8),
                    marker(1, Marker.TEXT_VIEW_FACING, 2 * t + 0.95, 0.0, 0, 0, 'r1'),
                    marker(2, Marker.CUBE, 2 * t - 4.05, 0.0, 3.0, 1.8),
                    marker(3, Marker.TEXT_VIEW_FACING, 2 * t - 4.05, 0.0, 0, 0, 'r2'),
                    marker(4, Marker.CUBE, 2.0, 6.0, 20.0, 0.5),
                    marker(5, Marker.CUBE, 2.0, -6.0, 20.0, 0.5)]), t)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('anim') / 'run'
    write_bag(path)
    return path


def test_terrain_is_the_walls_not_the_robot_bodies(bag):
    walls = read_terrain(bag)
    assert [(w.x, w.y, w.length, w.width) for w in walls] == [(2.0, 6.0, 20.0, 0.5),
                                                              (2.0, -6.0, 20.0, 0.5)]
    assert read_bag(bag).leaders == {'r2': [(0.0, 'r1')]}


def test_gif_frames_count_and_change(bag, tmp_path, capsys):
    out = tmp_path / 'run.gif'
    assert main([str(bag), '--animate', str(out), '--speed', str(SPEED), '--fps', str(FPS),
                 '--size', SMALL]) == 0
    expected = animation.frame_count(DURATION, SPEED, FPS)
    assert expected == 6
    with Image.open(out) as gif:
        assert gif.size == (160, 120)
        assert gif.n_frames == expected
        gif.seek(0)
        first = gif.convert('RGB')
        gif.seek(gif.n_frames - 1)
        last = gif.convert('RGB')
    assert ImageChops.difference(first, last).getbbox() is not None
    assert np.abs(np.asarray(first, int) - np.asarray(last, int)).sum() > 0
    captured = capsys.readouterr()
    assert f'frame {expected}/{expected} (100%)' in captured.err
    assert f'{out} ({expected} frames' in captured.out


def test_an_existing_output_needs_force(bag, tmp_path, capsys):
    out = tmp_path / 'frame.png'
    out.write_bytes(b'old')
    assert main([str(bag), '--animate', str(out)]) == 2
    assert capsys.readouterr().err == f'plot_bag: {out} exists; pass --force to overwrite it\n'
    assert out.read_bytes() == b'old'
    assert main([str(bag), '--animate', str(out), '--force', '--frame-at', '2',
                 '--size', SMALL]) == 0
    with Image.open(out) as png:
        assert png.size == (160, 120)


def test_a_bag_without_odometry_is_one_clear_error(tmp_path, capsys):
    path = tmp_path / 'no_odom'
    write_bag(path, with_odom=False)
    out = tmp_path / 'x.gif'
    assert main([str(path), '--animate', str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f'plot_bag: {path}: no /<robot>/odom messages in the bag: nothing to animate\n'
    assert not out.exists()


def test_a_missing_bag_and_a_bad_format_are_one_clear_error(tmp_path, capsys):
    assert main([str(tmp_path / 'none'), '--animate', str(tmp_path / 'x.gif')]) == 2
    assert capsys.readouterr().err == (f'plot_bag: {tmp_path / "none"}: no such bag '
                                       'directory or file\n')
    assert main([str(tmp_path / 'none'), '--animate', str(tmp_path / 'x.avi')]) == 2
    assert 'unknown animation format' in capsys.readouterr().err


@pytest.mark.skipif(shutil.which('ffmpeg') is not None, reason='ffmpeg is installed here')
def test_mp4_without_ffmpeg_says_so_and_suggests_a_gif(bag, tmp_path, capsys):
    out = tmp_path / 'run.mp4'
    assert main([str(bag), '--animate', str(out)]) == 2
    err = capsys.readouterr().err
    assert 'needs ffmpeg' in err and str(tmp_path / 'run.gif') in err
    assert not out.exists()


@pytest.mark.parametrize('argv, message', [
    (['--animate', 'a.gif', '--speed', '0'], '--speed'),
    (['--animate', 'a.gif', '--fps', 'x'], '--fps'),
    (['--animate', 'a.gif', '--size', '800'], '--size'),
    ([], '--out DIR'),
])
def test_bad_options_are_usage_errors(bag, argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([str(bag), *argv])
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_the_formation_label_follows_the_switches_and_the_virtual_robot(bag):
    from sim_bridge.analysis.animate import formation_texts, robot_frames

    series = read_bag(bag)
    series.switch_times = [2.0]
    times = animation.frame_times(0.0, DURATION, SPEED, FPS)
    texts = formation_texts(series, robot_frames(series, times), times)
    assert texts[0] == 'formation 1\nr2 -> r1: rho 5.0 m, phi +0 deg'
    assert texts[-1] == 'formation 2\nr2 -> r1: rho 5.0 m, phi +0 deg'
