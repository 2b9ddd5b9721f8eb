"""Run scenarios in several inner-loop modes and tabulate wall time, real-time factor
and formation errors (a benchmark: numbers to report, not a pass/fail test).

    python -m sim_bridge.tools.bench_scenarios [--scenarios sim1_circle,sim2_canyon]
        [--modes cm_dynamics,pid,cm_compensation,passthrough] [--out bench/scenarios.md]
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from formation_kinematics.metrics import summarize_formation_errors
from sim_bridge.run.launcher import repo_root
from sim_bridge.run.scenario import INNER_LOOP_MODES, load_scenario, resolve_scenario_path


def read_errors(path: Path):
    series = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            series.setdefault(row['robot'], []).append(
                [float(row[k]) for k in ('t_s', 'x_e_m', 'y_e_m', 'theta_e_rad')])
    return series


def run_one(scenario: str, mode: str, run_dir: Path) -> dict:
    start = time.monotonic()
    result = subprocess.run([sys.executable, '-m', 'sim_bridge.run.launcher', scenario,
                             '--mode', mode, '--run-dir', str(run_dir), '--no-record',
                             '--no-plots', '--quiet'], capture_output=True, text=True)
    wall = time.monotonic() - start
    row = {'scenario': scenario, 'mode': mode, 'exit': result.returncode, 'wall_s': wall}
    errors_file = run_dir / 'formation_errors.csv'
    if result.returncode != 0 or not errors_file.exists():
        row['note'] = (result.stdout + result.stderr).strip().splitlines()[-1:] or ['']
        return row
    root = repo_root()
    sc = load_scenario(resolve_scenario_path(scenario, root / 'config'),
                       root / 'config' / 'formations.yaml')
    switches = tuple(e.time for e in sc.events)
    series = read_errors(errors_file)
    sim_t = max(s[-1][0] for s in series.values())
    row['rtf'] = sim_t / wall
    row['robots'] = {}
    for robot, rows in series.items():
        t, xe, ye, te = (list(c) for c in zip(*rows))
        segments = summarize_formation_errors(t, xe, ye, te, switch_times=switches)
        row['robots'][robot] = (segments[-1], max(s.peak_position_error_m for s in segments[1:])
                                if len(segments) > 1 else float('nan'),
                                [s.convergence_time_s for s in segments])
    return row


def to_markdown(rows) -> str:
    lines = ['| scenario | mode | wall [s] | real-time factor | robot | final pos. [m] | '
             'final angle [deg] | peak pos. after 1st switch [m] | convergence per segment [s] |',
             '|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        if row['exit'] != 0:
            lines.append(f"| {row['scenario']} | {row['mode']} | {row['wall_s']:.1f} | "
                         f"FAILED (exit {row['exit']}) | | | | | {row.get('note')} |")
            continue
        for robot, (last, peak_after, conv) in row['robots'].items():
            conv_text = ', '.join('-' if math.isnan(c) else f'{c:.1f}' for c in conv)
            lines.append(f"| {row['scenario']} | {row['mode']} | {row['wall_s']:.1f} | "
                         f"{row['rtf']:.2f} | {robot} | {last.final_position_error_m:.4f} | "
                         f"{math.degrees(last.final_angle_error_rad):.3f} | "
                         f"{peak_after:.3f} | {conv_text} |")
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--scenarios', default='sim1_circle,sim2_canyon')
    parser.add_argument('--modes', default=','.join(INNER_LOOP_MODES))
    parser.add_argument('--out', type=Path, default=repo_root() / 'bench' / 'scenarios.md')
    parser.add_argument('--run-root', type=Path, default=repo_root() / 'runs' / 'bench')
    args = parser.parse_args(argv)
    rows = []
    for scenario in args.scenarios.split(','):
        for mode in args.modes.split(','):
            run_dir = args.run_root / f'{scenario}-{mode}-{int(time.time())}'
            print(f'bench: {scenario} {mode} ...', flush=True)
            rows.append(run_one(scenario, mode, run_dir))
            print(to_markdown(rows[-1:]), flush=True)
    load = os.getloadavg()
    header = (f'# Scenario benchmark\n\nLockstep, no recording, {platform.node()}, '
              f'{os.cpu_count()} cores, load average at the end {load[0]:.2f}. '
              'Errors are the means over the last 5 s; convergence: time after each '
              'formation segment start until the error stays below 0.2 m and 2 deg '
              '("-": never).\n\n')
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(header + to_markdown(rows))
    print(f'bench: table written to {args.out}')
    return 0 if all(r['exit'] == 0 for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
