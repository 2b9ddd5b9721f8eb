"""Convoys through scripts/launch_formation.sh: a short chain run (real processes) and
the amplification ratio of its error from one follower to the next."""
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from formation_kinematics.metrics import string_stability
from sim_bridge.analysis.convoy import chain_leaders, is_chain, read_error_series
from sim_bridge.run import launcher
from sim_bridge.run.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
LAUNCH = [sys.executable, '-m', 'sim_bridge.run.launcher']


def _scenario(name):
    return load_scenario(REPO / 'config' / name / 'scenario.yaml',
                         REPO / 'config' / 'formations.yaml')


def test_the_convoy_scenarios_are_chains_and_the_paper_scenarios_are_not():
    assert chain_leaders(_scenario('convoy6')) == {'r2': 'r1', 'r3': 'r2', 'r4': 'r3',
                                                   'r5': 'r4', 'r6': 'r5'}
    for name in ('convoy6', 'convoy6_rough', 'convoy6_tight', 'convoy3_short'):
        assert is_chain(_scenario(name)), name
    for name in ('quick', 'sim1_circle', 'sim2_canyon'):
        assert not is_chain(_scenario(name)), name


def test_the_launcher_tells_every_virtual_robot_who_follows_and_the_option(tmp_path):
    sc = _scenario('convoy3_short')
    opts = launcher.RunOptions(scenario=sc, mode='cm_dynamics', duration=5.0,
                               realtime=False, run_dir=tmp_path, record_dir=None,
                               chain_reference='odom')
    overrides = launcher.launch_overrides(opts)
    for robot in ('r2', 'r3'):
        assert overrides[f'/{robot}/virtual_robot']['ros__parameters'] == \
            {'followers': ['r2', 'r3'], 'chain_reference': 'odom'}
    assert '/r1/virtual_robot' not in overrides
    opts.chain_reference = None           # the params file's option (else the default)
    assert launcher.launch_overrides(opts)['/r3/virtual_robot']['ros__parameters'] == \
        {'followers': ['r2', 'r3']}


def _run(run_dir, *args):
    result = subprocess.run(LAUNCH + ['convoy3_short', '--compose', 'all', '--no-record',
                                      '--no-plots', '--quiet', '--run-dir', str(run_dir),
                                      *args],
                            cwd=REPO, capture_output=True, text=True, timeout=600,
                            env={**os.environ, 'REPO_ROOT': str(REPO)})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    series = read_error_series(run_dir / 'formation_errors.csv')
    assert len(series['r3'][0]) == 1001           # 25 s at T = 0.025 s, every step
    return string_stability(series, chain_leaders(_scenario('convoy3_short')))


@pytest.mark.integration
@pytest.mark.slow
def test_a_short_chain_does_not_amplify_its_error(tmp_path):
    """r3 follows r2 follows r1 through a 15 m turn at 2 m/s: with the default
    chain_reference the error of r3 is not larger than r2's (the target of issue 13)."""
    result = _run(tmp_path / 'run')
    (ratio,) = result.ratios
    assert (ratio.leader, ratio.follower) == ('r2', 'r3')
    assert ratio.peak_ratio <= 1.0, result
    assert result.robots[-1].peak_position_error_m <= 0.2, result
    summary = (tmp_path / 'run' / 'summary.md').read_text()
    assert '## String stability' in summary and '| r3 | r2 | 2 |' in summary


@pytest.mark.integration
@pytest.mark.slow
def test_the_same_chain_on_the_leaders_odometry_amplifies(tmp_path):
    """The measurement can fail: built from the leader's measured odometry (the
    behaviour before chains had options) the same chain amplifies its error."""
    result = _run(tmp_path / 'run', '--chain-reference', 'odom')
    assert result.ratios[0].peak_ratio > 2.0, result
    assert not math.isnan(result.max_peak_ratio)
