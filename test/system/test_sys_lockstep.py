"""Lockstep on a busy machine, through scripts/launch_formation.sh (every node a process).

The same scenario gives bit-identical formation errors on a quiet machine and beside CPU
hogs that saturate every core; a node stopped for less than the stall limit changes
nothing; a node stopped for longer ends the run with an error naming it.
"""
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
DURATION = '8'
HOG_LIMIT_S = 240          # hard limit of each CPU hog, should the test itself hang


def _env(repo_root):
    return {**os.environ, 'REPO_ROOT': str(repo_root)}


def _launch(repo_root, run_dir, *args, timeout=400):
    return subprocess.run(LAUNCH + ['quick', '--duration', DURATION, '--run-dir', str(run_dir),
                                    '--no-plots', '--quiet', *args],
                          cwd=repo_root, capture_output=True, text=True, timeout=timeout,
                          env=_env(repo_root))


def _start_launch(repo_root, run_dir, *args):
    """Start a launch; returns (process, output lines so far) once it is simulating.
    Paced to at least 4 s of wall time (--max-rtf 2), so that a node can be stopped in
    the middle of the run however fast the machine steps."""
    proc = subprocess.Popen(LAUNCH + ['quick', '--duration', DURATION, '--max-rtf', '2',
                                      '--run-dir', str(run_dir), '--no-plots', '--no-record',
                                      *args],
                            cwd=repo_root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=_env(repo_root))
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if 'simulating' in line:
            break
    assert 'simulating' in ''.join(lines), ''.join(lines)
    return proc, lines


def _cmdline(pid):
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''


def _node_pid(run_dir, module, robot):
    out = subprocess.run(['pgrep', '-f', str(run_dir)], capture_output=True, text=True)
    pids = [int(p) for p in out.stdout.split()
            if module in _cmdline(int(p)) and f'__ns:=/{robot}' in _cmdline(int(p))]
    assert len(pids) == 1, pids
    return pids[0]


def _summary(run_dir):
    return (run_dir / 'summary.md').read_text()


def _run_report_in_bag(bag_dir):
    from sim_bridge.bag import decode, open_bag
    msgs = [decode(m.type_name, m.data)
            for m in open_bag(bag_dir).messages(topics=['/plant/run_report'])]
    assert len(msgs) == 1, msgs
    return {kv.key: kv.value for kv in msgs[0].status[0].values}


@pytest.fixture(scope='module')
def quiet_run(repo_root, tmp_path_factory):
    """The undisturbed run every other run here must reproduce exactly."""
    run_dir = tmp_path_factory.mktemp('quiet') / 'run'
    result = _launch(repo_root, run_dir)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return run_dir


def test_busy_machine_gives_the_same_run_and_both_say_fully_lockstep(repo_root, tmp_path,
                                                                      quiet_run):
    # Each hog spins on its own and ends by itself after HOG_LIMIT_S (no wrapper process
    # whose death would leave it running); the test kills them when the run is over.
    hog = ('import time\nend = time.monotonic() + %d\nwhile time.monotonic() < end: pass\n'
           % HOG_LIMIT_S)
    hogs = [subprocess.Popen([sys.executable, '-c', hog])
            for _ in range(max(2, min(4, os.cpu_count() or 2)))]
    try:
        time.sleep(0.5)
        assert all(h.poll() is None for h in hogs)     # the hogs run for the whole run
        busy = tmp_path / 'busy'
        result = _launch(repo_root, busy)
        assert all(h.poll() is None for h in hogs)
    finally:
        for h in hogs:
            h.kill()
        for h in hogs:
            h.wait()
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    quiet_csv = (quiet_run / 'formation_errors.csv').read_text()
    assert quiet_csv.count('\n') == 2 * 321 + 1        # 8 s, every step of both robots
    assert (busy / 'formation_errors.csv').read_text() == quiet_csv
    for run_dir in (quiet_run, busy):
        assert "- lockstep: fully lockstep: each of the 320 steps had every robot's command" \
            in _summary(run_dir), _summary(run_dir)
        # The bag says so too: the plant's latched run report is recorded in it.
        report = _run_report_in_bag(run_dir / 'bag')
        assert report['fully_lockstep'] == 'true' and report['late_steps'] == '0'
        assert report['outcome'] == 'completed' and report['policy'] == 'wait'


def test_a_paced_run_keeps_its_pace_and_gives_the_same_run(repo_root, tmp_path, quiet_run):
    """--max-rtf 4: the plant releases no state sooner than T / 4 after the last, so the
    8 s take 2 s of stepping at least, whatever the machine; the results do not change."""
    run_dir = tmp_path / 'paced'
    result = _launch(repo_root, run_dir, '--max-rtf', '4', '--no-record')
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert (run_dir / 'formation_errors.csv').read_text() == \
        (quiet_run / 'formation_errors.csv').read_text()
    stepping = re.search(r'stepping ([0-9.]+) s wall', _summary(run_dir))
    assert stepping and float(stepping.group(1)) >= 0.95 * 8 / 4, _summary(run_dir)


def test_a_node_stopped_shorter_than_the_stall_limit_changes_nothing(repo_root, tmp_path,
                                                                     quiet_run):
    run_dir = tmp_path / 'run'
    proc, lines = _start_launch(repo_root, run_dir, '--stall-timeout', '8')
    victim = _node_pid(run_dir, 'cm_dynamics.inner_loop_node', 'r2')
    try:
        time.sleep(0.2)          # a moment into the run (paced: it lasts 4 s at least)
        os.kill(victim, signal.SIGSTOP)
        time.sleep(2.0)
    finally:
        os.kill(victim, signal.SIGCONT)
    out, _ = proc.communicate(timeout=300)
    out = ''.join(lines) + out
    assert proc.returncode == 0, out
    plant_log = (run_dir / 'logs' / 'plant.log').read_text()
    assert "from ['r2']" in plant_log and 'lockstep: waiting' in plant_log, plant_log
    assert (run_dir / 'formation_errors.csv').read_text() == \
        (quiet_run / 'formation_errors.csv').read_text()
    assert '- lockstep: fully lockstep' in _summary(run_dir)


def test_a_node_stopped_longer_than_the_stall_limit_ends_the_run_naming_it(repo_root,
                                                                          tmp_path):
    run_dir = tmp_path / 'run'
    proc, lines = _start_launch(repo_root, run_dir, '--stall-timeout', '3')
    victim = _node_pid(run_dir, 'cm_dynamics.inner_loop_node', 'r2')
    try:
        os.kill(victim, signal.SIGSTOP)
        out, _ = proc.communicate(timeout=120)
    finally:
        try:
            os.kill(victim, signal.SIGCONT)
        except ProcessLookupError:
            pass
        if proc.poll() is None:
            proc.kill()
    out = ''.join(lines) + out
    assert proc.returncode == 1, out
    assert 'ERROR: lockstep stalled at t = ' in out, out
    assert 'no command from r2 for 3.' in out and '(stall limit 3 s)' in out, out
    assert 'r2/inner_loop has not published /r2/cmd_effort for t = ' in out, out
    assert '(its input /r2/cmd_vel for that stamp was seen)' in out, out
    assert f'last lines of {run_dir / "logs" / "r2_inner_loop.log"}' in out, out
    assert 'plant exited with code 3' in out, out
    plant_log = (run_dir / 'logs' / 'plant.log').read_text()
    assert 'lockstep stalled: no command stamped' in plant_log and 'from r2 after 3.' \
        in plant_log, plant_log
    summary = _summary(run_dir)
    assert '- outcome: failed' in summary and 'stalled: no command stamped' in summary, summary
    out = subprocess.run(['pgrep', '-f', str(run_dir)], capture_output=True, text=True)
    assert out.stdout.split() == []              # every process stopped, the victim too
