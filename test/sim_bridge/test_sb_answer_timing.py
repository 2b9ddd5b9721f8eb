"""The plant's real-time answer timing (plant.answer_timing): latency from a state to the
command that answers it, late answers, late ticks, counted once every robot answered."""
import math

import pytest

from sim_bridge.plant.answer_timing import BIN_MS, AnswerTiming

T_NS = 25_000_000
MS = 1_000_000


def drive(timing, steps, latency_ms, start_step=0, wall0=10**12, skip=()):
    """Steps k = start_step .. start_step + steps - 1 on time; each robot answers after
    latency_ms[robot] unless (robot, k) is in skip."""
    for k in range(start_step, start_step + steps):
        sent = wall0 + k * T_NS
        timing.states_sent(k * T_NS, {r: sent for r in timing.robots})
        for robot, lat in latency_ms.items():
            if (robot, k) not in skip:
                timing.answer_received(robot, k * T_NS, sent + round(lat * MS))


def test_nothing_counts_until_every_robot_has_answered():
    timing = AnswerTiming(['r1', 'r2'], T_NS)
    drive(timing, 5, {'r1': 3.0})                 # r2 silent: start-up
    assert not timing.every_robot_answered and timing.figures() == {}
    assert timing.format() == ''
    drive(timing, 1, {'r1': 3.0, 'r2': 4.0}, start_step=5)
    assert timing.every_robot_answered and timing.figures() == {}   # counts from the next
    drive(timing, 40, {'r1': 3.0, 'r2': 4.0}, start_step=6)
    f = timing.figures()
    assert f['states'] == 80 and f['answers'] == 80 and f['late_answers'] == 0
    assert f['ticks'] == 39 and f['late_ticks'] == 0
    assert f['window_s'] == pytest.approx(39 * 0.025)
    assert f['real_time_factor'] == pytest.approx(1.0)
    assert f['latency_median_ms'] == pytest.approx(3.0, abs=BIN_MS)   # the lower middle
    assert f['latency_max_ms'] == pytest.approx(4.0)


def test_a_command_not_in_before_the_next_state_is_late_and_its_latency_kept():
    timing = AnswerTiming(['r1'], T_NS)
    drive(timing, 1, {'r1': 2.0})                 # heard: counting starts
    drive(timing, 10, {'r1': 2.0}, start_step=1, skip={('r1', 4), ('r1', 7)})
    # r1's answer to state 7 comes 30 ms after it, after state 8 went out.
    timing.answer_received('r1', 7 * T_NS, 10**12 + 7 * T_NS + 30 * MS)
    f = timing.figures()
    assert f['late_answers'] == 2                 # states 4 (never answered) and 7
    assert f['answers'] == 9 and f['latency_max_ms'] == pytest.approx(30.0)
    assert f['states'] == 10
    # A repeat of an answer already taken, or one for a state long gone: not counted.
    timing.answer_received('r1', 7 * T_NS, 10**12 + 12 * T_NS)
    timing.answer_received('r1', 0, 10**12 + 12 * T_NS)
    assert timing.figures()['answers'] == 9


def test_late_ticks_and_the_real_time_factor_of_a_plant_that_falls_behind():
    timing = AnswerTiming(['r1'], T_NS)
    wall = 10**12
    timing.answer_received('r1', 0, wall)         # heard before any state: start-up
    for k in range(20):
        gap = 2 * T_NS if k % 5 == 4 else T_NS    # every fifth step comes a period late
        wall += gap
        timing.states_sent(k * T_NS, {'r1': wall})
        timing.answer_received('r1', k * T_NS, wall + MS)
    f = timing.figures()
    assert f["ticks"] == 19 and f["late_ticks"] == 4     # k = 4, 9, 14, 19
    assert f["missed_periods"] == 4                       # 19 steps in 23 periods
    assert f["real_time_factor"] == pytest.approx(19 / 23)    # 19 periods in 23


def test_periods_missed_without_a_late_tick_are_counted():
    # The plant's timer is an absolute grid that skips a period once a step runs a whole
    # period behind it: steps 1.2-1.4 periods apart (never late by the 1.5-period rule)
    # lose a period every three steps, as a loaded real-time plant can.
    timing = AnswerTiming(['r1'], T_NS)
    timing.answer_received('r1', 0, 10**12)
    wall = 10**12
    for k in range(31):
        if k:
            wall += (6 * T_NS) // 5 if k % 3 == 0 else (7 * T_NS) // 5   # 4 T a 3 steps
        timing.states_sent(k * T_NS, {'r1': wall})
    f = timing.figures()
    assert f['late_ticks'] == 0 and f['ticks'] == 30
    assert f['missed_periods'] == 10                      # 30 steps in 40 periods
    assert f['real_time_factor'] == pytest.approx(30 / 40)
    assert '0 late ticks of 30; 10 periods missed; real-time factor 0.750' in timing.format()


def test_percentiles_follow_the_latency_distribution():
    timing = AnswerTiming(['r1'], T_NS)
    drive(timing, 1, {'r1': 1.0})
    for k in range(1, 101):                       # latencies 1 .. 100 ms
        sent = 10**12 + k * T_NS
        timing.states_sent(k * T_NS, {'r1': sent})
        timing.answer_received('r1', k * T_NS, sent + k * MS)
    assert timing.latency_percentile_ms(50) == pytest.approx(50.0, abs=2 * BIN_MS)
    assert timing.latency_percentile_ms(99) == pytest.approx(99.0, abs=2 * BIN_MS)
    line = timing.format()
    assert 'median 50.0' in line and 'p99 99.0' in line and 'max 100.0 ms' in line
    assert math.isnan(AnswerTiming(['r1'], T_NS).latency_percentile_ms(50))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='at least one robot'):
        AnswerTiming([], T_NS)
    with pytest.raises(ValueError, match='period_ns'):
        AnswerTiming(['r1'], 0)
    with pytest.raises(ValueError, match="unknown robot 'r9'"):
        AnswerTiming(['r1'], T_NS).answer_received('r9', 0, 0)
