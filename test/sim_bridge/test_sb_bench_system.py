"""The system benchmark's pure parts: scenario generator, parsing of a run's summary and
of the plant's log (its real-time answer timing), the report; no timing is asserted."""
import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from formation_base.planar import PlanarState
from formation_kinematics.virtual_robot import virtual_position
from sim_bridge.plant.answer_timing import AnswerTiming
from sim_bridge.run.monitor import timing_line
from sim_bridge.run.scenario import load_scenario
from sim_bridge.tools import bench_system as bs

REPO = Path(__file__).resolve().parents[2]
T_NS = 25_000_000
MS = 1_000_000

SUMMARY = """# Run summary: wedge5-flat (cm_dynamics)

- outcome: completed
- simulated 10.00 s in 18.3 s wall (real-time factor 0.55, lockstep, one process per node)
- timing: stepping 10.45 s wall for 10.00 s simulated (real-time factor 0.96 from t = 0); start-up 7.85 s
- lockstep: fully lockstep: each of the 400 steps had every robot's command
"""


def test_parse_timing_reads_the_summary_lines():
    t = bs.parse_timing(SUMMARY)
    assert t == {'outcome': 'completed', 'sim_s': 10.0, 'wall_s': 18.3, 'stepping_s': 10.45,
                 'rtf': 0.96, 'startup_s': 7.85}


def test_parse_timing_reads_what_the_monitor_writes_including_late_ticks():
    report = SimpleNamespace(timing={'wall_s': 20.5, 'sim_time_s': 20.0,
                                     'real_time_factor': 0.9756, 'late_ticks': 7.0,
                                     'max_tick_gap_s': 0.081})
    line = timing_line(report, plant_end_wall=31.0)[0]
    assert 'late ticks 7' in line and 'longest gap 81 ms' in line
    t = bs.parse_timing(line)
    assert t['rtf'] == 0.98 and t['startup_s'] == 10.5 and t['late_ticks'] == 7
    assert bs.parse_timing('- outcome: interrupted\n') == {'outcome': 'interrupted'}


def test_the_summary_line_carries_the_plants_answer_timing_in_real_time():
    timing = {'wall_s': 60.0, 'sim_time_s': 60.0, 'real_time_factor': 1.0,
              'late_ticks': 0.0, 'max_tick_gap_s': 0.03, 'answers.window_s': 58.2,
              'answers.latency_median_ms': 3.475, 'answers.latency_p99_ms': 5.225,
              'answers.late_answers': 2.0, 'answers.states': 4656.0,
              'answers.missed_periods': 3.0}
    line = timing_line(SimpleNamespace(timing=timing), plant_end_wall=62.0)[0]
    assert ('answers since every robot answered (58.2 s): odom->command median 3.48 ms, '
            'p99 5.22 ms, 2 of 4656 late, 3 periods missed') in line
    assert bs.parse_timing(line)['late_ticks'] == 0


def plant_log_of_a_real_time_run():
    """A plant log as the node writes it: the start line, then progress lines carrying
    the answer timing (AnswerTiming.format), the last one at Ctrl-C."""
    timing = AnswerTiming(['r1', 'r2'], T_NS)
    lines = ['[INFO] [100.000000000] [plant]: plant: robots [\'r1\', \'r2\'] ...',
             f'[INFO] [101.250000000] [plant]: {bs.EVERY_ROBOT_ANSWERED}; answer timing counts '
             'from the next state']
    wall = 10**12
    for k in range(400):
        wall += 2 * T_NS if k == 100 else T_NS      # one late tick
        timing.states_sent(k * T_NS, {'r1': wall, 'r2': wall})
        timing.answer_received('r1', k * T_NS, wall + 2 * MS)
        if k != 200:                                  # r2 misses state 200
            timing.answer_received('r2', k * T_NS, wall + 4 * MS)
        if k in (199, 399):
            lines.append(f'[INFO] [{106 + k / 40:.9f}] [plant]: progress: sim time ..., '
                         f'12 late ticks of 4000 (longest gap 90 ms); {timing.format()}')
    lines.append('[INFO] [116.000000000] [r1.inner_loop]: answers over 9.0 s since every '
                 'robot answered: nothing the bench reads')
    return '\n'.join(lines) + '\n', timing


def test_the_bench_reads_the_plants_own_answer_timing_from_its_log():
    log, timing = plant_log_of_a_real_time_run()
    assert bs.answers_started_at(log) == pytest.approx(101.25)
    assert bs.answers_started_at('[INFO] [1.0] [plant]: progress: ...\n') is None
    f = bs.answer_figures(log)
    truth = timing.figures()
    assert f['states'] == truth['states'] == 2 * 399    # from state 1: 0 made them heard
    assert f['commands_late'] == truth['late_answers'] == 1
    assert f['plant_late_ticks'] == truth['late_ticks'] == 1
    assert f['missed_periods'] == truth['missed_periods'] == 1     # the late tick's
    assert f['ticks'] == truth['ticks'] == 398
    assert f['latency_median_ms'] == pytest.approx(truth['latency_median_ms'], abs=0.01)
    assert f['latency_p99_ms'] == pytest.approx(truth['latency_p99_ms'], abs=0.01)
    assert f['latency_max_ms'] == pytest.approx(4.0, abs=0.1)
    assert f['rtf'] == pytest.approx(398 / 399, abs=1e-3)     # 398 periods in 399
    assert f['window_s'] == pytest.approx(truth['window_s'], abs=0.1)
    assert bs.answer_figures('[INFO] [1.0] [plant]: progress: sim time 1 s\n') == {}


def test_a_run_left_in_the_run_root_is_not_read_as_the_next_one(tmp_path, monkeypatch):
    # A --run-root used again: the earlier launch's plant log says every robot answered.
    # A launch that then fails at once must be a failed row, not a start-up read from the
    # old log (it was: a start-up of -34 s and a window that began before the launch).
    log, _ = plant_log_of_a_real_time_run()
    run_dir = tmp_path / '02-2r-flat-all-w0-realtime'
    (run_dir / 'logs').mkdir(parents=True)
    (run_dir / 'logs' / 'plant.log').write_text(log)
    monkeypatch.setattr(bs, '_launch_argv', lambda *args: ['sh', '-c', 'echo launch failed'])
    scenario = SimpleNamespace(path=tmp_path / 'scenario')
    row = bs.run_realtime(bs.Case(2, 'flat', 'all', True), scenario, 1.0, run_dir)
    assert 'startup_s' not in row.timing and not row.chains
    assert row.note == 'launch failed'
    assert not (run_dir / 'logs' / 'plant.log').exists()


@pytest.mark.parametrize('count,terrain', [(1, 'flat'), (2, 'flat'), (5, 'flat'),
                                           (10, 'flat'), (3, 'rough')])
def test_wedge_scenarios_load_with_every_robot_at_its_place(tmp_path, count, terrain):
    path = bs.write_wedge_scenario(tmp_path / 'wedge', count, terrain, 20.0, root=REPO)
    sc = load_scenario(path, REPO / 'config' / 'formations.yaml')
    assert list(sc.robots) == [f'r{i}' for i in range(1, count + 1)]
    assert sc.leader == 'r1' and len(sc.followers) == count - 1 and sc.duration == 20.0
    cfg = bs.plant_config_for(sc)                 # the plant's own checks pass
    assert cfg.world.terrain == terrain and cfg.world.canyon is None
    assert all(r.actuator == 'effort' for r in cfg.robots)
    assert cfg.settings.physics_workers == 0
    poses = {r.name: r.initial_pose for r in cfg.robots}
    x0, y0, _ = poses['r1']
    leader = PlanarState(x0, y0, 0.0, 0.0, 0.0)
    for robot in sc.followers:
        rho = sc.node_parameter(f'/{robot}/virtual_robot', 'rho')
        phi = sc.node_parameter(f'/{robot}/virtual_robot', 'phi')
        assert sc.initial_leader(robot) == 'r1'
        assert abs(abs(phi) - math.radians(30)) < 1e-12
        assert poses[robot][:2] == pytest.approx(virtual_position(leader, rho, phi), abs=1e-3)
    names = list(poses)
    for i, a in enumerate(names):                 # no two robots near each other
        for b in names[i + 1:]:
            assert math.dist(poses[a][:2], poses[b][:2]) > 5.0
    if terrain == 'rough':                        # the wedge starts on the heightfield
        rough = bs.rough_ground(REPO)
        edge = rough['centre_xy'][0] - rough['extent'] / 2
        assert min(p[0] for p in poses.values()) >= edge + bs.ROUGH_MARGIN_M - 1e-6


def test_wedge_alternates_right_and_left_with_rho_growing_by_rank():
    places = bs.wedge_formation(5)
    assert places == {'r2': (7.0, bs.WEDGE_PHI_RAD), 'r3': (7.0, -bs.WEDGE_PHI_RAD),
                      'r4': (14.0, bs.WEDGE_PHI_RAD), 'r5': (14.0, -bs.WEDGE_PHI_RAD)}
    assert bs.wedge_formation(1) == {}


def test_cases_cover_every_count_and_hosting_mode():
    args = bs.parse_args([])
    lockstep = [c for c in args.cases if not c.realtime]
    realtime = [c for c in args.cases if c.realtime]
    # 6 worlds x 3 hostings with no physics worker, and with one where a robot is left
    # to give it (not 1 robot): 18 + 15 lockstep rows, and all in one with robots stepped
    # ahead (not 1 robot): 5 more; 2 x 3 x 2 in real time
    assert len(lockstep) == 38 and len(realtime) == 12
    assert {(c.robots, c.terrain) for c in lockstep} == {
        (1, 'flat'), (2, 'flat'), (3, 'flat'), (5, 'flat'), (10, 'flat'), (3, 'rough')}
    assert {(c.robots, c.workers) for c in lockstep if c.robots == 1} == {(1, 0)}
    ahead = [(c.robots, c.terrain, c.compose, c.ahead) for c in lockstep if c.ahead]
    assert ahead == [(2, 'flat', 'all', 1), (3, 'flat', 'all', 2), (5, 'flat', 'all', 4),
                     (10, 'flat', 'all', 7), (3, 'rough', 'all', 2)]
    assert not any(c.ahead for c in realtime)
    assert {c.robots for c in realtime} == {2, 10}
    assert len({c.name for c in args.cases}) == len(args.cases)
    args = bs.parse_args(['--robots', '1', '--rough', '', '--compose', 'all',
                          '--skip-realtime'])
    assert [c.name for c in args.cases] == ['1r-flat-all-w0-lockstep']
    args = bs.parse_args(['--robots', '3', '--rough', '', '--compose', 'all',
                          '--physics-workers', '2', '--skip-realtime'])
    assert [c.name for c in args.cases] == ['3r-flat-all-w2-lockstep', '3r-flat-all-a2-lockstep']
    args = bs.parse_args(['--robots', '3', '--rough', '', '--compose', 'all',
                          '--physics-workers', '0', '--physics-ahead', 'none', '--skip-realtime'])
    assert [c.name for c in args.cases] == ['3r-flat-all-w0-lockstep']
    for bad in (['--compose', 'nonsense'], ['--physics-workers', '-1'],
                ['--physics-workers', ''], ['--physics-ahead', '3']):
        with pytest.raises(SystemExit):
            bs.parse_args(bad)


def test_report_rows_show_numbers_or_the_failure(tmp_path):
    ok = bs.Row(bs.Case(2, 'flat', 'robot', False), exit_code=0, wall_s=30.0, processes=3,
                rss_mib=400.0, pss_mib=250.0, timing={'rtf': 0.5, 'startup_s': 8.0},
                physics={'rtf': 5.0, 'raw_rtf': 20.0}, messaging={'rtf': 5.0, 'startup_s': 1.24})
    failed = bs.Row(bs.Case(10, 'flat', 'none', True), exit_code=1, note='a | b')
    live = bs.Row(bs.Case(10, 'flat', 'all', True), exit_code=0, processes=1, rss_mib=276.0,
                  pss_mib=211.0, timing={'startup_s': 2.3},
                  chains={'window_s': 60.1, 'rtf': 0.996, 'plant_late_ticks': 0,
                          'missed_periods': 9, 'commands_late': 0, 'states': 23950,
                          'latency_median_ms': 7.28, 'latency_p99_ms': 12.93,
                          'latency_max_ms': 20.8})
    out = tmp_path / 'system.md'
    bs.write_report(out, [ok, failed, live], '# header\n', done=False, total=5)
    text = out.read_text()
    assert ('| 10 | all | 0 | 1 | 60.1 | 0.996 | 0 | 9 | 0 | 23950 | 7.28 | 12.93 | 20.8 | '
            '2.3 | 276 | 211 |') in text
    assert '| late ticks | missed periods | commands late |' in text
    assert ('| 2 | flat | robot | 0 | 3 | 0.50 | 5.00 | 0.100 | 5.00 | 2.50 | 0.200 | 20.00 | '
            '4.00 | 8.0 | 1.2 | 400 | 250 | 30.0 |') in text
    assert '| start-up [s] | start-up floor [s] |' in text
    assert 'FAILED (exit 1): a / b' in text and 'Partial: 3 of 5 runs' in text


@pytest.mark.integration
@pytest.mark.slow
def test_bench_runs_one_robot_and_writes_a_row_with_numbers(repo_root, tmp_path):
    import os
    import subprocess
    import sys
    out = tmp_path / 'system.md'
    result = subprocess.run(
        [sys.executable, '-m', 'sim_bridge.tools.bench_system', '--robots', '1', '--rough', '',
         '--compose', 'none', '--duration', '2', '--physics-steps', '20', '--skip-realtime',
         '--messaging-seconds', '1',
         '--out', str(out), '--run-root', str(tmp_path / 'runs')],
        cwd=repo_root, capture_output=True, text=True, timeout=300,
        env={**os.environ, 'REPO_ROOT': str(repo_root)})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert '[1/1] 1 robot flat, compose none' in result.stdout
    rows = [ln for ln in out.read_text().splitlines() if ln.startswith('| 1 | flat |')]
    assert len(rows) == 1, out.read_text()
    cells = [c.strip() for c in rows[0].strip('|').split('|')]
    assert cells[3:5] == ['0', '4']                # no worker; plant + the leader's three nodes
    for cell in cells[5:]:
        float(cell)                                # every figure is a number
    assert 'Partial' not in out.read_text()


def test_the_ceiling_is_physics_then_messaging_in_each_step():
    # 4 ms of physics and 1 ms of messages a 25 ms step: 5 ms, 5x real time
    assert bs.ceiling_rtf(25 / 4, 25 / 1) == pytest.approx(5.0)
    assert math.isnan(bs.ceiling_rtf(None, 3.0)) and math.isnan(bs.ceiling_rtf(2.0, 0.0))
    row = bs.Row(bs.Case(2, 'flat', 'all', False), exit_code=0, processes=1,
                 timing={'rtf': 2.5, 'startup_s': 2.4},
                 physics={'rtf': 25 / 4, 'raw_rtf': 25 / 2}, messaging={'rtf': 25.0})
    cells = [c.strip() for c in bs.lockstep_line(row).strip('|').split('|')]
    assert cells[5:11] == ['2.50', '6.25', '0.400', '25.00', '5.00', '0.500']
    # the floor: the engine's 2 ms of a step, then the messages' 1 ms: 25 / 3
    assert cells[11:13] == ['12.50', '8.33']
    row.physics['raw_rtf'] = math.nan          # a worker's row: no single world to time
    cells = [c.strip() for c in bs.lockstep_line(row).strip('|').split('|')]
    assert cells[11:13] == ['-', '-']
    assert len(cells) == bs.LOCKSTEP_HEAD.splitlines()[0].count('|') - 1


def test_a_wedge_with_a_physics_worker_gives_the_plant_the_parameter(tmp_path):
    path = bs.write_wedge_scenario(tmp_path / 'wedge', 3, 'flat', 20.0, root=REPO,
                                   physics_workers=1)
    cfg = bs.plant_config_for(load_scenario(path, REPO / 'config' / 'formations.yaml'))
    assert cfg.settings.physics_workers == 1
    path = bs.write_wedge_scenario(tmp_path / 'ahead', 3, 'flat', 20.0, root=REPO,
                                   physics_ahead=2)
    cfg = bs.plant_config_for(load_scenario(path, REPO / 'config' / 'formations.yaml'))
    assert (cfg.settings.physics_workers, cfg.settings.physics_ahead) == (0, 2)


def test_a_row_with_robots_stepped_ahead_has_no_ceiling():
    # their physics runs while the chains do: physics-then-messages bounds nothing
    row = bs.Row(bs.Case(10, 'flat', 'all', False, ahead=7), exit_code=0, processes=2,
                 timing={'rtf': 3.1, 'startup_s': 1.8},
                 physics={'rtf': 6.0, 'raw_rtf': math.nan}, messaging={'rtf': 10.0})
    cells = [c.strip() for c in bs.lockstep_line(row).strip('|').split('|')]
    assert cells[3] == '1 (7 ahead)' and cells[5:8] == ['3.10', '6.00', '0.517']
    assert cells[9:13] == ['-', '-', '-', '-']
    assert row.case.name == '10r-flat-all-a7-lockstep'
    assert '7 robot(s) stepped ahead in a worker' in row.case.describe()


def test_a_launchs_processes_include_their_children():
    import subprocess
    import sys
    parent = subprocess.Popen([sys.executable, '-c', 'import subprocess, sys, time; '
                               'c = subprocess.Popen([sys.executable, "-c", '
                               '"import time; time.sleep(30)"]); print(c.pid, flush=True); '
                               'time.sleep(30)'], stdout=subprocess.PIPE, text=True)
    import os
    import signal
    child = None
    try:
        child = int(parent.stdout.readline())
        assert bs.with_descendants([parent.pid]) == sorted([parent.pid, child])
    finally:
        if child is not None:
            os.kill(child, signal.SIGKILL)
        parent.kill()
        parent.wait()


def test_memory_sampler_keeps_the_fullest_sample_of_the_most_processes(monkeypatch):
    # a process on its way out has given its memory back: that last sample is not kept
    samples = iter([([10, 11], (100.0, 50.0)), ([10, 11, 12], (250.0, 120.0)),
                    ([10, 11, 12], (300.0, 150.0)), ([10, 11, 12], (80.0, 40.0)),
                    ([10, 11], (400.0, 200.0))])
    current = {}

    def pids(_marker):
        current['pids'], current['memory'] = next(samples)
        return current['pids']
    monkeypatch.setattr(bs, 'processes_with', pids)
    monkeypatch.setattr(bs, 'with_descendants', lambda p: p)
    monkeypatch.setattr(bs, 'memory_mib', lambda _pids: current['memory'])
    monkeypatch.setattr(bs, 'SAMPLE_PERIOD_S', 3600.0)
    sampler = bs.MemorySampler('marker', launcher_pid=10)
    sampler.stop()
    for _ in range(5):
        sampler.sample()
    assert (sampler.processes, sampler.rss_mib, sampler.pss_mib) == (2, 300.0, 150.0)


def test_the_sampler_reads_memory_between_its_periods_only_for_more_processes(monkeypatch):
    current = {'pids': [10, 11], 'reads': 0}

    def memory(_pids):
        current['reads'] += 1
        return 100.0 * len(current['pids']), 50.0
    monkeypatch.setattr(bs, 'processes_with', lambda _marker: current['pids'])
    monkeypatch.setattr(bs, 'with_descendants', lambda p: p)
    monkeypatch.setattr(bs, 'memory_mib', memory)
    sampler = bs.MemorySampler('marker', launcher_pid=10)
    sampler.stop()
    assert sampler.sample(memory_due=False) and current['reads'] == 1   # the first
    assert not sampler.sample(memory_due=False) and current['reads'] == 1   # the same count
    current['pids'] = [10, 11, 12, 13]                # more processes: read at once
    assert sampler.sample(memory_due=False) and sampler.processes == 3
    assert sampler.rss_mib == 400.0
