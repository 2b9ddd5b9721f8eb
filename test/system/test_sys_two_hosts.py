"""A run split over two computers, played by two network namespaces (scripts/two_hosts.sh):
the plant's part in one, the robots' part in the other, a veth pair between them, UDPv4
only and a /dev/shm of each its own, so everything between the parts crosses the veth.

The split run gives byte for byte the formation errors of the same run on one host, its
traffic is counted on the veth, and with the link down the parts never find each other.
"""
import os
import re
import subprocess
import sys
import uuid

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

OPTIONS = ['quick', '--duration', '3', '--no-plots', '--quiet']
STEPS = 121                     # 3 s at T = 0.025 s, t = 0 included


def _netns_unavailable():
    """Why network namespaces cannot be used here (None: they can)."""
    if os.geteuid() != 0:
        return 'needs root: the test creates network namespaces (ip netns add)'
    name = f'fh_probe_{uuid.uuid4().hex[:8]}'
    try:
        made = subprocess.run(['ip', 'netns', 'add', name], capture_output=True, text=True)
    except OSError as exc:
        return f'ip netns add failed: {exc}'
    if made.returncode != 0:
        return f'ip netns add failed: {made.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', name], capture_output=True)
    return None


@pytest.fixture(scope='module')
def netns():
    reason = _netns_unavailable()
    if reason:
        pytest.skip(reason)


def _two_hosts(repo_root, run_dir, *args, timeout=400):
    """scripts/two_hosts.sh with namespaces of this test's own (parallel runs differ)."""
    env = {**os.environ, 'TWO_HOSTS_PREFIX': f'fh{os.getpid() % 100000}'}
    return subprocess.run([str(repo_root / 'scripts' / 'two_hosts.sh'), *OPTIONS, *args,
                           '--run-dir', str(run_dir)], cwd=repo_root, capture_output=True,
                          text=True, timeout=timeout, env=env)


def _veth_packets(run_dir):
    text = (run_dir / 'veth_packets.txt').read_text()
    found = re.search(r'tx_packets=(\d+) rx_packets=(\d+)', text)
    assert found, text
    return int(found.group(1)), int(found.group(2))


def test_split_over_two_hosts_gives_the_one_host_run_byte_for_byte(netns, repo_root,
                                                                    tmp_path):
    one_host = tmp_path / 'one_host'
    result = subprocess.run([sys.executable, '-m', 'sim_bridge.run.launcher', *OPTIONS,
                             '--run-dir', str(one_host)], cwd=repo_root, capture_output=True,
                            text=True, timeout=300,
                            env={**os.environ, 'REPO_ROOT': str(repo_root)})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]

    split = tmp_path / 'split'
    result = _two_hosts(repo_root, split)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out[-5000:]
    assert 'plant part exited 0, robots part exited 0' in out, out[-3000:]
    # The robots' part ends by itself on the plant's run report (two_hosts.sh stops it
    # only when it has not, 20 s after the plant's part ended).
    assert "[robots] the plant's run ended (completed): fully lockstep" in out, out[-3000:]
    assert '[robots] stop requested' not in out, out[-3000:]
    # Only the plant's part records and summarizes; the robots' part has the chain's logs.
    assert sorted(p.name for p in (split / 'plant' / 'logs').glob('*.log')) == \
        ['plant.log', 'recorder.log']
    assert len(list((split / 'robots' / 'logs').glob('*.log'))) == 6
    assert not (split / 'robots' / 'summary.md').exists()
    assert (split / 'plant' / 'launch_overrides.yaml').read_text() == \
        (split / 'robots' / 'launch_overrides.yaml').read_text()

    errors = (split / 'plant' / 'formation_errors.csv').read_bytes()
    assert errors.count(b'\n') == 2 * STEPS + 1
    assert errors == (one_host / 'formation_errors.csv').read_bytes()
    assert '- lockstep: fully lockstep' in (split / 'plant' / 'summary.md').read_text()

    # The traffic went over the veth: per step and robot at least the plant's odom and
    # joint_states one way, the command and the formation error the other.
    sent, received = _veth_packets(split)
    assert sent >= 2 * 2 * STEPS and received >= 2 * 2 * STEPS, (sent, received)


def test_with_the_link_down_the_parts_never_find_each_other(netns, repo_root, tmp_path):
    run_dir = tmp_path / 'down'
    result = _two_hosts(repo_root, run_dir, '--no-record', '--stall-timeout', '3',
                        '--link-down')
    out = result.stdout + result.stderr
    assert result.returncode != 0, out[-3000:]
    assert 'ERROR: not connected after 3 s' in out and "'link /r2/cmd_effort'" in out, \
        out[-3000:]
    assert 'plant part exited 1, robots part exited 0' in out, out[-3000:]
    assert _veth_packets(run_dir) == (0, 0)
    assert '- outcome: failed' in (run_dir / 'plant' / 'summary.md').read_text()
