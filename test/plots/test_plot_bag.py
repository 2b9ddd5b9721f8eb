"""scripts/plot_bag.sh on synthetic bags: PNGs written, metrics.csv right, clear errors."""
import csv
import math
import re
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from mcap_ros2.writer import Writer

from sim_bridge.analysis.bagread import read_bag
from sim_bridge.analysis.plot_cli import parse_args, resolve_switch_times

T = np.round(np.arange(0.0, 20.0 + 1e-9, 0.1), 10)     # [s], 10 Hz, 201 samples
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def msg_text(pkg_type):
    pkg, name = pkg_type.split('/')
    with open(f'{get_package_share_directory(pkg)}/msg/{name}.msg') as stream:
        return stream.read()


def msgdef(datatype):
    """The ros2msg schema text rosbag2 writes: the type, then each nested type once."""
    pkg = datatype.split('/')[0]
    main = msg_text(datatype.replace('/msg/', '/'))
    seen, order, todo = set(), [], [(pkg, main)]
    while todo:
        current_pkg, text = todo.pop(0)
        for line in text.splitlines():
            line = line.split('#', 1)[0].strip()
            if not line or '=' in line.split()[0]:
                continue
            ftype = re.sub(r'\[.*\]$', '', line.split()[0])
            ftype = re.sub(r'<=\d+$', '', ftype)
            if ftype in PRIMITIVES or re.match(r'^(string|wstring)<=', ftype):
                continue
            full = ftype if '/' in ftype else ('std_msgs/Header' if ftype == 'Header'
                                               else f'{current_pkg}/{ftype}')
            if full not in seen:
                seen.add(full)
                order.append(full)
                todo.append((full.split('/')[0], msg_text(full)))
    parts = [main] + [f'{"=" * 80}\nMSG: {t}\n{msg_text(t)}' for t in order]
    return '\n'.join(parts)


def header(t):
    sec = int(math.floor(t))
    return {'stamp': {'sec': sec, 'nanosec': int(round((t - sec) * 1e9))}, 'frame_id': 'world'}


def odometry(t, x, y, theta, v, omega):
    return {'header': header(t), 'child_frame_id': 'base',
            'pose': {'pose': {'position': {'x': x, 'y': y, 'z': 0.0},
                              'orientation': {'x': 0.0, 'y': 0.0, 'z': math.sin(theta / 2),
                                              'w': math.cos(theta / 2)}},
                     'covariance': [0.0] * 36},
            'twist': {'twist': {'linear': {'x': v, 'y': 0.0, 'z': 0.0},
                                'angular': {'x': 0.0, 'y': 0.0, 'z': omega}},
                      'covariance': [0.0] * 36}}


def twist_stamped(t, v, z):
    return {'header': header(t), 'twist': {'linear': {'x': v, 'y': 0.0, 'z': 0.0},
                                           'angular': {'x': 0.0, 'y': 0.0, 'z': z}}}


def errors(scale):
    """Segment 0 (t < 10): x_e = y_e = 5 scale e^-t. Segment 1: (2, 2) until t = 12,
    then (0.06, 0.08) (norm 0.1, converged 2.0 s after the switch). theta_e = 0.01."""
    x_e = np.where(T < 10.0, 5.0 * scale * np.exp(-T), np.where(T < 12.0 - 1e-9, 2.0, 0.06))
    y_e = np.where(T < 10.0, 5.0 * scale * np.exp(-T), np.where(T < 12.0 - 1e-9, 2.0, 0.08))
    return x_e, y_e, np.full_like(T, 0.01)


def parameter_event(t, node, name):
    return {'stamp': header(t)['stamp'], 'node': node, 'new_parameters': [],
            'changed_parameters': [{'name': name, 'value': {'type': 3, 'double_value': 5.0}}],
            'deleted_parameters': []}


def write_bag(path, scale, events=False):
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        schemas = {name: writer.register_msgdef(name, msgdef(name)) for name in (
            'nav_msgs/msg/Odometry', 'geometry_msgs/msg/Vector3Stamped',
            'geometry_msgs/msg/TwistStamped', 'sensor_msgs/msg/JointState',
            'diagnostic_msgs/msg/DiagnosticArray', 'std_msgs/msg/Float64',
            'rcl_interfaces/msg/ParameterEvent')}
        x_e, y_e, th_e = errors(scale)
        for k, t in enumerate(T):
            ns = int(round(t * 1e9))
            a = 0.1 * t

            def put(topic, schema, msg):
                writer.write_message(topic, schemas[schema], msg, log_time=ns, publish_time=ns)
            put('/r1/odom', 'nav_msgs/msg/Odometry',
                odometry(t, 20 * math.cos(a), 20 * math.sin(a), a + math.pi / 2, 2.0, 0.1))
            put('/r1/virtual_odom', 'nav_msgs/msg/Odometry',
                odometry(t, 20 * math.cos(a), 20 * math.sin(a), a + math.pi / 2, 2.0, 0.1))
            put('/r2/odom', 'nav_msgs/msg/Odometry',
                odometry(t, 15 * math.cos(a), 15 * math.sin(a), a + math.pi / 2, 1.5, 0.1))
            put('/r2/virtual_odom', 'nav_msgs/msg/Odometry',
                odometry(t, 15 * math.cos(a), 15 * math.sin(a) + 0.2, a + math.pi / 2, 1.5, 0.1))
            put('/r2/formation_error', 'geometry_msgs/msg/Vector3Stamped',
                {'header': header(t), 'vector': {'x': float(x_e[k]), 'y': float(y_e[k]),
                                                 'z': float(th_e[k])}})
            put('/r2/cmd_vel', 'geometry_msgs/msg/TwistStamped', twist_stamped(t, 1.6, 0.1))
            put('/r2/cmd_drive', 'geometry_msgs/msg/TwistStamped', twist_stamped(t, 1.6, 0.12))
            put('/r2/joint_states', 'sensor_msgs/msg/JointState',
                {'header': header(t), 'name': ['rear_wheel', 'steering'],
                 'position': [0.0, 0.11], 'velocity': [3.9, 0.0], 'effort': [10.0, 1.0]})
            statuses = [{'level': 0, 'name': f'r2/{axis}', 'message': '', 'hardware_id': 'r2',
                         'values': [{'key': k2, 'value': str(v)} for k2, v in (
                             ('mode', 'cm'), ('reference', 1.6), ('measured', 1.5), ('e', -0.1),
                             ('s', 0.0), ('u', 0.2), ('f1', 1.5 + 0.01 * t), ('f2', -0.5),
                             ('g0', 1e-3 * (1 + t)))]} for axis in ('speed', 'steering')]
            put('/r2/cm_state', 'diagnostic_msgs/msg/DiagnosticArray',
                {'header': header(t), 'status': statuses})
            put('/r2/load_mass', 'std_msgs/msg/Float64', {'data': 2000.0 - 5.0 * t})
            # formation switch at 10 s (r2, and r3 20 ms later: one switch); a gain change
            # of a controller at 5 s is not a formation switch
            for t_event, node, name in ((5.0, '/r2/kinematic_controller', 'k1'),
                                        (10.0, '/r2/virtual_robot', 'rho'),
                                        (10.02, '/r3/virtual_robot', 'phi')):
                if events and k == round(t_event * 10):
                    put('/parameter_events', 'rcl_interfaces/msg/ParameterEvent',
                        parameter_event(t_event, node, name))
        writer.finish()


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    cm_dir = root / 'cm_run'
    cm_dir.mkdir()
    write_bag(cm_dir / 'cm_run_0.mcap', scale=1.0, events=True)
    (cm_dir / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    pid_file = root / 'pid_run.mcap'
    write_bag(pid_file, scale=2.0)
    return cm_dir, pid_file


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
    assert f'plot_bag: {missing}: no such file or directory' in result.stderr


def test_corrupt_bag_names_the_file(repo_root, tmp_path):
    bad_dir = tmp_path / 'bad'
    bad_dir.mkdir()
    (bad_dir / 'bad_0.mcap').write_bytes(b'\x89MCAP0\r\n' + b'garbage' * 100)
    result = run_plot(repo_root, bad_dir, '--out', tmp_path / 'o')
    assert result.returncode == 2
    assert f'plot_bag: {bad_dir / "bad_0.mcap"}: not a readable MCAP bag' in result.stderr
    empty = tmp_path / 'empty'
    empty.mkdir()
    result = run_plot(repo_root, empty, '--out', tmp_path / 'o')
    assert result.returncode == 2 and 'bag directory has no .mcap file' in result.stderr
