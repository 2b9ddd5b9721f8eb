"""String stability of convoys per chain_reference option (a benchmark: numbers to
report, not a pass/fail test).

    python -m sim_bridge.tools.bench_convoy [--scenarios convoy6,convoy6_rough]
        [--options odom,reference,path,odom_path] [--out bench/convoy.md]
        [--keep DIR]

Each run is ``scripts/launch_formation.sh SCENARIO --chain-reference OPTION`` (lockstep,
so the numbers do not depend on the machine; all nodes in one process, which gives the
same results to the last bit), measured with
``formation_kinematics.metrics.string_stability`` on its formation_errors.csv.
"""
from __future__ import annotations

import argparse
import math
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from formation_kinematics.chain import CHAIN_REFERENCES
from formation_kinematics.metrics import string_stability
from sim_bridge.analysis.convoy import chain_leaders, read_error_series
from sim_bridge.run.launcher import repo_root
from sim_bridge.run.scenario import load_scenario, resolve_scenario_path

WHAT = {
    'odom': "the leader's measured odometry, eq. 1 (the behaviour before chains had options)",
    'reference': "the leader's reference (virtual_odom), eq. 1, exact variant",
    'path': "the leader's reference, followed along its path at an arc-length delay",
    'odom_path': "the leader's measured path at an arc-length delay",
    'smooth_path': "as `path`, on the leader's reference path averaged over 4 m of arc "
                   "length (`path_smoothing_m`)",
}


NOTES = (
    'r2 follows the head leader r1, so `chain_reference` does not change its reference: '
    'on convoy6 it is eq. 1 (exact variant) on r1\'s odometry; on convoy6_rough r2 has '
    '`head_reference: path` (r1\'s planned path), because with eq. 1 on r1\'s bumpy '
    'odometry r2 lost its place within 3 s of the start (peak error 73 m, and the '
    'whole column with it, with `path` too).',
    'The option does not change r2\'s reference, yet with `reference` r2 too left its '
    'place, from 20 s on (r3 had left its place at 2 s): most likely robots behind it '
    'ran into it (the plant simulates contacts); this was not examined further.',
    '`reference` places eq. 1 (exact variant) on the leader\'s reference, whose yaw rate '
    'already holds the leader\'s estimated accelerations: every robot down the chain '
    'adds a derivative, and from rest the column was flagged infeasible (turn radius '
    'and reversing) at t = 0.05 s and never settled.',
    '`path`: every follower of the column drives the same path at the same speed, so its '
    'error repeats the one ahead (ratios within 1 % of 1) instead of growing; the '
    'remaining 0.1 m on flat ground is the tracking lag in the turns\' clothoid '
    'transitions, the same for every robot.',
    '`odom_path`: each follower drives the path its leader really drove, smoothed by '
    'that robot\'s own dynamics, so its error against its own reference is smaller '
    '(0.03 m), but the ratios exceed 1 (up to 1.08) and every tracking error stays in '
    'the path of all the robots behind: the column drifts off the route robot by robot. '
    '`path` keeps every robot on one path with ratios at 1, and is the default.',
    'Not run (time): `reference` and `odom_path` on rough ground.',
)


def run_one(scenario: str, option: str, run_dir: Path, reuse: bool = False,
            run: bool = True) -> dict:
    start = time.monotonic()
    if not run and not (run_dir / 'summary.md').exists():
        return {'scenario': scenario, 'option': option, 'exit': None, 'wall_s': 0.0,
                'outcome': 'not run'}
    if reuse and (run_dir / 'summary.md').exists():
        # a run of an earlier call (--keep DIR): lockstep, so running it again would
        # give the same numbers
        result = subprocess.CompletedProcess([], 0, '', '')
        text = (run_dir / 'summary.md').read_text()
        if '- outcome: completed' not in text:
            result.returncode = 1
            result.stdout = text
    else:
        result = subprocess.run(
            [sys.executable, '-m', 'sim_bridge.run.launcher', scenario, '--chain-reference',
             option, '--compose', 'all', '--run-dir', str(run_dir), '--no-record',
             '--no-plots', '--quiet'], capture_output=True, text=True)
    row = {'scenario': scenario, 'option': option, 'exit': result.returncode,
           'wall_s': time.monotonic() - start}
    summary = run_dir / 'summary.md'
    outcome = next((line for line in summary.read_text().splitlines()
                    if line.startswith('- outcome:')), '') if summary.exists() else ''
    row['outcome'] = outcome.replace('- outcome: ', '') or 'no summary'
    if not (run_dir / 'formation_errors.csv').exists():
        return row
    root = repo_root()
    sc = load_scenario(resolve_scenario_path(scenario, root / 'config'),
                       root / 'config' / 'formations.yaml')
    series = read_error_series(run_dir / 'formation_errors.csv')
    row['sim_t'] = max(s[0][-1] for s in series.values())
    row['duration'] = sc.duration
    row['result'] = string_stability(series, chain_leaders(sc))
    if result.returncode != 0:
        for line in (result.stdout + result.stderr).splitlines():
            if 'ERROR' in line or 'stalled' in line:
                row['note'] = line.strip()[:200]
                break
    return row


def _f(value, digits=3):
    return '-' if value is None or (isinstance(value, float) and math.isnan(value)) \
        else f'{value:.{digits}f}'


def write_report(rows, out: Path) -> str:
    lines = ['# Convoys: string stability per chain_reference option', '',
             'Written by `scripts/bench_convoy.sh` (lockstep, so machine-independent; '
             f'{platform.node()}, {time.strftime("%Y-%m-%d")}). Each follower follows the '
             'robot ahead at 6 m; errors are eq. 3\'s position error |(x_e, y_e)| against '
             "the robot's own virtual robot, over the whole run. The amplification ratio "
             "of a follower is its peak error over its leader's (r2 follows the head "
             'leader r1 and has none): <= 1 everywhere means the error does not grow '
             'down the chain.', '', '| option | what the reference of a follower of a '
             'follower is built from |', '|---|---|']
    lines += [f'| `{o}` | {WHAT[o]} |' for o in CHAIN_REFERENCES]
    for scenario in dict.fromkeys(r['scenario'] for r in rows):
        lines += ['', f'## {scenario}', '']
        sub = [r for r in rows if r['scenario'] == scenario]
        robots = []
        for r in sub:
            if 'result' in r:
                robots = [x.robot for x in r['result'].robots]
                break
        header = ['option', 'outcome'] + [f'{x} peak / RMS [m]' for x in robots] + \
            ['ratios (peak)', 'largest ratio']
        lines += ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
        for r in sub:
            if 'result' not in r:
                lines.append(f"| `{r['option']}` | {r['outcome']} |" + ' |' * (len(header) - 2))
                continue
            res = r['result']
            by = {x.robot: x for x in res.robots}
            outcome = r['outcome']
            if r['sim_t'] < r['duration'] - 1e-6:
                outcome += f" at {r['sim_t']:.1f} s of {r['duration']:g}"
            cells = [f"`{r['option']}`", outcome]
            cells += [f'{_f(by[x].peak_position_error_m)} / {_f(by[x].rms_position_error_m)}'
                      if x in by else '-' for x in robots]
            cells.append(', '.join(_f(a.peak_ratio, 3) for a in res.ratios))
            cells.append(_f(res.max_peak_ratio, 3))
            lines.append('| ' + ' | '.join(cells) + ' |')
        notes = [r for r in sub if r.get('note')]
        if notes:
            lines.append('')
            lines += [f"- `{r['option']}`: {r['note']}" for r in notes]
    lines += ['', '## Notes', ''] + [f'- {n}' for n in NOTES]
    text = '\n'.join(lines) + '\n'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenarios', default='convoy6,convoy6_rough')
    parser.add_argument('--options', default=','.join(CHAIN_REFERENCES))
    parser.add_argument('--out', type=Path, default=Path('bench/convoy.md'))
    parser.add_argument('--keep', type=Path, help='keep the run directories here; a run '
                        'already there (an earlier call) is read, not run again')
    parser.add_argument('--no-run', action='store_true', help='with --keep: only read the '
                        'runs already there (the others are reported as not run)')
    args = parser.parse_args(argv)
    if args.no_run and args.keep is None:
        parser.error('--no-run needs --keep DIR')
    options = [o for o in args.options.split(',') if o]
    bad = [o for o in options if o not in CHAIN_REFERENCES]
    if bad:
        parser.error(f"unknown option(s) {', '.join(bad)}; one of {', '.join(CHAIN_REFERENCES)}")
    base = args.keep or Path(tempfile.mkdtemp(prefix='bench_convoy_'))
    rows = []
    for scenario in [s for s in args.scenarios.split(',') if s]:
        for option in options:
            print(f'[bench_convoy] {scenario} --chain-reference {option} ...', flush=True)
            rows.append(run_one(scenario, option, base / f'{scenario}-{option}',
                                reuse=args.keep is not None, run=not args.no_run))
            print(f"[bench_convoy]   {rows[-1]['outcome']}, {rows[-1]['wall_s']:.0f} s wall",
                  flush=True)
    print(write_report(rows, args.out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
