"""The plant node's process life: clean exit (code 0) on SIGINT, SIGTERM and when its
duration is reached; and determinism through the node (same commands, same odom bits)."""
import signal
import struct

import pytest

from plant_fixtures import PlantClient, PlantProcess, T_NS, odom_record, run_plant_to_exit

pytestmark = pytest.mark.integration

QUIET = {'progress_period': 0.0, 'marker_period': 0.0, 'world': {'settle_time': 0.1}}


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_signal_gives_exit_code_zero(tmp_path, sig, mode):
    params = dict(QUIET, robots=['r1', 'r2'], mode=mode, startup_timeout=0.5,
                  lockstep_timeout=0.05)
    client = PlantClient({'r1': 'effort', 'r2': 'effort'})
    client.responder = lambda robot, stamp, odom: (0.0, 0.0)
    try:
        with PlantProcess(tmp_path, params) as plant:
            assert client.wait_for_plant(), plant.log()
            assert client.spin_until(lambda: client.last_stamp('r1') >= 4 * T_NS, 10.0)
            assert plant.stop(sig, timeout=5.0) == 0, plant.log()
            assert f'signal {sig.name}: shutting down' in plant.log()
    finally:
        client.close()


def test_duration_reached_logs_a_summary_and_exits_zero(tmp_path):
    # Nobody commands: the explicit policy hold steps every lockstep_timeout anyway.
    params = dict(QUIET, robots=['r1'], startup_timeout=0.2, lockstep_timeout=0.01,
                  missing_command_policy='hold', duration=0.25)
    # use_sim_time:=true (as a scenario's `/**:` section may say) must not make the
    # plant wait for a /clock that only it publishes.
    code, log = run_plant_to_exit(tmp_path, params, ['-p', 'use_sim_time:=true'], timeout=20.0)
    assert code == 0, log
    assert 'duration 0.25 s reached: sim time 0.250 s, 10 steps' in log, log
    assert ("NOT fully lockstep: 10 of 10 steps without every command (policy 'hold'; "
            "late: r1 10) at t = 0, 0.025, 0.05") in log, log
    assert 'use_sim_time:=true ignored' in log


def _scripted_run(tmp_path, **extra):
    """A 3 s scripted drive (effort r1, drive r2) in lockstep; every odom number."""
    robots = {'r1': 'effort', 'r2': 'drive'}
    params = dict(QUIET, robots=list(robots), lockstep_timeout=10.0, duration=3.0, **extra,
                  r1={'actuator': 'effort', 'initial_pose': [0.0, 0.0, 0.0],
                      'load': {'schedule': 'ramp', 'initial': 2000.0, 'rate': -100.0}},
                  r2={'actuator': 'drive', 'initial_pose': [-6.0, -6.0, 0.3]})

    def script(robot, stamp_ns, odom):
        k = stamp_ns // T_NS
        if robot == 'r1':
            return (3000.0 if k < 60 else -500.0, 150.0 if 30 <= k < 90 else -100.0)
        return (min(0.05 * k, 2.5), 0.3 if k > 40 else 0.0)

    client = PlantClient(robots)
    client.responder = script
    try:
        with PlantProcess(tmp_path, params) as plant:
            assert client.wait_for_plant(), plant.log()
            # every robot's last state taken and answered (not only r2's: the client's
            # executor may take r2's first, and the plant ends only with both commands)
            assert client.spin_until(
                lambda: all(client.last_stamp(r) == 120 * T_NS for r in robots), 30.0), \
                plant.log()
            assert plant.wait(10.0) == 0, plant.log()
            assert 'cannot collide' not in plant.log()
        return {r: [odom_record(m) for m in client.odom[r]] for r in robots}
    finally:
        client.close()


def test_same_commands_give_bit_identical_odometry(tmp_path):
    runs = []
    for name in ('a', 'b'):
        (tmp_path / name).mkdir()
        runs.append(_scripted_run(tmp_path / name))
    first, second = runs
    for robot in ('r1', 'r2'):
        assert [rec[0] for rec in first[robot]] == [k * T_NS for k in range(121)]
        bits = [[struct.pack('<q13d', *rec) for rec in run[robot]] for run in runs]
        assert bits[0] == bits[1]
    # The script did something: both robots moved and turned.
    for robot in ('r1', 'r2'):
        start, end = first[robot][0], first[robot][-1]
        assert abs(end[1] - start[1]) + abs(end[2] - start[2]) > 1.0
        assert abs(end[6] - start[6]) > 0.01


def test_a_physics_worker_gives_the_same_odometry_bit_for_bit(tmp_path):
    # r2 in a second world (SplitPlantSim): the robots stay apart, so nothing changes
    runs = []
    for name, workers in (('one_world', 0), ('two_worlds', 1)):
        (tmp_path / name).mkdir()
        runs.append(_scripted_run(tmp_path / name, physics_workers=workers))
    for robot in ('r1', 'r2'):
        bits = [[struct.pack('<q13d', *rec) for rec in run[robot]] for run in runs]
        assert len(bits[0]) == 121 and bits[0] == bits[1]


def test_robots_stepped_ahead_give_the_same_odometry_bit_for_bit(tmp_path):
    # physics_ahead 1: r1's period starts in the worker as its command comes, r2 steps here
    runs = []
    for name, params in (('one_world', {}), ('ahead', {'physics_ahead': 1})):
        (tmp_path / name).mkdir()
        runs.append(_scripted_run(tmp_path / name, **params))
    for robot in ('r1', 'r2'):
        bits = [[struct.pack('<q13d', *rec) for rec in run[robot]] for run in runs]
        assert len(bits[0]) == 121 and bits[0] == bits[1]


def test_robots_of_different_physics_worlds_close_together_are_warned_about(tmp_path):
    params = dict(QUIET, robots=['r1', 'r2'], physics_workers=1, startup_timeout=0.2,
                  lockstep_timeout=0.01, missing_command_policy='hold', duration=0.1,
                  r1={'initial_pose': [0.0, 0.0, 0.0]}, r2={'initial_pose': [0.0, 2.2, 0.0]})
    code, log = run_plant_to_exit(tmp_path, params, timeout=30.0)
    assert code == 0, log
    assert log.count('r1 and r2 are within reach of each other at t = 0.025 s, but '
                     'physics_workers 1 simulates them in different worlds: they cannot '
                     'collide') == 1, log
    params['physics_workers'] = 2
    code, log = run_plant_to_exit(tmp_path, params, timeout=30.0)
    assert code != 0 and 'need more than 2 robots' in log, log


def test_the_progress_line_is_written_once_per_period_however_often_its_timer_fires():
    """A composed process's EventsExecutor was seen calling the progress timer at every
    step for a while (52 lines in 0.6 s): the line is rate-limited to its period."""
    from types import SimpleNamespace

    from sim_bridge.plant.node import PlantNode
    lines = []
    stub = SimpleNamespace(settings=SimpleNamespace(progress_period=5.0),
                           _last_progress=float('-inf'),
                           _stats=SimpleNamespace(format=lambda now: 'sim time 1.000 s'),
                           _answers_text=lambda: '',
                           get_logger=lambda: SimpleNamespace(info=lines.append))
    for _ in range(50):
        PlantNode._on_progress(stub)
    assert lines == ['progress: sim time 1.000 s']
    stub._last_progress -= 5.0                  # one period later
    PlantNode._on_progress(stub)
    assert len(lines) == 2
