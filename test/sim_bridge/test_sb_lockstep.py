"""Unit tests of the plant's pure bookkeeping: lockstep gate, watchdog, stats, stamps."""
import math

import pytest

from formation_base.stamps import period_to_ns
from hypothesis import given, strategies as st

from sim_bridge.plant import lockstep as ls
from sim_bridge.plant import conversions as rc

T_NS = 25_000_000


def gate(policy='hold', timeout=0.5):
    g = ls.LockstepGate(['r1', 'r2'], timeout, policy)
    g.open(0, wall_now=100.0)
    return g


def test_ready_only_when_every_robot_answered_the_current_stamp():
    g = gate()
    assert not g.ready() and g.missing() == ['r1', 'r2']
    assert g.offer('r2', 0, 'c2') == ls.ACCEPTED
    assert not g.ready() and g.missing() == ['r1']
    assert g.offer('r1', 0, 'c1') == ls.ACCEPTED
    assert g.ready()
    d = g.decide()
    assert d.commands == {'r1': 'c1', 'r2': 'c2'} and d.late == [] and d.stamp_ns == 0


def test_stale_future_and_unknown_commands_do_not_count():
    g = gate()
    g.decide()
    g.open(T_NS, 101.0)
    assert g.offer('r1', 0, 'old') == ls.STALE
    assert g.offer('r1', 2 * T_NS, 'next') == ls.FUTURE
    assert g.offer('r1', T_NS + 1, 'off-grid') == ls.FUTURE
    assert g.offer('r9', T_NS, 'who') == ls.UNKNOWN
    assert g.missing() == ['r1', 'r2'] and not g.ready()


def test_repeat_for_same_stamp_replaces():
    g = gate()
    g.offer('r1', 0, 'a')
    g.offer('r1', 0, 'b')
    g.offer('r2', 0, 'c')
    assert g.decide().commands['r1'] == 'b'


def test_timeout_deadline_and_hold_policy_reuse_last_applied_command():
    g = gate('hold', timeout=0.5)
    g.offer('r1', 0, 'a1')
    g.offer('r2', 0, 'a2')
    g.decide()
    g.open(T_NS, 200.0)
    assert g.deadline() == pytest.approx(200.5)
    assert not g.timed_out(200.49)
    assert g.timed_out(200.5)
    g.offer('r1', T_NS, 'b1')
    d = g.decide()
    assert d.commands == {'r1': 'b1', 'r2': 'a2'}
    assert d.late == ['r2'] and d.newly_late == ['r2'] and d.resumed == []


def test_stop_policy_brakes_the_late_robot():
    g = gate('stop')
    g.offer('r1', 0, 'a1')
    d = g.decide()
    assert d.commands == {'r1': 'a1', 'r2': None}
    assert g.held('r2') is None


def test_late_reported_once_per_episode_then_resumed():
    g = gate()
    d0 = g.decide()
    assert d0.newly_late == ['r1', 'r2']
    g.open(T_NS, 1.0)
    g.offer('r1', T_NS, 'x')
    d1 = g.decide()
    assert d1.late == ['r2'] and d1.newly_late == [] and d1.resumed == ['r1']
    g.open(2 * T_NS, 2.0)
    g.offer('r1', 2 * T_NS, 'x')
    g.offer('r2', 2 * T_NS, 'y')
    d2 = g.decide()
    assert d2.late == [] and d2.resumed == ['r2']


def test_rejected_content_counts_as_answer_and_keeps_held_command():
    g = gate()
    g.offer('r1', 0, 'good1')
    g.offer('r2', 0, 'good2')
    g.decide()
    g.open(T_NS, 1.0)
    assert g.offer('r1', T_NS, None, reject=True) == ls.ACCEPTED
    g.offer('r2', T_NS, 'new2')
    assert g.ready()
    assert g.decide().commands == {'r1': 'good1', 'r2': 'new2'}


def test_rejected_repeat_does_not_overwrite_a_good_command_for_the_same_stamp():
    g = gate()
    g.offer('r1', 0, 'good')
    g.offer('r1', 0, None, reject=True)
    g.offer('r2', 0, 'x')
    assert g.decide().commands['r1'] == 'good'


def test_stamps_must_increase_and_policy_timeout_are_validated():
    g = gate()
    with pytest.raises(ValueError, match='increase'):
        g.open(0, 1.0)
    with pytest.raises(ValueError, match='missing_command_policy'):
        g.policy = 'coast'
    assert g.policy == 'hold'
    for bad in (0.0, -1.0, math.nan, math.inf, 'x', True):
        with pytest.raises(ValueError, match='lockstep_timeout'):
            g.timeout_s = bad
    assert g.timeout_s == 0.5
    g.timeout_s = 2
    assert g.timeout_s == 2.0


@pytest.mark.parametrize('robots, rule', [
    ([], 'at least one'), (['r1', 'r1'], 'distinct'), (['r1', ''], 'non-empty'),
    ('r1', 'list'), ([3], 'non-empty strings')])
def test_bad_robot_lists_are_refused(robots, rule):
    with pytest.raises(ValueError, match=rule):
        ls.LockstepGate(robots, 1.0)
    with pytest.raises(ValueError, match=rule):
        ls.CommandWatchdog(robots, 1.0)


def test_watchdog_trips_once_and_resumes():
    w = ls.CommandWatchdog(['r1', 'r2'], 0.3)
    assert w.braked('r1') and w.braked('r2')       # never heard from: braked
    assert w.note_command('r1', 10.1) is False
    assert not w.braked('r1')
    assert w.check(10.39) == []
    assert w.check(10.41) == ['r1']                # r1 silent since 10.1
    assert w.check(11.0) == []                     # reported once per episode
    assert w.braked('r2')                          # never heard: braked, never "tripped"
    assert w.braked('r1')
    assert w.note_command('r1', 11.0) is True      # resumed
    assert not w.braked('r1')
    assert w.check(11.2) == []
    with pytest.raises(ValueError, match='unknown robot'):
        w.note_command('r3', 11.0)


def test_period_to_ns_is_exact_and_refuses_bad_periods():
    assert period_to_ns(0.025) == 25_000_000
    assert period_to_ns(0.01) == 10_000_000
    for bad in (0.0, -0.025, math.nan, math.inf, 1.5e-10):
        with pytest.raises(ValueError, match='control_period'):
            period_to_ns(bad)
    with pytest.raises(ValueError, match='whole number of nanoseconds'):
        period_to_ns(0.0250000004)


def test_run_stats_count_from_the_first_state_with_start_up_apart():
    s = ls.RunStats(T_NS, created_wall=2.0)
    assert s.startup_s is None
    s.start(5.0)
    s.start(6.0)                 # the first state went out at 5.0: later calls change nothing
    assert s.startup_s == pytest.approx(3.0)
    for _ in range(400):
        s.count_step()
    out = s.summary(wall_now=7.0)
    assert out['sim_time_s'] == pytest.approx(10.0)
    assert out['real_time_factor'] == pytest.approx(5.0)
    assert out['steps_per_s'] == pytest.approx(200.0)
    assert '400 steps' in s.format(7.0)


def test_run_report_round_trips_its_timing():
    report = ls.RunReport(mode='lockstep', policy='wait', steps=400, late_steps=[],
                          outcome='completed', robots=('r1',),
                          timing={'startup_s': 1.5, 'sim_time_s': 10.0, 'wall_s': 2.0,
                                  'real_time_factor': 5.0})
    back = ls.RunReport.from_key_values(report.to_key_values())
    assert back.timing == report.timing and back.fully_lockstep


@given(st.integers(min_value=0, max_value=2**62))
def test_stamp_round_trip_is_exact(stamp_ns):
    assert rc.time_to_ns(rc.ns_to_time(stamp_ns)) == stamp_ns


def test_stamps_of_consecutive_steps_differ_by_exactly_one_period():
    stamps = [rc.ns_to_time(k * T_NS) for k in range(1000)]
    diffs = {rc.time_to_ns(b) - rc.time_to_ns(a) for a, b in zip(stamps, stamps[1:])}
    assert diffs == {T_NS}
    assert (stamps[40].sec, stamps[40].nanosec) == (1, 0)


def test_ns_to_time_refuses_negative_and_float():
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match='stamp'):
            rc.ns_to_time(bad)


# ---- policy wait (the default): never step without every command; a stall names whom

def test_wait_is_the_default_policy_and_stall_timeout_is_validated():
    g = ls.LockstepGate(['r1'], 1.0)
    assert g.policy == 'wait' and g.waits and g.stall_timeout_s == 30.0
    for bad in (0.0, -1.0, math.nan, math.inf, 'x', True):
        with pytest.raises(ValueError, match='stall_timeout'):
            ls.LockstepGate(['r1'], 1.0, 'wait', bad)
        with pytest.raises(ValueError, match='stall_timeout'):
            g.stall_timeout_s = bad
    g.stall_timeout_s = 3
    assert g.stall_timeout_s == 3.0


@given(st.lists(st.tuples(st.sampled_from(['r1', 'r2', 'r3', 'r9']),
                          st.integers(min_value=-2, max_value=2), st.booleans()),
                max_size=12),
       st.floats(min_value=0.0, max_value=1e6, allow_nan=False))
def test_wait_policy_never_decides_with_a_missing_robot(offers, elapsed):
    g = ls.LockstepGate(['r1', 'r2', 'r3'], 0.5, 'wait', 30.0)
    g.open(10 * T_NS, wall_now=0.0)
    for robot, offset, reject in offers:
        g.offer(robot, (10 + offset) * T_NS, f'{robot}@{offset}', reject=reject)
    answered = {r for r, offset, _ in offers if offset == 0 and r != 'r9'}
    missing = [r for r in ('r1', 'r2', 'r3') if r not in answered]
    assert g.missing() == missing
    assert not g.timed_out(elapsed)           # the wait policy has no "step anyway"
    if missing:
        assert not g.ready()
        with pytest.raises(ls.LockstepStall, match='not stepping'):
            g.decide()
        assert g.late_steps == [] and g.missing() == missing   # nothing changed
        assert g.stalled(elapsed) == (elapsed >= 30.0)
    else:
        assert g.ready() and not g.stalled(elapsed)
        d = g.decide()
        assert d.late == [] and set(d.commands) == {'r1', 'r2', 'r3'}
        assert g.late_steps == []


def test_stall_names_the_missing_robots_and_the_stamp():
    g = ls.LockstepGate(['r1', 'r2', 'r3'], 1.0, 'wait', 3.0)
    g.open(0, wall_now=50.0)
    for r in ('r1', 'r2', 'r3'):
        g.offer(r, 0, 'c')
    g.decide()
    g.open(7 * T_NS, wall_now=60.0)
    g.offer('r2', 7 * T_NS, 'c')
    assert g.deadline() == pytest.approx(63.0)
    assert not g.stalled(62.99) and g.stalled(63.0)
    stall = g.stall(64.5)
    assert stall == ls.Stall(7 * T_NS, ('r1', 'r3'), 4.5)
    assert stall.describe() == 'no command stamped 0.175 s from r1, r3 after 4.5 s of wall time'
    # The missing command arriving in time ends the wait normally.
    g.offer('r1', 7 * T_NS, 'c')
    g.offer('r3', 7 * T_NS, 'c')
    assert g.ready() and not g.stalled(1e9)
    assert g.decide().late == []


def test_a_repeated_command_after_the_step_cannot_step_again():
    g = gate('wait')
    g.offer('r1', 0, 'a')
    g.offer('r2', 0, 'b')
    g.decide()
    g.offer('r1', 0, 'a')          # repeat, the gate not yet reopened (a pause)
    g.offer('r2', 0, 'b')
    assert not g.ready()


def test_hold_policy_records_every_late_step_for_the_report():
    g = gate('hold', timeout=0.5)
    g.offer('r1', 0, 'a')
    g.offer('r2', 0, 'b')
    g.decide()
    for k in (1, 2, 3):
        g.open(k * T_NS, 100.0 + k)
        g.offer('r1', k * T_NS, 'a')
        if k != 2:
            g.offer('r2', k * T_NS, 'b')
        else:
            assert not g.stalled(1e9) and g.timed_out(100.0 + k + 0.5)
        g.decide()
    assert g.late_steps == [(2 * T_NS, ('r2',))]


def test_run_report_says_whether_the_run_was_fully_lockstep_and_round_trips():
    clean = ls.RunReport('lockstep', 'wait', 800, [], 'completed', robots=('r1', 'r2'))
    assert clean.fully_lockstep
    assert clean.describe() == "fully lockstep: each of the 800 steps had every robot's command"
    late = ls.RunReport('lockstep', 'hold', 800, [(0, ('r2',)), (25_000_000, ('r1', 'r2'))],
                        'completed', robots=('r1', 'r2'))
    assert not late.fully_lockstep and late.late_count('r2') == 2
    assert late.describe() == ("NOT fully lockstep: 2 of 800 steps without every command "
                               "(policy 'hold'; late: r1 1, r2 2) at t = 0, 0.025 s")
    stalled = ls.RunReport('lockstep', 'wait', 40, [], 'stalled',
                           ls.Stall(1_000_000_000, ('r2',), 3.0), ('r1', 'r2'))
    assert 'stalled: no command stamped 1 s from r2' in stalled.describe()
    realtime = ls.RunReport('realtime', 'wait', 40, [], 'completed', robots=('r1',))
    assert not realtime.fully_lockstep and 'not lockstep' in realtime.describe()
    for report in (clean, late, stalled, realtime):
        kv = dict(report.to_key_values())
        assert kv['fully_lockstep'] == ('true' if report.fully_lockstep else 'false')
        back = ls.RunReport.from_key_values(report.to_key_values())
        assert back.describe() == report.describe()
        assert back.late_steps == report.late_steps and back.stall == report.stall
    assert dict(late.to_key_values())['late_stamps'] == '0,0.025'


def test_run_report_caps_the_listed_stamps_but_not_the_count():
    steps = [(k * T_NS, ('r2',)) for k in range(ls.MAX_LISTED_STAMPS + 5)]
    report = ls.RunReport('lockstep', 'stop', 5000, steps, 'completed', robots=('r2',))
    kv = dict(report.to_key_values())
    assert kv['late_steps'] == str(ls.MAX_LISTED_STAMPS + 5)
    assert kv['late_stamps_truncated'] == 'true'
    assert len(kv['late_stamps'].split(',')) == ls.MAX_LISTED_STAMPS
    back = ls.RunReport.from_key_values(report.to_key_values())
    assert back.late_step_count == ls.MAX_LISTED_STAMPS + 5 and not back.fully_lockstep


@given(st.integers(min_value=0, max_value=2**62))
def test_report_stamps_are_exact(stamp_ns):
    assert ls.parse_stamp(ls.format_stamp(stamp_ns)) == stamp_ns


# ---- RunPhase: the plant's run phase

def test_run_phase_of_a_normal_lockstep_run_with_a_pause_and_the_final_wait():
    phase = ls.RunPhase()
    seen = [phase.phase]
    phase.pause(wall_now=10.0)            # start_paused: t = 0 held back
    seen.append(phase.phase)
    assert phase.is_paused and phase.paused_since == 10.0
    phase.resume()
    seen.append(phase.phase)
    assert not phase.is_paused and phase.paused_since is None
    phase.pause(wall_now=12.5)            # an event's pause_at
    assert phase.paused_since == 12.5
    phase.resume()
    phase.begin_final_wait()              # duration reached
    seen.append(phase.phase)
    assert phase.in_final_wait and not phase.finished and phase.outcome == 'running'
    phase.finish('completed')
    seen.append(phase.phase)
    assert seen == [ls.STARTING, ls.PAUSED, ls.STEPPING, ls.FINAL_WAIT, ls.FINISHED]
    assert phase.finished and phase.outcome == 'completed' and phase.stall is None


def test_run_phase_real_time_run_starts_stepping_and_completes_without_final_wait():
    phase = ls.RunPhase()
    phase.start_stepping()
    assert phase.phase == ls.STEPPING
    phase.finish('completed')
    assert phase.finished and phase.outcome == 'completed'


def test_run_phase_stall_in_the_final_wait_keeps_the_stall():
    phase = ls.RunPhase()
    phase.start_stepping()
    phase.begin_final_wait()
    stall = ls.Stall(T_NS, ('r2',), 30.0)
    phase.finish('stalled', stall)
    assert phase.outcome == 'stalled' and phase.stall is stall


@pytest.mark.parametrize('phase_name', ['starting', 'paused', 'stepping', 'final_wait'])
def test_run_phase_a_signal_ends_any_unfinished_phase(phase_name):
    phase = _phase_at(phase_name)
    phase.finish('interrupted')
    assert phase.finished and phase.outcome == 'interrupted' and phase.paused_since is None


def _phase_at(name):
    phase = ls.RunPhase()
    if name == 'paused':
        phase.pause(1.0)
    elif name in ('stepping', 'final_wait', 'finished'):
        phase.start_stepping()
        if name == 'final_wait':
            phase.begin_final_wait()
        elif name == 'finished':
            phase.finish('completed')
    assert phase.phase == name
    return phase


ILLEGAL = [
    ('starting', 'resume'), ('starting', 'final_wait'), ('starting', 'completed'),
    ('starting', 'stalled'),
    ('paused', 'pause'), ('paused', 'start'), ('paused', 'final_wait'),
    ('paused', 'completed'), ('paused', 'stalled'),
    ('stepping', 'start'), ('stepping', 'resume'),
    ('final_wait', 'start'), ('final_wait', 'pause'), ('final_wait', 'resume'),
    ('final_wait', 'final_wait'),
    ('finished', 'start'), ('finished', 'pause'), ('finished', 'resume'),
    ('finished', 'final_wait'), ('finished', 'completed'), ('finished', 'stalled'),
    ('finished', 'interrupted')]


@pytest.mark.parametrize('name, transition', ILLEGAL)
def test_run_phase_refuses_impossible_transitions_and_stays_put(name, transition):
    phase = _phase_at(name)
    do = {'start': phase.start_stepping, 'pause': lambda: phase.pause(5.0),
          'resume': phase.resume, 'final_wait': phase.begin_final_wait,
          'completed': lambda: phase.finish('completed'),
          'stalled': lambda: phase.finish('stalled', ls.Stall(0, ('r1',), 1.0)),
          'interrupted': lambda: phase.finish('interrupted')}[transition]
    before = (phase.phase, phase.paused_since, phase.outcome)
    with pytest.raises(ls.PhaseError, match=f'impossible while {name}'):
        do()
    assert (phase.phase, phase.paused_since, phase.outcome) == before


def test_run_phase_refuses_unknown_outcomes_and_a_stall_without_its_outcome():
    phase = _phase_at('stepping')
    with pytest.raises(ls.PhaseError, match='unknown outcome'):
        phase.finish('running')
    with pytest.raises(ls.PhaseError, match='stall'):
        phase.finish('stalled')
    with pytest.raises(ls.PhaseError, match='stall'):
        phase.finish('completed', ls.Stall(0, ('r1',), 1.0))
    assert phase.phase == ls.STEPPING and phase.outcome == 'running'


def test_run_stats_count_real_time_ticks_later_than_one_and_a_half_periods():
    s = ls.RunStats(T_NS, created_wall=0.0)
    assert s.tick_figures() == {}            # lockstep: no ticks, no figures
    for wall in (1.0, 1.025, 1.0501, 1.0875, 1.1125, 1.2):   # gaps 25, 25, 37.4, 25, 87.5 ms
        s.note_tick(wall)
    figures = s.tick_figures()
    assert figures['late_ticks'] == 1
    assert figures['max_tick_gap_s'] == pytest.approx(0.0875)
    assert '1 late ticks of 6' in s.format(1.2)
    report = ls.RunReport(mode='realtime', policy='wait', steps=6, late_steps=[],
                          timing={'wall_s': 0.2, 'sim_time_s': 0.15, 'real_time_factor': 0.75,
                                  **figures})
    back = ls.RunReport.from_key_values(report.to_key_values())
    assert back.timing['late_ticks'] == 1
