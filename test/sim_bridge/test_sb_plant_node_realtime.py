"""The plant node in real time: it steps on the wall clock, holds the last command, and
its watchdog brings a robot whose commands stop to rest."""
import math
import re

import pytest

from plant_fixtures import PlantClient, PlantProcess, T_NS, speed
from sim_bridge.plant.answer_timing import EVERY_ROBOT_ANSWERED

pytestmark = pytest.mark.integration


def test_watchdog_brakes_a_robot_whose_commands_stop(tmp_path):
    robots = {'r1': 'effort', 'r2': 'drive'}
    params = {'robots': list(robots), 'mode': 'realtime', 'command_timeout': 0.3,
              'progress_period': 0.0, 'marker_period': 0.0, 'world': {'settle_time': 0.1},
              'r1': {'actuator': 'effort', 'initial_pose': [0.0, 0.0, 0.0]},
              'r2': {'actuator': 'drive', 'initial_pose': [0.0, -8.0, 0.0]}}
    client = PlantClient(robots)
    try:
        with PlantProcess(tmp_path, params) as plant:
            assert client.wait_for_plant(), plant.log()
            # Real time: the plant steps without any command.
            assert client.spin_until(lambda: client.last_stamp('r1') >= 10 * T_NS, 5.0)
            # Drive both for ~1.5 s of wall time, one command per received state.
            client.responder = lambda robot, stamp, odom: (
                (3000.0, 0.0) if robot == 'r1' else (3.0, 0.0))
            assert client.spin_until(lambda: speed(client.odom['r1'][-1]) > 1.0
                                     and speed(client.odom['r2'][-1]) > 1.0, 10.0), plant.log()
            assert 'watchdog: no command from' not in plant.log()
            # r1 falls silent, r2 keeps going.
            client.responder = lambda robot, stamp, odom: (3.0, 0.0) if robot == 'r2' else None
            v1_before = speed(client.odom['r1'][-1])
            assert client.spin_until(lambda: abs(speed(client.odom['r1'][-1])) < 0.05, 8.0), \
                f'r1 still at {speed(client.odom["r1"][-1])} m/s (was {v1_before})\n{plant.log()}'
            log = plant.log()
            assert 'watchdog: no command from r1' in log and 'from r2' not in log, log
            assert log.count('watchdog: no command from r1') == 1       # logged once
            client.spin_for(0.5)
            assert abs(speed(client.odom['r1'][-1])) < 0.05             # stays at rest
            assert speed(client.odom['r2'][-1]) > 1.0                   # r2 unaffected
            r1 = client.odom['r1'][-1].pose.pose.position
            assert math.isfinite(r1.x) and 0.0 < r1.x < 30.0
            # Commands resume: logged once, the robot drives again.
            client.responder = lambda robot, stamp, odom: (
                (3000.0, 0.0) if robot == 'r1' else (3.0, 0.0))
            assert client.spin_until(lambda: speed(client.odom['r1'][-1]) > 0.3, 8.0)
            assert plant.log().count('watchdog: commands from r1 resumed') == 1
            # Stamps are simulation time on the T grid (the plant does not stamp wall time).
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                      for m in client.odom['r2']]
            assert all(s % T_NS == 0 for s in stamps)
            assert all(b > a for a, b in zip(stamps, stamps[1:]))
            assert stamps[-1] < 60 * 10**9
            assert plant.stop() == 0
            # The plant timed the answers from the first state after both had answered:
            # r1's silence lasted more than the watchdog's 0.3 s of simulation time: every
            # state of it was late (how many of the rest were depends on this machine).
            log = plant.log()
            assert log.count(EVERY_ROBOT_ANSWERED) == 1, log[-3000:]
            timed = re.findall(r'answers over ([\d.]+) s since every robot answered: '
                               r'odom->command median ([\d.]+) ms.*?; (\d+) of (\d+) late', log)
            assert timed, log[-3000:]
            window_s, median_ms, late, states = timed[-1]
            assert float(window_s) > 0.5 and float(median_ms) > 0.0
            assert 0.3 / 0.025 <= int(late) <= int(states)
            # Python's garbage collector was off from then on (realtime_hold_gc) and ran
            # once at the stop; stepping made no cycle for it to find.
            assert f'{EVERY_ROBOT_ANSWERED}; answer timing counts from the next state; ' \
                'garbage collector off while stepping' in log, log[-3000:]
            held = re.findall(r'garbage collector held off for ([\d.]+) s of stepping; the '
                              r'full collection after it found (\d+) unreachable', log)
            assert held and float(held[-1][0]) > 0.5, log[-3000:]
    finally:
        client.close()
