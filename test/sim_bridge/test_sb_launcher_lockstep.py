"""The launcher's pure lockstep helpers: which node of a chain did not answer, the stall
limit it passes to the plant, reading a stamp without deserializing."""
from pathlib import Path

import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.serialization import serialize_message

from sim_bridge.run import launcher
from sim_bridge.run.scenario import Scenario


def test_chain_outputs_follow_the_step_round_the_chain():
    assert launcher.chain_outputs('r2', 'follower', 'cm_dynamics') == [
        ('r2/virtual_robot', '/r2/virtual_odom'), ('r2/kinematic_controller', '/r2/cmd_vel'),
        ('r2/inner_loop', '/r2/cmd_effort')]
    assert launcher.chain_outputs('r1', 'leader', 'passthrough')[0] == \
        ('r1/leader_planner', '/r1/virtual_odom')
    assert launcher.chain_outputs('r1', 'leader', 'passthrough')[-1] == \
        ('r1/inner_loop', '/r1/cmd_drive')


def test_silent_link_names_the_first_node_without_its_output_for_the_stamp():
    outputs = launcher.chain_outputs('r2', 'follower', 'pid')
    k = 40
    assert launcher.silent_link(outputs, {}, k) == ('r2/virtual_robot', '/r2/virtual_odom')
    seen = {'/r2/virtual_odom': k, '/r2/cmd_vel': k, '/r2/cmd_effort': k - 1}
    assert launcher.silent_link(outputs, seen, k) == ('r2/inner_loop', '/r2/cmd_effort')
    seen['/r2/cmd_vel'] = k - 1
    assert launcher.silent_link(outputs, seen, k) == ('r2/kinematic_controller', '/r2/cmd_vel')
    assert launcher.silent_link(outputs, {t: k for _, t in outputs}, k) is None


def test_header_stamp_is_read_from_the_serialized_bytes():
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 375_000_000
    msg.header.frame_id = 'r2/base_link'
    assert launcher.header_stamp_ns_from_cdr(serialize_message(msg)) == 12_375_000_000
    with pytest.raises(ValueError):
        launcher.header_stamp_ns_from_cdr(b'\x00')


def _opts(tmp_path, params_text, stall=None):
    params = tmp_path / 'params.yaml'
    params.write_text(params_text)
    sc = Scenario(name='t', path=tmp_path / 'scenario.yaml', params_file=params, duration=5.0,
                  mode='pid', robots={'r1': 'leader', 'r2': 'follower'})
    return launcher.RunOptions(scenario=sc, mode='pid', duration=5.0, realtime=False,
                               run_dir=tmp_path, record_dir=None, stall_timeout=stall)


def test_stall_limit_from_the_option_the_params_file_or_the_default(tmp_path):
    assert launcher.configured_stall_timeout(_opts(tmp_path, '/**:\n  ros__parameters: {}\n')) \
        == 30.0
    text = '/**:\n  ros__parameters: {stall_timeout: 12.0}\n'
    assert launcher.configured_stall_timeout(_opts(tmp_path, text)) == 12.0
    text += 'plant:\n  ros__parameters: {stall_timeout: 7}\n'
    assert launcher.configured_stall_timeout(_opts(tmp_path, text)) == 7.0
    opts = _opts(tmp_path, text, stall=3.0)
    assert launcher.configured_stall_timeout(opts) == 3.0
    plant = launcher.launch_overrides(opts)['/plant']['ros__parameters']
    assert plant['stall_timeout'] == 3.0 and plant['start_paused'] is True
    assert 'stall_timeout' not in launcher.launch_overrides(
        _opts(tmp_path, text))['/plant']['ros__parameters']


@pytest.mark.parametrize('value', ['0', '-1', 'nan', 'inf', '0.05'])
def test_bad_stall_timeout_option_is_refused(tmp_path, value, monkeypatch):
    monkeypatch.setenv('REPO_ROOT', str(Path(__file__).resolve().parents[2]))
    args = launcher.parse_args(['quick', '--stall-timeout', value, '--no-record',
                                '--run-dir', str(tmp_path / 'run')])
    with pytest.raises(launcher.ScenarioError, match='--stall-timeout'):
        launcher.make_options(args)


def test_physics_ahead_goes_to_the_plant_with_no_other_workers(tmp_path, monkeypatch):
    monkeypatch.setenv('REPO_ROOT', str(Path(__file__).resolve().parents[2]))
    base = ['quick', '--no-record', '--run-dir', str(tmp_path / 'run')]
    opts = launcher.make_options(launcher.parse_args(base + ['--physics-ahead', 'auto']))
    plant = launcher.launch_overrides(opts)['/plant']['ros__parameters']
    assert (plant['physics_ahead'], plant['physics_workers']) == (1, 0)   # 1 of 2 robots
    opts = launcher.make_options(launcher.parse_args(base + ['--physics-ahead', '2']))
    assert opts.physics_ahead == 2
    assert 'physics_ahead' not in launcher.launch_overrides(
        launcher.make_options(launcher.parse_args(base)))['/plant']['ros__parameters']
    for bad in ('0', '3', 'two', '-1'):
        with pytest.raises(launcher.ScenarioError, match='--physics-ahead'):
            launcher.make_options(launcher.parse_args(base + ['--physics-ahead', bad]))


def test_max_rtf_paces_the_plant_in_lockstep_only(tmp_path, monkeypatch):
    monkeypatch.setenv('REPO_ROOT', str(Path(__file__).resolve().parents[2]))
    base = ['quick', '--no-record', '--run-dir', str(tmp_path / 'run')]
    opts = launcher.make_options(launcher.parse_args(base + ['--max-rtf', '2.5']))
    assert launcher.launch_overrides(opts)['/plant']['ros__parameters'][
        'max_real_time_factor'] == 2.5
    assert 'max_real_time_factor' not in launcher.launch_overrides(
        launcher.make_options(launcher.parse_args(base)))['/plant']['ros__parameters']
    for bad in ('0', '-1', '1001', 'nan'):
        with pytest.raises(launcher.ScenarioError, match='--max-rtf'):
            launcher.make_options(launcher.parse_args(base + ['--max-rtf', bad]))
    with pytest.raises(launcher.ScenarioError, match='--realtime'):
        launcher.make_options(launcher.parse_args(base + ['--max-rtf', '1', '--realtime']))
