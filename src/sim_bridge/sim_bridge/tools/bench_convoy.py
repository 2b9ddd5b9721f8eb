"""String stability of convoys per chain_reference option (a benchmark: numbers to
report, not a pass/fail test).

    python -m sim_bridge.tools.bench_convoy [--scenarios convoy6,convoy6_rough,convoy6_tight]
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
    '`reference` places eq. 1 (exact variant) on the leader\'s reference, whose yaw rate '
    'already holds the leader\'s estimated accelerations: every robot down the chain '
    'adds a derivative; on convoy6, from rest r3 was flagged infeasible (steering) at '
    't = 0.40 s, '
    'r4 to r6 by 1.2 s (reversing, speed), and the column behind r2 never settled. (In '
    'the bench before this one r2 too had left its place, from 20 s on; here it kept '
    'it: see the last note.)',
    '`path`: every follower of the column drives the same path at the same speed, so its '
    'error repeats the one ahead (ratios within 1 % of 1, up to 1.009) instead of '
    'growing; on flat ground the peaks (0.1 m) are in the second turn.',
    '`odom_path`: each follower drives the path its leader really drove, smoothed by '
    'that robot\'s own dynamics, so its error against its own reference is smaller '
    '(0.03 m on flat ground), but the ratios exceed 1 (up to 1.08 flat, 1.32 rough) and '
    'every tracking error stays in the path of all the robots behind: the column drifts '
    'off the route robot by robot.',
    '`smooth_path` (the default): as `path`, on the leader\'s reference '
    'path averaged over 4 m of arc length. r2\'s reference (eq. 1 on r1\'s measured '
    'odometry) is the hard one to track (r2: 0.096 m; robots on r1\'s planned path: '
    '0.005 m, below); with `path` every robot behind tracks that path again, with '
    '`smooth_path` each robot gets it averaged once more: flat peaks 0.012, 0.009, '
    '0.007, 0.005 m behind r2, ratios at most 0.771. With a 2 m window '
    '(`path_smoothing_m: 2.0`, run by hand with `--params`): 0.016, 0.015, 0.014, '
    '0.012 m, ratios 0.167, 0.929, 0.919, 0.843.',
    'The cost of `smooth_path`: every robot drives a path a little inside the one ahead '
    '(`python -m sim_bridge.tools.chain_drift`, kinematic, every robot exactly on its '
    'reference): largest distance from r2\'s reference path, the path the whole column '
    'drives with `path`, 0.10, 0.19, 0.26, 0.33 m for r3..r6 with 4 m (0.03, 0.05, '
    '0.08, 0.10 m with 2 m); from r1\'s path (which r2, on eq. 1, runs up to 1.156 m '
    'outside of in the turns) 1.114, 1.073, 1.031, 0.990 m (with `path` 1.156 m for '
    'all). It grows with the number of robots: a long column cuts its corners more and '
    'more.',
    'On rough ground `smooth_path` does not help (peaks 0.039-0.040 m, ratios 1.009, '
    '0.983, 1.005, 1.006): the peaks after the start are at the same place of the route '
    'for every robot (3 s apart) and the averaging does not lower them; their cause was '
    'not examined. r3\'s peak, the 1.009, is at t = 5 s, at the start (with `path` too).',
    'convoy6_tight (8 m turns; r2 on r1\'s planned path, `head_reference: path`): with '
    'eq. 1 for r2, as on convoy6, r6 peaked above r5 (`smooth_path` 0.011 against '
    '0.010 m, ratio 1.143; `path` 0.198 against 0.166 m, 1.191). Eq. 1\'s point 6 m '
    'behind r1 swings out in r1\'s turns, so r2\'s reference speed rises by up to '
    'sqrt(1 + (rho / R)^2) - 1 = 25 % on 8 m turns (8 % on 15 m), and a robot that '
    'follows at an arc-length delay takes its leader\'s current speed: r6 was in its '
    'first turn while r1 drove the second. On r1\'s planned path r2\'s reference '
    'speed is r1\'s.',
    'Tried and not kept (measured on convoy6 with code that is not on the branch): '
    '(1) `path` with the speed the path was driven with at s* instead of the leader\'s '
    'current speed: the point keeps its arc-length place but is told another speed, so '
    'r3 was 0.41 m off its reference at the start (the path\'s speeds from rest) and '
    '1.99 m off at the end (the column stops, the path there says 2 m/s): peaks 0.096, '
    '1.994, 1.994, 1.994, 1.994 m, ratios 20.8, 1.000, 1.000, 1.000. (2) every follower of '
    'a follower on r1\'s planned path (`/r1/virtual_odom`) at the summed spacing '
    '(12, 18, 24, 30 m): peaks 0.096, 0.0049, 0.0049, 0.0049, 0.0049 m, ratios 0.051, '
    '1.000000, 1.000006, 0.999997: the target only by equality (r5\'s ratio exceeds '
    'it in the sixth digit), r2 drives another path (eq. 1, up to 1.16 m outside the '
    'others\' in the turns), and it needs each robot to know the head and the summed spacing.',
    '`odom` and `reference` give other numbers than in the bench before this one (e.g. '
    'flat `odom` r6 43.5 m, was 17.8 m): the same `odom` run on the commit this branch '
    'started from gives the same numbers to the last digit, so the difference comes '
    'from changes made between that bench and it (the history has, among others, '
    'changes to the plant identification and to the exact virtual robot at rest; which '
    'one was not examined); a diverging chain is sensitive to any change.',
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
    parser.add_argument('--scenarios', default='convoy6,convoy6_rough,convoy6_tight')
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
