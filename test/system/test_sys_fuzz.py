"""Bad input against the live system: a run with the fuzzer alongside gives the very same
formation errors as a clean run, no node dies, and the refusals are logged, throttled."""
import os
import re
import subprocess
import sys
import time
from collections import Counter

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

LAUNCH = [sys.executable, '-m', 'sim_bridge.run.launcher', 'quick', '--duration', '3',
          '--no-record', '--no-plots', '--quiet']
FUZZ = [sys.executable, '-m', 'sim_bridge.tools.fuzz_surface', '--seed', '7',
        '--count', '400', '--time-limit', '60', '--robots', 'r1,r2']
REFUSAL = re.compile(r'\] \[([^\]]+)\]: refused (\S+): .* \[([^;\]]+); (\d+) so far\]$')


def _launch(repo_root, run_dir, *extra):
    return subprocess.Popen(LAUNCH + ['--run-dir', str(run_dir), *extra], cwd=repo_root,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, 'REPO_ROOT': str(repo_root)})


def test_fuzzed_run_is_identical_to_a_clean_run(repo_root, tmp_path):
    start = time.monotonic()
    clean = _launch(repo_root, tmp_path / 'clean')
    out, _ = clean.communicate(timeout=120)
    assert clean.returncode == 0, out[-3000:]

    # Paced to at least 10 s of wall time, so that the fuzzer reaches every node before the
    # run ends however fast the machine steps (the results are the same at any pace).
    fuzzed = _launch(repo_root, tmp_path / 'fuzzed', '--max-rtf', '0.3')
    fuzz = subprocess.run(FUZZ, cwd=repo_root, capture_output=True, text=True, timeout=120)
    out, _ = fuzzed.communicate(timeout=120)
    assert fuzzed.returncode == 0, out[-3000:] + fuzz.stdout[-3000:]
    print(fuzz.stdout)
    assert fuzz.returncode == 0, fuzz.stdout[-4000:] + fuzz.stderr[-3000:]
    assert time.monotonic() - start < 150

    # the results, to the byte
    assert (tmp_path / 'fuzzed' / 'formation_errors.csv').read_bytes() == \
        (tmp_path / 'clean' / 'formation_errors.csv').read_bytes()
    assert 'fully lockstep' in (tmp_path / 'fuzzed' / 'summary.md').read_text()

    # the fuzzer reached the system: topics and every node's parameter services
    rows = {line.split('|')[1].strip(): [c.strip() for c in line.split('|')[2:7]]
            for line in fuzz.stdout.splitlines() if line.startswith('| /')}
    tried = {name: int(cols[0]) for name, cols in rows.items()}
    for node in ('/plant', '/r1/leader_planner', '/r2/virtual_robot', '/r1/kinematic_controller',
                 '/r2/inner_loop'):
        assert tried.get(f'{node} parameters', 0) > 0, fuzz.stdout
    topic_inputs = sum(n for name, n in tried.items() if not name.endswith('parameters'))
    assert topic_inputs > 50, fuzz.stdout
    assert all(cols[2] == '0' and cols[4] == '0' for cols in rows.values()), fuzz.stdout

    # refusals logged with reasons, throttled per (source, rule)
    lines = []
    for log in (tmp_path / 'fuzzed' / 'logs').glob('*.log'):
        text = log.read_text(errors='replace')
        assert 'Traceback' not in text, f'{log.name}:\n{text[-3000:]}'
        lines += [m.groups() for m in map(REFUSAL.search, text.splitlines()) if m]
    sources = {source for _node, source, _rule, _n in lines}
    assert any(s.endswith('/odom') for s in sources) and \
        any(s.startswith('parameter') for s in sources), sources
    per_key = Counter((node, source, rule) for node, source, rule, _n in lines)
    # at most one line per key every 5 s: the fuzzed run lasts well under 30 s
    assert max(per_key.values()) <= 6, per_key.most_common(3)
    assert len(lines) < topic_inputs + sum(tried.values()), (len(lines), tried)
    assert any(int(n) > 1 for *_k, n in lines) or len(lines) < sum(tried.values())
