"""scripts/plot_bag.sh on synthetic bags: PNGs written, metrics.csv right, clear errors."""
import csv
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header

from sim_bridge.analysis.bagread import read_bag
from sim_bridge.analysis.plot_cli import parse_args, resolve_switch_times
from sim_bridge.bag import BagWriter

T = np.round(np.arange(0.0, 20.0 + 1e-9, 0.1), 10)     # [s], 10 Hz, 201 samples
TYPES = {'/r1/odom': 'nav_msgs/msg/Odometry', '/r1/virtual_odom': 'nav_msgs/msg/Odometry',
         '/r2/odom': 'nav_msgs/msg/Odometry', '/r2/virtual_odom': 'nav_msgs/msg/Odometry',
         '/r2/formation_error': 'geometry_msgs/msg/Vector3Stamped',
         '/r2/cmd_vel': 'geometry_msgs/msg/TwistStamped',
         '/r2/cmd_drive': 'geometry_msgs/msg/TwistStamped',
         '/r2/joint_states': 'sensor_msgs/msg/JointState',
         '/r2/cm_state': 'diagnostic_msgs/msg/DiagnosticArray',
         '/r2/load_mass': 'std_msgs/msg/Float64',
         '/parameter_events': 'rcl_interfaces/msg/ParameterEvent'}


def header(t):
    sec = int(math.floor(t))
    h = Header(frame_id='map')
    h.stamp.sec, h.stamp.nanosec = sec, int(round((t - sec) * 1e9))
    return h


def odometry(t, x, y, theta, v, omega):
    msg = Odometry(header=header(t), child_frame_id='base')
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(theta / 2), \
        math.cos(theta / 2)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, omega
    return msg


def twist_stamped(t, v, z):
    msg = TwistStamped(header=header(t))
    msg.twist.linear.x, msg.twist.angular.z = v, z
    return msg


def errors(scale):
    """Segment 0 (t < 10): x_e = y_e = 5 scale e^-t. Segment 1: (2, 2) until t = 12,
    then (0.06, 0.08) (norm 0.1, converged 2.0 s after the switch). theta_e = 0.01."""
    x_e = np.where(T < 10.0, 5.0 * scale * np.exp(-T), np.where(T < 12.0 - 1e-9, 2.0, 0.06))
    y_e = np.where(T < 10.0, 5.0 * scale * np.exp(-T), np.where(T < 12.0 - 1e-9, 2.0, 0.08))
    return x_e, y_e, np.full_like(T, 0.01)


def parameter_event(t, node, name):
    return ParameterEvent(stamp=header(t).stamp, node=node, changed_parameters=[
        Parameter(name=name, value=ParameterValue(type=3, double_value=5.0))])


def write_bag(path, scale, events=False):
    """A bag directory (with metadata.yaml) written by the project's BagWriter."""
    with BagWriter(path) as writer:
        for topic, type_name in TYPES.items():
            if events or topic != '/parameter_events':
                writer.add_topic(topic, type_name)
        x_e, y_e, th_e = errors(scale)
        for k, t in enumerate(T):
            ns = int(round(t * 1e9))
            a = 0.1 * t

            def put(topic, msg):
                writer.write(topic, serialize_message(msg), ns, ns)
            put('/r1/odom', odometry(t, 20 * math.cos(a), 20 * math.sin(a), a + math.pi / 2,
                                     2.0, 0.1))
            put('/r1/virtual_odom', odometry(t, 20 * math.cos(a), 20 * math.sin(a),
                                             a + math.pi / 2, 2.0, 0.1))
            put('/r2/odom', odometry(t, 15 * math.cos(a), 15 * math.sin(a), a + math.pi / 2,
                                     1.5, 0.1))
            put('/r2/virtual_odom', odometry(t, 15 * math.cos(a), 15 * math.sin(a) + 0.2,
                                             a + math.pi / 2, 1.5, 0.1))
            error = Vector3Stamped(header=header(t))
            error.vector.x, error.vector.y, error.vector.z = (float(x_e[k]), float(y_e[k]),
                                                              float(th_e[k]))
            put('/r2/formation_error', error)
            put('/r2/cmd_vel', twist_stamped(t, 1.6, 0.1))
            put('/r2/cmd_drive', twist_stamped(t, 1.6, 0.12))
            put('/r2/joint_states', JointState(
                header=header(t), name=['rear_wheel', 'steering'], position=[0.0, 0.11],
                velocity=[3.9, 0.0], effort=[10.0, 1.0]))
            statuses = [DiagnosticStatus(level=b'\x00', name=f'r2/{axis}', hardware_id='r2',
                                         values=[KeyValue(key=k2, value=str(v)) for k2, v in (
                                             ('mode', 'cm'), ('reference', 1.6),
                                             ('measured', 1.5), ('e', -0.1), ('s', 0.0),
                                             ('u', 0.2), ('f1', 1.5 + 0.01 * t), ('f2', -0.5),
                                             ('g0', 1e-3 * (1 + t)))])
                        for axis in ('speed', 'steering')]
            put('/r2/cm_state', DiagnosticArray(header=header(t), status=statuses))
            put('/r2/load_mass', Float64(data=2000.0 - 5.0 * t))
            # formation switch at 10 s (r2, and r3 20 ms later: one switch); a gain change
            # of a controller at 5 s is not a formation switch
            for t_event, node, name in ((5.0, '/r2/kinematic_controller', 'k1'),
                                        (10.0, '/r2/virtual_robot', 'rho'),
                                        (10.02, '/r3/virtual_robot', 'phi')):
                if events and k == round(t_event * 10):
                    put('/parameter_events', parameter_event(t_event, node, name))
    return writer


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """A bag directory (cm, with formation switches) and a single .mcap file (pid)."""
    root = tmp_path_factory.mktemp('bags')
    write_bag(root / 'cm_run', scale=1.0, events=True)
    pid = write_bag(root / 'pid', scale=2.0)
    pid_file = root / 'pid_run.mcap'
    Path(pid.files[0]).rename(pid_file)
    return root / 'cm_run', pid_file


def run_plot(repo_root, *args):
    return subprocess.run([str(repo_root / 'scripts' / 'plot_bag.sh'), *map(str, args)],
                          capture_output=True, text=True, timeout=180)


def test_figures_and_metrics(repo_root, bags, tmp_path):
    out = tmp_path / 'figs'
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text('scenario:\n  events:\n    - {time: 10.0, robot: r2, set: {rho: 5.0}}\n'
                        '    - {time: 10.0, robot: r3, set: {rho: 5.0}}\n')
    result = run_plot(repo_root, *bags, '--out', out, '--labels', 'cm,pid', '--scenario', scenario)
    assert result.returncode == 0, result.stderr
    import matplotlib.image as mpimg
    for name in ('paths', 'position_error', 'angle_error', 'inner_loop', 'cm_parameters',
                 'load_mass'):
        png = out / f'{name}.png'
        data = png.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n', name
        assert len(data) > 15_000, name
        pixels = mpimg.imread(png)
        assert pixels.shape[0] > 300 and pixels.shape[1] > 500
        assert pixels[..., :3].std() > 0.05, f'{name} looks blank'

    with open(out / 'metrics.csv') as stream:
        rows = list(csv.DictReader(stream))
    assert [(r['label'], r['robot'], r['segment']) for r in rows] == [
        ('cm', 'r2', '0'), ('cm', 'r2', '1'), ('pid', 'r2', '0'), ('pid', 'r2', '1')]
    cm0, cm1, pid0, pid1 = ({k: float(v) for k, v in r.items()
                             if k not in ('bag', 'label', 'robot')} for r in rows)
    assert cm0['peak_position_error_m'] == pytest.approx(5 * math.sqrt(2), rel=1e-9)
    assert pid0['peak_position_error_m'] == pytest.approx(10 * math.sqrt(2), rel=1e-9)
    assert cm0['t_start'] == 0.0 and cm0['t_end'] == pytest.approx(9.9)
    final_window = (T >= 4.9 - 1e-9) & (T < 10.0)
    assert cm0['final_position_error_m'] == pytest.approx(
        np.mean(5 * math.sqrt(2) * np.exp(-T[final_window])), rel=1e-6)
    for seg1 in (cm1, pid1):
        assert seg1['t_start'] == pytest.approx(10.0) and seg1['t_end'] == pytest.approx(20.0)
        assert seg1['final_position_error_m'] == pytest.approx(0.1, rel=1e-9)
        assert seg1['peak_position_error_m'] == pytest.approx(2 * math.sqrt(2), rel=1e-9)
        assert seg1['convergence_time_s'] == pytest.approx(2.0, abs=1e-6)
        assert seg1['final_angle_error_rad'] == pytest.approx(0.01)
    md = (out / 'metrics.md').read_text()
    assert '| cm r2 | 1 | 10.0-20.0 | 0.100 |' in md and '| pid r2 | 0 |' in md


def test_switch_times_from_parameter_events(bags):
    cm_dir, pid_file = bags
    assert read_bag(cm_dir).switch_times == [10.0]
    assert read_bag(pid_file).switch_times == []
    args = parse_args([str(cm_dir), str(pid_file), '--out', 'x'])
    assert resolve_switch_times(args, [('cm', read_bag(cm_dir))]) == [10.0]
    args = parse_args([str(cm_dir), '--out', 'x', '--switch-times', '3,4'])
    assert resolve_switch_times(args, []) == [3.0, 4.0]


def test_missing_bag_names_the_path(repo_root, tmp_path):
    missing = tmp_path / 'no_such_bag'
    result = run_plot(repo_root, missing, '--out', tmp_path / 'o')
    assert result.returncode == 2
    assert result.stderr == f'plot_bag: {missing}: no such bag directory or file\n'


def plot_error(repo_root, tmp_path, bag):
    """plot_bag's exit code and its one stderr line (no traceback), nothing written."""
    result = run_plot(repo_root, bag, '--out', tmp_path / 'o')
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr, result.stderr
    assert not (tmp_path / 'o').exists()
    return result.returncode, result.stderr


def test_corrupt_bags_are_one_clear_error(repo_root, tmp_path):
    write_bag(tmp_path / 'good', scale=1.0)
    mcap = tmp_path / 'good' / 'good_0.mcap'
    data = mcap.read_bytes()
    cases = {}
    for name, make in {
            'garbage': lambda d: (d / 'bad_0.mcap').write_bytes(
                b'\x89MCAP0\r\n' + b'garbage' * 100),
            'truncated': lambda d: (d / 'cut.mcap').write_bytes(data[:len(data) // 2]),
            'empty': lambda d: None}.items():
        (tmp_path / name).mkdir()
        make(tmp_path / name)
        cases[name] = plot_error(repo_root, tmp_path, tmp_path / name)
    assert cases['garbage'][0] == 2 and \
        f'plot_bag: {tmp_path / "garbage" / "bad_0.mcap"}: truncated or corrupt' in cases['garbage'][1]
    assert cases['truncated'][0] == 2 and \
        f'plot_bag: {tmp_path / "truncated" / "cut.mcap"}: truncated' in cases['truncated'][1]
    assert cases['empty'] == (2, f'plot_bag: {tmp_path / "empty"}: directory holds no .mcap '
                                 f'file and no metadata.yaml\n')


def test_metadata_yaml_is_honoured(repo_root, tmp_path):
    """As the project reader does: the .mcap files metadata.yaml lists must exist, a bad
    metadata.yaml is an error, and without one the directory's .mcap files are read."""
    write_bag(tmp_path / 'bag', scale=1.0)
    mcap = tmp_path / 'bag' / 'bag_0.mcap'
    moved = mcap.rename(tmp_path / 'elsewhere.mcap')
    code, err = plot_error(repo_root, tmp_path, tmp_path / 'bag')
    assert code == 2 and err == (f'plot_bag: {mcap}: listed in {tmp_path / "bag"}/metadata.yaml '
                                 f'but missing\n')
    moved.rename(mcap)
    (tmp_path / 'bag' / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    code, err = plot_error(repo_root, tmp_path, tmp_path / 'bag')
    assert code == 2 and 'metadata.yaml: not a rosbag2 metadata.yaml' in err
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    assert read_bag(tmp_path / 'bag').has('r2', 'formation_error')
