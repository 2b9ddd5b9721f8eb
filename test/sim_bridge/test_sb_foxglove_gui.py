"""The pure parts of --foxglove and --gui: channels and schemas, addresses, log times,
frames of the protocol, the camera of the window, the display check, the launch options."""
import struct
from pathlib import Path

import pytest

from sim_bridge.foxglove import bridge
from sim_bridge.physics import gui_view
from sim_bridge.run import launcher

REPO = Path(__file__).resolve().parents[2]


def test_a_channel_carries_cdr_with_the_bag_writers_ros2msg_schema(tmp_path):
    from sim_bridge.bag.reader import open_bag
    from sim_bridge.bag.writer import BagWriter
    spec = bridge.channel_spec('/r2/formation_error', 'geometry_msgs/msg/Vector3Stamped')
    assert (spec.message_encoding, spec.schema_encoding, spec.schema_name) == \
        ('cdr', 'ros2msg', 'geometry_msgs/msg/Vector3Stamped')
    assert spec.schema_data.decode().startswith('# This represents a Vector3 with reference')
    assert 'MSG: std_msgs/Header' in spec.schema_data.decode()
    writer = BagWriter(str(tmp_path / 'bag'))
    writer.add_topic('/r2/formation_error', 'geometry_msgs/msg/Vector3Stamped', [])
    writer.close()
    from mcap.reader import make_reader
    with open(next((tmp_path / 'bag').glob('*.mcap')), 'rb') as f:
        schemas = list(make_reader(f).get_summary().schemas.values())
    assert [s.data for s in schemas] == [spec.schema_data]     # one text, two places
    assert open_bag(tmp_path / 'bag').topics['/r2/formation_error'].type == spec.schema_name


@pytest.mark.parametrize('address, ok, loopback', [
    ('127.0.0.1', True, True), ('::1', True, True), ('localhost', True, True),
    ('0.0.0.0', True, False), ('192.168.1.10', True, False), ('my-host', False, False),
    ('127.0.0.1:8765', False, False), ('', False, False)])
def test_addresses(address, ok, loopback):
    assert (bridge.address_problem(address) is None) == ok
    assert bridge.is_loopback(address) == loopback


def test_log_time_is_the_simulated_time_under_use_sim_time():
    assert bridge.log_time_ns(True, 2_500_000_000, 1_797_000_000_000_000_000) == 2_500_000_000
    assert bridge.log_time_ns(False, 2_500_000_000, 17) == 17


def test_clock_and_server_frames_are_decoded():
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from builtin_interfaces.msg import Time
    data = serialize_message(Clock(clock=Time(sec=3, nanosec=25_000_000)))
    assert bridge.clock_ns_from_cdr(data) == 3_025_000_000
    with pytest.raises(ValueError):
        bridge.clock_ns_from_cdr(b'\x00\x01')
    frame = bytes([1]) + struct.pack('<IQ', 7, 42) + b'payload'
    assert bridge.parse_server_binary(frame) == ('message', (7, 42, b'payload'))
    assert bridge.parse_server_binary(bytes([2]) + struct.pack('<Q', 9)) == ('time', (9,))
    assert bridge.parse_server_binary(bytes([9])) == ('other', (9,))
    for bad in (b'', bytes([1, 0, 0]), bytes([2, 1])):
        with pytest.raises(ValueError):
            bridge.parse_server_binary(bad)


def test_the_camera_follows_the_centroid_or_the_leader():
    pos = {'r1': (10.0, 0.0, 0.4), 'r2': (0.0, 4.0, 0.2)}
    assert gui_view.camera_target(pos, 'centroid', 'r1') == pytest.approx((5.0, 2.0, 0.3))
    assert gui_view.camera_target(pos, 'leader', 'r1') == (10.0, 0.0, 0.4)
    assert gui_view.camera_distance(pos) == pytest.approx(max(14.0, 1.6 * 116 ** 0.5))
    assert gui_view.camera_distance({'r1': (0, 0, 0)}) == gui_view.MIN_DISTANCE_M
    assert gui_view.follow_after_keys('centroid', [ord('l')]) == 'leader'
    assert gui_view.follow_after_keys('leader', [ord('x'), ord('c')]) == 'centroid'
    assert gui_view.follow_after_keys('leader', [ord('x')]) == 'leader'


def test_the_display_check_names_what_is_missing():
    assert 'DISPLAY is not set' in gui_view.display_problem({})
    assert "cannot open display ':1999'" in gui_view.display_problem({'DISPLAY': ':1999'})


def _make(tmp_path, monkeypatch, *args):
    monkeypatch.setenv('REPO_ROOT', str(REPO))
    return launcher.make_options(launcher.parse_args(
        ['quick', '--run-dir', str(tmp_path / 'run'), *args]))


def test_foxglove_and_gui_options(tmp_path, monkeypatch):
    opts = _make(tmp_path, monkeypatch)
    assert (opts.foxglove_port, opts.gui) == (None, False)
    names = [s.name for s in launcher.build_process_specs(opts)]
    assert 'foxglove_bridge' not in names          # nothing of it unless asked for
    assert 'gui.enabled' not in launcher.launch_overrides(opts)['/plant']['ros__parameters']
    opts = _make(tmp_path, monkeypatch, '--foxglove')
    assert (opts.foxglove_port, opts.foxglove_address) == (8765, '127.0.0.1')
    spec = next(s for s in launcher.build_process_specs(opts) if s.name == 'foxglove_bridge')
    assert spec.argv[-6:] == ['-p', 'port:=8765', '-p', 'address:=127.0.0.1',
                              '-p', 'use_sim_time:=true']
    assert spec.robot is None                      # it goes with the plant's part
    opts = _make(tmp_path, monkeypatch, '--foxglove', '9000', '--foxglove-address', '0.0.0.0')
    assert (opts.foxglove_port, opts.foxglove_address) == (9000, '0.0.0.0')
    opts = _make(tmp_path, monkeypatch, '--gui', '--gui-follow', 'leader')
    plant = launcher.launch_overrides(opts)['/plant']['ros__parameters']
    assert (plant['gui.enabled'], plant['gui.follow'], plant['gui.leader']) == \
        (True, 'leader', 'r1')
    for args, match in ((['--foxglove-address', '0.0.0.0'], 'goes with --foxglove'),
                        (['--foxglove', '70000'], 'a TCP port is 0..65535'),
                        (['--foxglove', '--foxglove-address', 'nowhere'], 'not an IP address'),
                        (['--gui-follow', 'leader'], '--gui-follow goes with --gui'),
                        (['--gui', '--part', 'robots'], 'plant\'s part'),
                        (['--foxglove', '--part', 'robots'], 'plant\'s part')):
        with pytest.raises(launcher.ScenarioError, match=match):
            _make(tmp_path, monkeypatch, *args)


def test_the_plants_gui_parameters_are_checked():
    from sim_bridge.plant import config
    cfg = config.build_config({'robots': ['r1', 'r2'], 'gui.follow': 'leader'})
    assert (cfg.settings.gui, cfg.settings.gui_follow) == (False, 'leader')
    with pytest.raises(config.ConfigError, match='gui.follow'):
        config.build_config({'robots': ['r1'], 'gui.follow': 'sideways'})
    with pytest.raises(config.ConfigError, match='reserved'):
        config.build_config({'robots': ['gui']})
