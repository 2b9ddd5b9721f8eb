"""A tiny study end to end (real launches), resumable; one seed's run is bit-identical
when launched again, and another seed's noise differs; its kept results alone (what a
clone has, without the bags) rewrite the report and resume it."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np

import pytest

from sim_bridge.bag.reader import open_bag

pytestmark = [pytest.mark.integration, pytest.mark.slow]

COMPARED = ('/r2/odom', '/r2/joint_states', '/r2/formation_error', '/r2/cmd_effort',
            '/r2/cm_state', '/r2/model_truth')


def _study(repo_root, out, *extra):
    return subprocess.run(
        [sys.executable, '-m', 'sim_bridge.study.cli', 'smoke', '--seeds', '2',
         '--duration', '5', '--jobs', '2', '--out', str(out), *extra],
        cwd=repo_root, capture_output=True, text=True, timeout=600,
        env={**os.environ, 'REPO_ROOT': str(repo_root), 'MPLBACKEND': 'Agg'})


def _messages(bag):
    """{topic: set of serialized messages}: the same run gives the same set whatever the
    order they were received in (and a state published again counts once)."""
    found = {t: set() for t in COMPARED}
    for m in open_bag(bag).messages(list(COMPARED)):
        found[m.topic].add(m.data)
    return found


def test_a_tiny_study_runs_reports_resumes_and_its_seeds_replay_exactly(repo_root, tmp_path):
    out = tmp_path / 'smoke'
    result = _study(repo_root, out)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert '4 to run' in result.stdout and '4/4 runs finished' in result.stdout
    report = (out / 'report.md').read_text()
    assert 'the adaptive loop converges faster' in report
    assert 'too few pairs' in report                 # 2 seeds cannot decide a claim
    assert (out / 'errors_base.png').stat().st_size > 10_000
    runs = out / 'runs'
    first = json.loads((out / 'results' / 'base-cm_dynamics-seed01.json').read_text())
    assert first['seed'] == 1 and first['mode'] == 'cm_dynamics'
    assert 0.0 < first['metrics']['r2.seg0.peak_position_m'] < 20.0
    # the plant's truth is in the bag: the identification error is measured
    assert first['metrics']['r2.steering.g0_median_rel_error'] >= 0.0

    # resumable: nothing left to run
    again = _study(repo_root, out)
    assert again.returncode == 0 and '0 to run' in again.stdout, again.stdout

    # the same seed launched again gives the same messages, bit for bit
    where = runs / 'base-cm_dynamics-seed01'
    replay = tmp_path / 'replay'
    cmd = [sys.executable, '-m', 'sim_bridge.run.launcher', 'quick', '--mode', 'cm_dynamics',
           '--compose', 'all', '--quiet', '--no-plots', '--duration', '5.0',
           '--run-dir', str(replay / 'launch'), '--record', str(replay / 'bag'),
           '--params', str(where / 'params.yaml')]
    launch = subprocess.run(cmd, cwd=repo_root, capture_output=True, text=True, timeout=300,
                            env={**os.environ, 'REPO_ROOT': str(repo_root)})
    assert launch.returncode == 0, launch.stdout[-3000:]
    original, replayed = _messages(where / 'bag'), _messages(replay / 'bag')
    for topic in COMPARED:
        assert original[topic], topic
        assert replayed[topic] == original[topic], topic
    # another seed: other noise, so other odometry
    other = _messages(runs / 'base-cm_dynamics-seed02' / 'bag')
    assert other['/r2/odom'] != original['/r2/odom']

    # without the launches (a clone has only results/): the same report, nothing to run
    with np.load(out / 'results' / 'base-cm_dynamics-seed01.npz') as traces:
        assert traces['r2.position_error_m'].dtype == np.float32
        assert len(traces['t']) >= 40
    shutil.rmtree(runs)
    (out / 'errors_base.png').unlink()
    rewritten = _study(repo_root, out, '--report-only')
    assert rewritten.returncode == 0, rewritten.stdout[-3000:]
    assert (out / 'errors_base.png').stat().st_size > 10_000

    def tables(text):
        return [line for line in text.splitlines() if line.startswith('|')]
    assert tables((out / 'report.md').read_text()) == tables(report)
    again = _study(repo_root, out)
    assert again.returncode == 0 and '0 to run' in again.stdout, again.stdout
