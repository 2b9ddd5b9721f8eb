"""SplitPlantSim: a world's robots stepped in several PyBullet worlds, one process each."""
import math
import os
import signal
import time

import pytest

from sim_bridge.physics.plant_sim import PlantSim, RobotSpec
from sim_bridge.physics.split_plant import (SplitPlantSim, footprint_m, outline_corners,
                                            pairs_that_could_touch, split_into_groups)
from sim_bridge.physics.terrain import RoughTerrainConfig, WorldConfig
from sim_bridge.plant import config as pc

ROUGH = WorldConfig(terrain='rough', rough=RoughTerrainConfig(extent_m=60.0, seed=3))


def _specs():
    return [RobotSpec('r1', (0.0, 0.0, 0.0), 'drive'),
            RobotSpec('r2', (-8.0, -6.0, 0.0), 'effort'),
            RobotSpec('r3', (-8.0, 6.0, 0.0), 'drive')]


def _drive(sim, k):
    """Commands of period k: every robot turning and speeding up and down."""
    sim.set_drive('r1', 2.0 + math.sin(0.05 * k), 0.2 * math.sin(0.02 * k))
    sim.set_effort('r2', 3000.0 * (1.0 + math.sin(0.03 * k)), 20.0 * math.cos(0.02 * k))
    if k % 50 < 10:
        sim.brake('r3')
    else:
        sim.set_drive('r3', 1.5, -0.2 * math.sin(0.02 * k))


def _states(sim, steps):
    out = []
    for k in range(steps):
        _drive(sim, k)
        sim.step()
        out.append([sim.state(n) for n in sim.robot_names])
    return out


@pytest.mark.parametrize('workers', [1, 2])
def test_robots_apart_move_exactly_as_in_one_world(workers):
    with PlantSim(ROUGH, _specs()) as one:
        expected = _states(one, 200)
    with SplitPlantSim(ROUGH, _specs(), workers=workers) as split:
        assert split.worlds == workers + 1
        assert split.robot_names == ['r1', 'r2', 'r3']
        assert split.drive_gains('r3') == one.drive_gains('r3')
        got = _states(split, 200)
        assert split.close_pairs == []
        assert split.time == pytest.approx(200 * 0.025)
    # bit for bit: floats compared with ==, every field of every state of every period
    assert got == expected


def _states_dispatched(sim, steps, order):
    """As _states, each robot's period started (dispatch) as its command is given."""
    out = []
    for k in range(steps):
        _drive(sim, k)
        for name in order:
            sim.dispatch(name)
        sim.step()
        out.append([sim.state(n) for n in sim.robot_names])
    return out


@pytest.mark.parametrize('ahead', [1, 2, 3])
def test_robots_stepped_ahead_move_exactly_as_in_one_world(ahead):
    with PlantSim(ROUGH, _specs()) as one:
        expected = _states(one, 200)
    with SplitPlantSim(ROUGH, _specs(), ahead=ahead) as split:
        # each robot ahead alone in a world of the one worker; the rest here in one world
        assert split.worlds == ahead + (1 if ahead < 3 else 0)
        assert split.ahead == ['r1', 'r2', 'r3'][:ahead]
        assert split.drive_gains('r2') == one.drive_gains('r2')
        got = _states_dispatched(split, 200, ['r2', 'r1', 'r3'])
        assert split.close_pairs == []
        assert split.time == pytest.approx(200 * 0.025)
    assert got == expected


def test_a_robot_stepped_ahead_keeps_the_command_its_period_began_with():
    with SplitPlantSim(WorldConfig(), _specs(), ahead=1) as split:
        split.set_drive('r1', 2.0, 0.0)
        split.dispatch('r1')
        with pytest.raises(ValueError, match="r1's period has begun"):
            split.set_drive('r1', 0.0, 0.0)
        split.set_drive('r3', 1.0, 0.0)       # r3 shares the plant's world: not begun
        split.dispatch('r3')                  # nothing to start: it steps in step()
        split.set_drive('r3', 1.5, 0.0)
        split.step()
        split.set_drive('r1', 1.0, 0.0)       # a new period: a new command
        split.step()


@pytest.mark.parametrize('kwargs, text', [
    ({'ahead': 4}, 'ahead must be an integer from 0 to the 3 robots'),
    ({'ahead': -1}, 'ahead must be an integer'),
    ({'ahead': True}, 'ahead must be an integer'),
    ({'ahead': 1, 'workers': 2}, 'workers must be 1'),
])
def test_bad_ahead_arguments_are_refused(kwargs, text):
    with pytest.raises(ValueError, match=text):
        SplitPlantSim(WorldConfig(), _specs(), **kwargs)


def test_about_seven_in_ten_robots_are_suggested_to_step_ahead():
    from sim_bridge.physics.split_plant import suggested_ahead
    assert [suggested_ahead(n) for n in (2, 3, 5, 10, 20)] == [1, 2, 4, 7, 14]
    for bad in (1, 0, True, 2.0):
        with pytest.raises(ValueError, match='at least 2 robots'):
            suggested_ahead(bad)


def test_robots_of_different_worlds_within_reach_are_named():
    # side by side 2.2 m apart (axle to axle): 0.3 m between their outlines
    specs = [RobotSpec('a', (0.0, 0.0, 0.0), 'effort'), RobotSpec('b', (0.0, 2.2, 0.0), 'effort')]
    with SplitPlantSim(WorldConfig(), specs, workers=1) as split:
        assert split.close_pairs == [('a', 'b')]
    far = [RobotSpec('a', (0.0, 0.0, 0.0), 'effort'), RobotSpec('b', (0.0, 5.0, 0.0), 'effort')]
    with SplitPlantSim(WorldConfig(), far, workers=1) as split:
        split.step()
        assert split.close_pairs == []


FOOT = footprint_m(RobotSpec('r', (0.0, 0.0, 0.0)))     # (rear, front, half width) [m]


def test_a_footprint_covers_the_chassis_and_the_wheels():
    prm = RobotSpec('r', (0.0, 0.0, 0.0)).params
    rear, front, half = FOOT
    assert rear <= 0.5 * (prm.wheelbase_m - prm.chassis_length_m) and rear <= -prm.wheel_radius_m
    assert front >= 0.5 * (prm.wheelbase_m + prm.chassis_length_m)
    assert front >= prm.wheelbase_m + prm.wheel_radius_m
    assert half >= 0.5 * prm.chassis_width_m and half >= 0.5 * (prm.track_m + prm.wheel_width_m)
    corners = outline_corners((1.0, 2.0, math.pi / 2), FOOT)   # heading +y
    assert corners[0] == pytest.approx((1.0 + half, 2.0 + rear))


@pytest.mark.parametrize('pose_b, close', [
    ((0.0, 5.0, 0.0), False),              # side by side, 5 m: about 3 m between them
    ((FOOT[1] - FOOT[0] + 0.4, 0.0, 0.0), True),   # nose to tail, 0.4 m gap
    ((FOOT[1] - FOOT[0] + 0.6, 0.0, 0.0), False),  # 0.6 m gap: beyond the 0.5 m margin
    ((-5.0, 0.0, 0.0), False),             # a column at rho 5 m (sim 1): 2 m gap
    ((2.0, 1.8, math.pi / 2), True),       # crossing ahead, turned: 0.3 m gap
    ((2.0, 2.0, math.pi / 4), True),       # turned 45 deg, its corner near a's side
    ((2.0, 4.0, math.pi / 4), False),
])
def test_pairs_within_reach_are_judged_by_their_outlines(pose_b, close):
    poses = {'a': (0.0, 0.0, 0.0), 'b': pose_b}
    feet = {'a': FOOT, 'b': FOOT}
    assert pairs_that_could_touch(poses, feet, {'a': 0, 'b': 1}) == ([('a', 'b')] if close else [])
    assert pairs_that_could_touch(poses, feet, {'a': 0, 'b': 0}) == []   # one world: contacts


def test_groups_are_contiguous_and_nearly_equal():
    assert split_into_groups(['a', 'b', 'c'], 2) == [['a', 'b'], ['c']]
    assert split_into_groups(list('abcdefghij'), 3) == [list('abcd'), list('efg'), list('hij')]
    assert split_into_groups(['a'], 4) == [['a']]
    with pytest.raises(ValueError, match='positive integer'):
        split_into_groups(['a'], 0)


@pytest.mark.parametrize('kwargs, text', [
    ({'workers': 3}, 'need more than 3 robots'),
    ({'workers': 0}, 'positive integer'),
    ({'workers': True}, 'positive integer'),
    ({'gui': True}, 'cannot draw'),
    ({'control_period': 0.0}, 'control_period must be in'),
])
def test_bad_arguments_are_refused_before_any_worker_starts(kwargs, text):
    with pytest.raises(ValueError, match=text):
        SplitPlantSim(WorldConfig(), _specs(), **kwargs)


def test_a_worker_world_refusing_its_robots_is_a_value_error():
    # r3 and r4 overlap: only the worker's world holds both, and its PlantSim refuses them
    specs = [RobotSpec('r1', (0.0, 0.0, 0.0)), RobotSpec('r2', (0.0, 10.0, 0.0)),
             RobotSpec('r3', (20.0, 0.0, 0.0)), RobotSpec('r4', (20.5, 0.0, 0.0))]
    with pytest.raises(ValueError, match="robots 'r3' and 'r4' overlap"):
        SplitPlantSim(WorldConfig(), specs, workers=1)


def test_bad_commands_are_refused_at_once_whichever_world_holds_the_robot():
    with SplitPlantSim(WorldConfig(), _specs(), workers=1) as split:
        with pytest.raises(ValueError, match='not finite|finite'):
            split.set_drive('r3', math.nan, 0.0)          # r3 lives in the worker
        with pytest.raises(ValueError, match="set_effort needs actuator 'effort'"):
            split.set_effort('r3', 1.0, 0.0)
        with pytest.raises(ValueError, match='unknown robot'):
            split.brake('r9')
        split.step()                                      # nothing bad was sent
        assert split.state('r3').v == pytest.approx(0.0, abs=0.05)


def test_a_dead_worker_is_a_clear_error_and_close_still_works():
    split = SplitPlantSim(WorldConfig(), _specs(), workers=1)
    try:
        split._workers[0].process.kill()
        split._workers[0].process.wait(5.0)
        with pytest.raises(RuntimeError, match='physics worker of r3 died'):
            split.step()
    finally:
        split.close()
    split.close()                                         # idempotent
    with pytest.raises(ValueError, match='closed'):
        split.step()


def test_a_hung_worker_is_stopped_and_named_instead_of_waited_for():
    split = SplitPlantSim(WorldConfig(), _specs(), workers=1, answer_timeout_s=0.5)
    try:
        worker = split._workers[0].process
        os.kill(worker.pid, signal.SIGSTOP)                # alive, never answering
        started = time.monotonic()
        with pytest.raises(RuntimeError, match=r'physics worker of r3 \(pid \d+\) did not '
                                               r'answer within 0.5 s; it was stopped'):
            split.step()
        assert time.monotonic() - started < 5.0
        assert worker.poll() is not None                   # killed, not left behind
    finally:
        split.close()


@pytest.mark.parametrize('timeout', [0, -1.0, math.inf, math.nan, True, '30'])
def test_the_answer_timeout_must_be_a_positive_number(timeout):
    with pytest.raises(ValueError, match='answer_timeout_s must be a positive number'):
        SplitPlantSim(WorldConfig(), _specs(), workers=1, answer_timeout_s=timeout)


def test_the_plant_parameter_is_read_and_checked():
    assert pc.build_config({'robots': ['r1', 'r2']}).settings.physics_workers == 0
    assert pc.build_config({'robots': ['r1', 'r2'],
                            'physics_workers': 1}).settings.physics_workers == 1
    with pytest.raises(pc.ConfigError, match='physics_workers'):
        pc.build_config({'robots': ['r1', 'r2'], 'physics_workers': -1})
    assert pc.build_config({'robots': ['r1', 'r2'],
                            'physics_ahead': 1}).settings.physics_ahead == 1
    with pytest.raises(pc.ConfigError, match='physics_ahead.*set physics_workers to 0'):
        pc.build_config({'robots': ['r1', 'r2'], 'physics_ahead': 1, 'physics_workers': 1})


def test_physics_alone_can_be_timed_with_workers():
    from sim_bridge.tools import bench_physics
    row = bench_physics.measure_world(WorldConfig(), _specs(), steps=5, repeats=1, workers=1)
    assert row['robots'] == 3 and row['rtf'] > 0.0 and math.isnan(row['raw_hz'])
    row = bench_physics.measure_world(WorldConfig(), _specs(), steps=5, repeats=1, ahead=2)
    assert row['robots'] == 3 and row['rtf'] > 0.0 and math.isnan(row['raw_rtf'])


def test_physics_alone_in_one_world_times_the_engine_inside_the_same_periods():
    import pybullet as p
    from sim_bridge.tools import bench_physics
    step = p.stepSimulation
    row = bench_physics.measure_world(WorldConfig(), _specs(), steps=20, repeats=1)
    assert p.stepSimulation is step                  # the timer is gone again
    # the engine is part of each period, so its rate is the higher; both of 20 periods
    assert row['raw_rtf'] > row['rtf'] > 0.0
    assert row['raw_hz'] == pytest.approx(row['raw_rtf'] / 0.025 * 6)
