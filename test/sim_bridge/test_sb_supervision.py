"""The launcher's supervision policy (pure): who comes back after a death, when, with what."""
import argparse

import pytest

from sim_bridge.run import launcher
from sim_bridge.run.scenario import ScenarioError, load_scenario
from sim_bridge.run.supervision import (CARRY_ON, END_RUN, RESPAWN, ParameterMemory,
                                        RespawnBook, SupervisionError, SupervisionPolicy,
                                        policy_from_mapping)


def book(policy='respawn', delay=1.0, limit=2):
    return RespawnBook(SupervisionPolicy(policy, delay, limit), plant_host='plant',
                       carry_on=['recorder'])


def test_respawn_restarts_after_the_delay_up_to_the_limit():
    b = book()
    first = b.decide('r2/inner_loop', -9, now_s=10.0, sim_s=8.0)
    assert first.decision.action == RESPAWN and first.decision.restart == 1
    assert first.decision.at_s == pytest.approx(11.0)
    assert b.waiting() == ['r2/inner_loop'] and 'r2/inner_loop' in b.handled()
    assert b.due(10.9) == [] and b.due(11.0) == [first]
    first.restarted_wall_s = 11.0
    assert b.waiting() == [] and b.due(12.0) == []
    second = b.decide('r2/inner_loop', -9, now_s=20.0, sim_s=18.0)
    assert second.decision.restart == 2
    second.restarted_wall_s = 21.0
    third = b.decide('r2/inner_loop', 1, now_s=30.0, sim_s=28.0)
    assert third.decision.action == END_RUN and 'limit' in third.decision.reason
    # The limit counts per process.
    assert b.decide('r2/virtual_robot', -9, 31.0, 29.0).decision.action == RESPAWN


def test_the_plant_never_comes_back_and_the_recorder_is_carried_on_without():
    b = book()
    assert b.decide('plant', -9, 1.0, 1.0).decision.action == END_RUN
    rec = b.decide('recorder', -9, 1.0, 1.0)
    assert rec.decision.action == CARRY_ON and '--recover' in rec.decision.reason
    assert 'recorder' in b.handled()


def test_policy_fail_ends_the_run_at_the_first_death():
    b = book('fail')
    record = b.decide('r2/kinematic_controller', -9, 5.0, 4.0)
    assert record.decision.action == END_RUN
    assert 'died (exit code -9) at t = 4.00 s' in record.describe()


def test_a_restarted_record_describes_when():
    b = book()
    r = b.decide('r2', -9, now_s=10.0, sim_s=8.0)
    r.restarted_wall_s, r.restarted_sim_s = 11.5, 9.25
    assert r.describe() == ('r2 died (exit code -9) at t = 8.00 s: restarted (1 of its '
                            'restarts) at t = 9.25 s, 1.50 s of wall time later')


@pytest.mark.parametrize('kwargs, rule', [
    ({'policy': 'retry'}, 'one of fail, respawn'),
    ({'policy': 'respawn', 'delay_s': -1.0}, 'delay'),
    ({'policy': 'respawn', 'delay_s': float('nan')}, 'delay'),
    ({'policy': 'respawn', 'limit': 2.5}, 'limit'),
    ({'policy': 'respawn', 'limit': True}, 'limit'),
])
def test_bad_policies_are_refused_with_the_reason(kwargs, rule):
    with pytest.raises(SupervisionError, match=rule):
        SupervisionPolicy(**kwargs)


def test_the_scenario_field_is_checked(tmp_path):
    assert policy_from_mapping({'policy': 'respawn', 'respawn_limit': 5}, 'x').limit == 5
    with pytest.raises(SupervisionError, match='unknown field'):
        policy_from_mapping({'policy': 'respawn', 'delay': 1}, 'x')
    (tmp_path / 'params.yaml').write_text('{}\n')
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text('scenario:\n  duration: 5\n  params: params.yaml\n'
                        '  robots: {r1: {role: leader}}\n'
                        '  supervision: {policy: respawn, respawn_delay: 0.5}\n')
    assert load_scenario(scenario).supervision == SupervisionPolicy('respawn', 0.5)
    scenario.write_text(scenario.read_text().replace('respawn_delay: 0.5', 'respawn_delay: x'))
    with pytest.raises(ScenarioError, match='supervision.*delay'):
        load_scenario(scenario)


def _args(**kw):
    base = dict(realtime=False, supervision=None, respawn_delay=None, respawn_limit=None)
    base.update(kw)
    return argparse.Namespace(**base)


class _Scenario:
    supervision = None


def test_the_default_policy_is_fail_in_lockstep_and_respawn_in_real_time():
    assert launcher.supervision_policy(_args(), _Scenario()).policy == 'fail'
    assert launcher.supervision_policy(_args(realtime=True), _Scenario()).policy == 'respawn'
    sc = _Scenario()
    sc.supervision = SupervisionPolicy('respawn', 2.0, 1)
    chosen = launcher.supervision_policy(_args(respawn_limit=4), sc)
    assert chosen == SupervisionPolicy('respawn', 2.0, 4)          # options win, per field
    assert launcher.supervision_policy(_args(supervision='fail'), sc).policy == 'fail'
    with pytest.raises(ScenarioError, match='--supervision'):
        launcher.supervision_policy(_args(respawn_delay=-3.0), sc)


def test_parameter_memory_keeps_the_changes_per_node_for_a_restart():
    memory = ParameterMemory()
    memory.note('/r2/virtual_robot', [('rho', 6.0), ('phi', -1.5)])
    memory.note('r2/virtual_robot', [('rho', 7.0)])
    memory.note('/r3/virtual_robot', [('leader', 'r2')])
    assert memory.params_file(['r2/virtual_robot', 'r2/inner_loop']) == {
        '/r2/virtual_robot': {'ros__parameters': {'rho': 7.0, 'phi': -1.5}}}
    assert memory.params_file(['r2/inner_loop']) == {}


def test_the_summary_counts_watchdog_brakes_per_robot_and_lists_the_first():
    from sim_bridge.run.monitor import watchdog_lines
    events = [(1.0 + 0.1 * i, 'plant: watchdog r2', 'braked: x' if i % 2 == 0 else 'commands resumed')
              for i in range(10)] + [(3.0, 'plant: watchdog r1', 'braked: x')]
    lines = watchdog_lines(events)
    assert lines[0] == '- plant: watchdog r1: braked 1 time(s): t = 3.000 s braked: x'
    assert lines[1].startswith('- plant: watchdog r2: braked 5 time(s): t = 1.000 s braked: x; ')
    assert lines[1].endswith("(6 more in the bag's /diagnostics)")


def test_the_drill_finds_the_silence_a_fault_caused_and_the_recovery():
    from sim_bridge.tools.fault_drill import command_gap, recovery
    stamps = [i * 0.025 for i in range(400)]                 # 0 .. 9.975 s
    stamps = [s for s in stamps if not 2.0 < s < 3.5]         # silent from 2.0 to 3.5 s
    assert command_gap(stamps, after_s=1.5) == pytest.approx((2.0, 3.5))
    assert command_gap(stamps, after_s=5.0) == (pytest.approx(9.975), None)
    errors = [(t, 2.0 if t < 6.0 else 0.1) for t in stamps]
    assert recovery(errors, 2.0, 0.5).startswith('yes, 4.0 s after the fault (peak 2.00 m)')
    assert recovery([(t, 1.0) for t in stamps], 2.0, 0.5).startswith('no: 1.00 m at the end')


def test_a_cut_short_teardown_is_recognised_from_the_log():
    from sim_bridge.run.supervision import teardown_was_cut
    log = ('[INFO] [r5.kinematic_controller]: stopping\nTimeout (0:00:03)!\n'
           'Thread 0x00007f (most recent call first):\n  File "rclpy/node.py", line 1965\n')
    assert teardown_was_cut(log)
    assert not teardown_was_cut('[INFO] stopping\nTraceback (most recent call last):\n')


def test_the_drill_reads_deaths_from_the_summary():
    from sim_bridge.tools.fault_drill import summary_deaths
    text = ('- death: recorder died (exit code -9) at t = 8.05 s: the run goes on\n'
            '- death: r2/inner_loop died (exit code -9) at t = 12.50 s: restarted\n')
    assert summary_deaths(text, 'recorder') == [8.05]
    assert summary_deaths(text, 'r2/inner_loop') == [12.5]
    assert summary_deaths(text, 'r2') == []


class _Stub:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def _run_waiting_for_the_plant(report):
    """A SupervisedRun whose plant has (or has not) sent its end-of-run report."""
    from sim_bridge.run import monitor as mon
    run = mon.SupervisedRun.__new__(mon.SupervisedRun)
    run.monitor = _Stub(run_report=report, sim_time=20.0, errors={})
    run.supervisor = _Stub(host=lambda name: 'plant', log_path=lambda name: 'plant.log')
    run.report_seen_wall = None
    completed = []
    run._complete = lambda: completed.append(True)
    return run, completed


def test_a_plant_that_reported_the_end_but_does_not_exit_is_stopped_after_the_limit():
    from sim_bridge.run import monitor as mon
    run, completed = _run_waiting_for_the_plant(_Stub(outcome='completed'))
    assert not run._plant_exit_overdue(100.0)                 # the report just came
    assert not run._plant_exit_overdue(100.0 + mon.PLANT_EXIT_LIMIT - 0.1)
    assert not completed
    assert run._plant_exit_overdue(100.0 + mon.PLANT_EXIT_LIMIT + 0.1)
    assert completed and run.hung_at_exit == 'plant'


def test_no_end_report_or_an_interrupted_one_never_stops_the_plant():
    for report in (None, _Stub(outcome='interrupted'), _Stub(outcome='stalled')):
        run, completed = _run_waiting_for_the_plant(report)
        assert not run._plant_exit_overdue(0.0)
        assert not run._plant_exit_overdue(1e6)
        assert not completed
