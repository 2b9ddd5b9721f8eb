"""String stability of a convoy run: peak and RMS errors per follower along the chain,
and the amplification ratios from one follower to the next.

    python -m sim_bridge.analysis.convoy RUN_DIR [--scenario NAME] [--after S] [--json]

reads ``RUN_DIR/formation_errors.csv`` (every formation_error of the run, written by the
launcher) and the chain from the scenario (each follower's leader at t = 0, from its
params file; ``--scenario``, else the name in ``RUN_DIR/summary.md``). The metric is
``formation_kinematics.metrics.string_stability``.
"""
from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from pathlib import Path
from typing import Dict, List, Optional

from formation_kinematics.metrics import string_stability, string_stability_table


def read_error_series(path: Path) -> Dict[str, tuple]:
    """robot -> (t, x_e, y_e, theta_e) lists from a formation_errors.csv."""
    series: Dict[str, List[list]] = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            cols = series.setdefault(row['robot'], [[], [], [], []])
            for col, key in zip(cols, ('t_s', 'x_e_m', 'y_e_m', 'theta_e_rad')):
                col.append(float(row[key]))
    return {robot: tuple(cols) for robot, cols in series.items()}


def chain_leaders(scenario) -> Dict[str, str]:
    """Each follower's leader at t = 0."""
    return {robot: scenario.initial_leader(robot) for robot in scenario.followers}


def is_chain(scenario) -> bool:
    """True when some follower follows a follower at t = 0."""
    leaders = chain_leaders(scenario)
    return any(leader in leaders for leader in leaders.values())


def scenario_name_from_summary(run_dir: Path) -> Optional[str]:
    summary = run_dir / 'summary.md'
    if not summary.exists():
        return None
    match = re.match(r'# Run summary: (\S+)', summary.read_text())
    return match.group(1) if match else None


def main(argv=None) -> int:
    from sim_bridge.run.launcher import repo_root
    from sim_bridge.run.scenario import load_scenario, resolve_scenario_path
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('run_dir', type=Path)
    parser.add_argument('--scenario', help='scenario name or path (default: the run\'s)')
    parser.add_argument('--after', type=float, default=0.0,
                        help='leave out the samples before this time [s]')
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')
    args = parser.parse_args(argv)
    errors_csv = args.run_dir / 'formation_errors.csv'
    name = args.scenario or scenario_name_from_summary(args.run_dir)
    if not errors_csv.exists() or not name:
        print(f'error: {args.run_dir} has no formation_errors.csv or summary.md '
              '(a run directory of scripts/launch_formation.sh)', file=sys.stderr)
        return 2
    root = repo_root()
    scenario = load_scenario(resolve_scenario_path(name, root / 'config'),
                             root / 'config' / 'formations.yaml')
    result = string_stability(read_error_series(errors_csv), chain_leaders(scenario),
                              after_s=args.after)
    if args.json:
        print(json.dumps({
            'robots': [r.__dict__ for r in result.robots],
            'ratios': [a.__dict__ for a in result.ratios],
            'max_peak_ratio': result.max_peak_ratio}, indent=1))
    else:
        print(string_stability_table(result), end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
