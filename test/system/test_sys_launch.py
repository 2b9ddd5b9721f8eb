"""The whole system through scripts/launch_formation.sh: every node a real process."""
import csv
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

LAUNCH = [sys.executable, '-m', 'sim_bridge.run.launcher']


def _launch(repo_root, run_dir, *args, timeout=300, env=None):
    return subprocess.run(LAUNCH + [*args, '--run-dir', str(run_dir), '--no-plots',
                                    '--quiet'],
                          cwd=repo_root, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, 'REPO_ROOT': str(repo_root), **(env or {})})


def _errors(run_dir):
    rows = {}
    with open(run_dir / 'formation_errors.csv') as f:
        for row in csv.DictReader(f):
            rows.setdefault(row['robot'], []).append(
                (float(row['t_s']), float(row['x_e_m']), float(row['y_e_m']),
                 float(row['theta_e_rad'])))
    return rows


def _final(series, window_s=3.0):
    t_end = series[-1][0]
    tail = [r for r in series if r[0] >= t_end - window_s]
    pos = max(math.hypot(r[1], r[2]) for r in tail)
    ang = max(abs(r[3]) for r in tail)
    return pos, ang


def _processes_with(text):
    out = subprocess.run(['pgrep', '-f', text], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split() if int(p) != os.getpid()]


def _direct_deliveries(log: Path) -> int:
    """Messages a composed process's bus handed over without DDS (its summary line)."""
    found = re.findall(r'in-process delivery: (\d+) deliveries', log.read_text())
    assert found, f'{log.name} has no in-process summary'
    return int(found[-1])


@pytest.mark.parametrize('mode', ['cm_dynamics', 'pid'])
def test_quick_scenario_converges(repo_root, tmp_path, mode):
    run_dir = tmp_path / 'run'
    result = _launch(repo_root, run_dir, 'quick', '--mode', mode, '--no-record')
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    errors = _errors(run_dir)
    assert len(errors['r2']) == 801          # 20 s at T = 0.025 s, every step, none lost
    pos, ang = _final(errors['r2'])
    assert pos < 0.2 and ang < math.radians(2.0), (mode, pos, math.degrees(ang))
    pos, ang = _final(errors['r1'])            # the leader tracks its reference
    assert pos < 0.2 and ang < math.radians(2.0), (mode, pos, math.degrees(ang))
    assert 'outcome: completed' in (run_dir / 'summary.md').read_text()


def test_lockstep_runs_are_identical_however_the_nodes_are_hosted(repo_root, tmp_path):
    """Twice one process per node (forks of the launcher under the batch scheduling
    policy, lockstep's defaults, and fresh Pythons under the normal one), twice one
    process per robot (forks, fresh Pythons), then everything in one process, with one
    world and with r1 stepped ahead in a worker (physics_ahead, chains delivered first):
    the same formation errors to the last bit."""
    ahead = tmp_path / 'ahead.yaml'
    ahead.write_text('/plant:\n  ros__parameters:\n    physics_ahead: 1\n')
    streams = {}
    for i, compose in enumerate(('none', 'none', 'robot', 'robot', 'all', 'all')):
        run_dir = tmp_path / f'run{i}-{compose}'
        sched = ['--sched', 'normal'] if i == 1 else []
        spawn = {'FORMATION_SPAWN': 'exec'} if i in (1, 3) else {}
        params = ['--params', str(ahead)] if i == 5 else []
        result = _launch(repo_root, run_dir, 'quick', '--duration', '6', '--no-record',
                         '--compose', compose, *sched, *params, env=spawn)
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        summary = (run_dir / 'summary.md').read_text()
        assert 'outcome: completed' in summary
        policy = 'normal' if i == 1 else 'batch'
        assert f'- CPU scheduling policy of the launch: {policy}\n' in summary, summary
        logs = sorted(p.name for p in (run_dir / 'logs').glob('*.log'))
        assert logs == {'none': ['plant.log'] + [f'r{r}_{n}.log' for r in (1, 2) for n in (
                            ('inner_loop', 'kinematic_controller',
                             'leader_planner' if r == 1 else 'virtual_robot'))],
                        'robot': ['plant.log', 'r1.log', 'r2.log'],
                        'all': ['all.log']}[compose], logs
        streams[i] = (run_dir / 'formation_errors.csv').read_text()
        if i == 5:
            assert ('2 physics worlds (r1 stepped ahead in a worker: physics_ahead)'
                    in (run_dir / 'logs' / 'all.log').read_text())
        if compose != 'none':       # the hosted nodes delivered to each other directly
            for log in (run_dir / 'logs').glob('*.log'):
                if log.name != 'plant.log':
                    assert _direct_deliveries(log) > 100, (compose, log.name)
    assert streams[0].count('\n') == 2 * 241 + 1
    assert streams[0] == streams[1] == streams[2] == streams[3] == streams[4] == streams[5]


def test_real_time_composed_runs_deliver_in_process_and_the_plant_times_the_answers(
        repo_root, tmp_path):
    """Real time, one process per robot: the chains' own messages go directly once
    running, and the plant's figures of the answers reach the summary. With a bag being
    recorded the containers use DDS only (the recorder must get every message)."""
    run_dir = tmp_path / 'robot'
    result = _launch(repo_root, run_dir, 'quick', '--duration', '6', '--no-record',
                     '--compose', 'robot', '--realtime')
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    for robot in ('r1', 'r2'):
        assert _direct_deliveries(run_dir / 'logs' / f'{robot}.log') > 100
    plant = (run_dir / 'logs' / 'plant.log').read_text()
    assert 'real time: every robot has answered' in plant, plant[-3000:]
    summary = (run_dir / 'summary.md').read_text()
    assert '- CPU scheduling policy of the launch: normal\n' in summary, summary
    found = re.search(r'answers since every robot answered \(([\d.]+) s\): odom->command '
                      r'median ([\d.]+) ms, p99 ([\d.]+) ms, (\d+) of (\d+) late', summary)
    assert found, summary
    window_s, states = float(found.group(1)), int(found.group(5))
    assert window_s > 1.0 and 0 < states <= 2 * 6.0 / 0.025     # within the 6 s simulated
    recorded = tmp_path / 'recorded'
    result = _launch(repo_root, recorded, 'quick', '--duration', '4', '--compose', 'robot',
                     '--realtime', '--record', str(tmp_path / 'bag'))
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert 'in-process delivery' not in (recorded / 'logs' / 'r2.log').read_text()


def test_bad_scenario_fails_fast_naming_the_problem(repo_root, tmp_path):
    scenario = tmp_path / 'bad' / 'scenario.yaml'
    scenario.parent.mkdir()
    (scenario.parent / 'params.yaml').write_text('/**:\n  ros__parameters: {}\n')
    scenario.write_text('scenario:\n  duration: 10\n  params: params.yaml\n  robots:\n'
                        '    r1: {role: leader}\n    r2: {role: follower}\n  events:\n'
                        '    - {time: 5, robot: r7, set: {rho: 3}}\n')
    start = time.monotonic()
    result = _launch(repo_root, tmp_path / 'run', str(scenario), '--no-record')
    assert result.returncode == 2
    assert "'r7' is not a follower" in result.stderr and 'events[0]' in result.stderr
    assert time.monotonic() - start < 20
    result = _launch(repo_root, tmp_path / 'run', 'no_such_scenario', '--no-record')
    assert result.returncode == 2 and 'no such scenario' in result.stderr


def _cmdline(pid):
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''


def _start_launch(repo_root, run_dir, *args):
    proc = subprocess.Popen(LAUNCH + ['quick', '--run-dir', str(run_dir), '--no-plots',
                                      '--no-record', *args],
                            cwd=repo_root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env={**os.environ, 'REPO_ROOT': str(repo_root)})
    lines = []
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if 'simulating' in line or not line:
            break
    assert 'simulating' in ''.join(lines), ''.join(lines)
    return proc, lines


def _wait_for_sim_time(ros_node, spin_until, seconds, limit_s=120.0) -> bool:
    """Spin until the run's /clock reaches ``seconds`` [s] (False after limit_s wall)."""
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    now = []
    ros_node.create_subscription(Clock, '/clock', lambda m: now.append(m.clock.sec),
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    return spin_until(ros_node, lambda: bool(now) and now[-1] >= seconds, limit_s)


def test_ctrl_c_stops_every_process(repo_root, tmp_path):
    run_dir = tmp_path / 'run'
    proc, _ = _start_launch(repo_root, run_dir, '--duration', '600')
    assert len(_processes_with(str(run_dir))) >= 7
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, out
    assert 'interrupted' in out
    assert _processes_with(str(run_dir)) == []


def test_a_dying_node_is_reported_and_everything_cleaned_up(repo_root, tmp_path):
    run_dir = tmp_path / 'run'
    proc, _ = _start_launch(repo_root, run_dir, '--duration', '600')
    victims = [p for p in _processes_with(str(run_dir))
               if _cmdline(p).count('kinematic_controller_node') and '__ns:=/r2' in _cmdline(p)]
    assert len(victims) == 1
    os.kill(victims[0], signal.SIGKILL)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, out
    assert 'r2/kinematic_controller exited with code -9' in out
    assert _processes_with(str(run_dir)) == []


def test_switch_by_service_mid_run_reaches_the_new_formation(repo_root, tmp_path, ros_node,
                                                              spin_until):
    from formation_kinematics.formation_cli import FormationClient
    from formation_base.messages import planar_state_from_odometry
    from sim_bridge.bag import decode, open_bag

    run_dir = tmp_path / 'run'
    # Paced (at least 10 s of wall time): the switch must come while the run is on.
    proc = subprocess.Popen(LAUNCH + ['quick', '--duration', '30', '--max-rtf', '3',
                                      '--run-dir', str(run_dir), '--no-plots', '--quiet'],
                            cwd=repo_root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env={**os.environ, 'REPO_ROOT': str(repo_root)})
    try:
        assert _wait_for_sim_time(ros_node, spin_until, 10)
        client = FormationClient(ros_node, timeout=10.0)
        refused = client.switch('r2', {'rho': -2.0, 'phi': -math.pi / 2})
        assert not refused.ok and 'rho' in refused.reason
        assert client.get('r2')['rho'] == 5.0 and client.get('r2')['phi'] == 0.0
        switched = client.switch('r2', {'rho': 6.0, 'phi': -math.pi / 2})
        assert switched.ok, switched.reason
        out, _ = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out[-3000:]
    last = {}
    for m in open_bag(run_dir / 'bag').messages(topics=['/r1/odom', '/r2/odom']):
        last[m.topic] = planar_state_from_odometry(decode(m.type_name, m.data))
    leader, follower = last['/r1/odom'], last['/r2/odom']
    # eq. 1: the follower sits at rho behind the leader's heading turned by phi
    # (phi = -90 deg: on the leader's left), here 6 m.
    dx, dy = follower.x - leader.x, follower.y - leader.y
    assert math.hypot(dx, dy) == pytest.approx(6.0, abs=0.2)
    bearing = math.atan2(-dy, -dx) - leader.theta
    assert math.remainder(bearing + math.pi / 2, 2 * math.pi) == pytest.approx(0.0, abs=0.05)


def test_respawn_restarts_a_killed_node_with_the_formation_in_force(repo_root, tmp_path,
                                                                     ros_node, spin_until):
    """Lockstep, supervision respawn: r2's virtual robot, switched at run time to rho 6 m
    on the leader's left, is killed; it comes back with that formation (not the file's
    5 m behind), the plant waits for it, and the follower reaches the switched place."""
    import yaml
    from formation_kinematics.formation_cli import FormationClient

    run_dir = tmp_path / 'run'
    # Paced (at least 10 s of wall time): the restarted node is asked while the run is on.
    proc, _ = _start_launch(repo_root, run_dir, '--duration', '30', '--max-rtf', '3',
                            '--supervision', 'respawn', '--respawn-delay', '0.5')
    try:
        assert _wait_for_sim_time(ros_node, spin_until, 3)
        switched = FormationClient(ros_node, timeout=10.0).switch(
            'r2', {'rho': 6.0, 'phi': -math.pi / 2})
        assert switched.ok, switched.reason
        time.sleep(1.0)          # the parameter event reaches the launcher
        def pid():
            return yaml.safe_load((run_dir / 'pids.yaml').read_text()).get('r2/virtual_robot')

        victim = pid()
        os.kill(victim, signal.SIGKILL)
        assert spin_until(ros_node, lambda: pid() not in (None, victim), 60.0)
        # The dead node's service may linger in the graph until DDS drops it: a request
        # that only it matched is never answered, so ask again.
        rho, deadline = None, time.monotonic() + 60.0
        while rho is None and time.monotonic() < deadline:
            try:
                rho = FormationClient(ros_node, timeout=3.0).get('r2')['rho']
            except TimeoutError:
                pass
        assert rho == 6.0                  # the restarted node, as switched at run time
        out, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out[-3000:]
    assert 'r2/virtual_robot exited with code -9 before the end (respawn' in out
    summary = (run_dir / 'summary.md').read_text()
    assert '1 death(s), 1 restart(s)' in summary, summary
    assert 'death: r2/virtual_robot died (exit code -9)' in summary
    kept = yaml.safe_load((run_dir / 'respawn' / 'r2_virtual_robot-1.yaml').read_text())
    assert kept['/r2/virtual_robot']['ros__parameters']['rho'] == 6.0
    assert kept['/r2/virtual_robot']['ros__parameters']['phi'] == pytest.approx(-math.pi / 2)
    assert 'lockstep: fully lockstep' in summary, summary     # the plant waited for it
    assert _processes_with(str(run_dir)) == []
    pos, ang = _final(_errors(run_dir)['r2'])
    assert pos < 0.3 and ang < math.radians(3.0), (pos, math.degrees(ang))
