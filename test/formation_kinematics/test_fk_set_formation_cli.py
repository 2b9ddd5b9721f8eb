"""scripts/set_formation.sh against running virtual_robot nodes (real processes)."""
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration


def _cli(repo_root, *args, timeout=60):
    return subprocess.run([sys.executable, '-m', 'formation_kinematics.formation_cli', *args],
                          cwd=repo_root, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, 'REPO_ROOT': str(repo_root)})


@pytest.fixture
def followers(start_node):
    robots = ['-p', 'robots:=[r1, r2, r3]']
    start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r2', *robots,
               '-p', 'rho:=7.0', '-p', 'phi:=0.5', name='vr2')
    start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r3', *robots,
               '-p', 'rho:=7.0', '-p', 'phi:=-0.5', name='vr3')


def test_switch_one_follower_prints_the_change(repo_root, followers):
    result = _cli(repo_root, 'r2', '--rho', '5', '--phi-deg', '-90', '--timeout', '20')
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'r2: rho=7 -> rho=5, phi=28.6deg -> phi=-90.0deg'


def test_named_formation_applies_to_every_follower(repo_root, followers):
    result = _cli(repo_root, '--formation', 'column', '--timeout', '20')
    assert result.returncode == 0, result.stderr
    lines = sorted(result.stdout.strip().splitlines())
    assert lines == ['r2: leader=r1 -> leader=r1, rho=7 -> rho=5, phi=28.6deg -> phi=0.0deg',
                     'r3: leader=r1 -> leader=r1, rho=7 -> rho=10, phi=-28.6deg -> phi=0.0deg']


def test_refused_switch_exits_1_with_the_reason_and_changes_nothing(repo_root, followers):
    result = _cli(repo_root, 'r2', '--rho', '-3', '--phi-deg', '10', '--timeout', '20')
    assert result.returncode == 1
    assert 'REFUSED' in result.stderr and 'rho out of range' in result.stderr
    assert 'unchanged' in result.stderr
    again = _cli(repo_root, 'r2', '--rho', '7', '--timeout', '20')   # nothing moved
    assert again.stdout.strip() == 'r2: rho=7 -> rho=7'
    result = _cli(repo_root, 'r2', '--leader', 'r2', '--timeout', '20')
    assert result.returncode == 1 and 'cannot follow itself' in result.stderr


def test_bad_requests_exit_2(repo_root, tmp_path):
    result = _cli(repo_root, 'r9', '--rho', '5', '--timeout', '2')
    assert result.returncode == 2 and '/r9/virtual_robot is not running' in result.stderr
    result = _cli(repo_root, '--formation', 'no_such_formation')
    assert result.returncode == 2 and "no formation named 'no_such_formation'" in result.stderr
    result = _cli(repo_root, 'r2')
    assert result.returncode == 2 and 'nothing to change' in result.stderr
    bad = tmp_path / 'formations.yaml'
    bad.write_text('formations:\n  x: {r2: {rho: fast}}\n')
    result = _cli(repo_root, '--formation', 'x', '--file', str(bad))
    assert result.returncode == 2 and 'formations.x.r2.rho: expected a finite number' in result.stderr
