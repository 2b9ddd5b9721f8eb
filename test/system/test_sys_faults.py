"""Faults in a real-time run, as scripts/fault_drill.sh injects them: a killed inner loop
is detected, its robot braked within the watchdog's limit, the node restarted, the robot
driven again; the recorder's bag stays complete."""
import os
import re
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _row(table: str, fault: str):
    line = next(l for l in table.splitlines() if l.startswith(f'| {fault} |'))
    return [c.strip() for c in line.strip('|').split('|')]


def _seconds(cell: str):
    match = re.fullmatch(r'([0-9.]+) s', cell)
    return float(match.group(1)) if match else None


def test_a_killed_inner_loop_is_braked_restarted_and_drives_again(repo_root, tmp_path):
    out = tmp_path / 'drill'
    result = subprocess.run(
        [sys.executable, '-m', 'sim_bridge.tools.fault_drill', '--faults', 'kill inner_loop',
         '--duration', '16', '--fault-at', '5', '--out', str(out)],
        cwd=repo_root, capture_output=True, text=True, timeout=300,
        env={**os.environ, 'REPO_ROOT': str(repo_root)})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    table = (out / 'fault_drill.md').read_text()
    fault, detected, braked, rejoined, _recovered, lost, code = _row(table, 'kill inner_loop')
    assert code == '0', table                       # respawn: the run completed
    assert _seconds(detected) is not None and _seconds(detected) < 1.0, table
    # the watchdog counts simulation time: command_timeout (0.15 s) and at most a period
    assert _seconds(braked) is not None and _seconds(braked) <= 0.2, table
    assert _seconds(rejoined) is not None, table     # the restarted node commands again
    assert lost == 'none (bag complete)', table
    summary = (out / 'kill_inner_loop' / 'summary.md').read_text()
    assert '1 death(s), 1 restart(s)' in summary, summary
