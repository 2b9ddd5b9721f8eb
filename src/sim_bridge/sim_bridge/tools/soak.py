"""soak: a long real-time run, every process's memory sampled, and how the run stops.

    python -m sim_bridge.tools.soak [--scenario quick | --robots N] [--duration 1800]
                                    [--sample-every 30] [--warm-up 120] [--stop end|ctrl-c]
                                    [--compose none|robot|all] [--out DIR]

Not a test: a check of what a test cannot afford. It launches a real-time run (no bag,
no figures), samples the resident memory of every process (from the launcher's
pids.yaml) every ``--sample-every`` seconds, and at the end (the run's own end, or a
Ctrl-C as a user would give it with ``--stop ctrl-c``) measures how long the launcher
took to stop everything and whether any process needed more than SIGINT. It writes
``<out>/soak.md``: per process the memory after the warm-up and at the end, the growth
and its rate, against GROWTH_BOUND_MIB.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

import yaml

GROWTH_BOUND_MIB = 10.0     # [MiB] per process over the run, after the warm-up
STOP_BOUND_S = 5.0          # [s wall] from the end (or Ctrl-C) to every process stopped


def rss_mib(pid: int) -> float:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def growth_rows(samples: Dict[str, List[tuple]], warm_up_s: float) -> List[tuple]:
    """Per process (name, MiB after warm-up, MiB at the end, growth [MiB], rate [MiB/h]);
    samples: name -> [(t [s wall], MiB)]. Pure."""
    rows = []
    for name, series in samples.items():
        kept = [(t, m) for t, m in series if t >= warm_up_s and m == m]
        if len(kept) < 2:
            continue
        (t0, m0), (t1, m1) = kept[0], kept[-1]
        rate = (m1 - m0) / (t1 - t0) * 3600.0 if t1 > t0 else float('nan')
        rows.append((name, m0, m1, m1 - m0, rate))
    return rows


def memory_verdict(worst_growth_mib: float, warm_up_s: float) -> str:
    """The summary's memory line: the largest growth against the bound, or why there is
    none (a run that ended within the warm-up has no two samples after it). Pure."""
    if math.isnan(worst_growth_mib):
        return (f'not measured: no process had two samples after the {warm_up_s:g} s '
                'warm-up (a longer --duration, or a shorter --warm-up)')
    verdict = 'within' if worst_growth_mib <= GROWTH_BOUND_MIB else 'EXCEEDED'
    return (f'largest growth {worst_growth_mib:.1f} MiB after the {warm_up_s:g} s warm-up '
            f'(bound {GROWTH_BOUND_MIB:g} MiB per process): {verdict}')


def _pids(run_dir: Path) -> Dict[str, int]:
    try:
        return yaml.safe_load((run_dir / 'pids.yaml').read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}


def scenario_arg(args, out: Path) -> str:
    if args.robots:
        from sim_bridge.tools.bench_system import write_wedge_scenario
        return str(write_wedge_scenario(out / f'wedge{args.robots}', args.robots, 'flat',
                                        args.duration))
    return args.scenario


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='soak', description=__doc__.split('\n')[0])
    parser.add_argument('--scenario', default='quick')
    parser.add_argument('--robots', type=int, help='a flat wedge of N robots instead')
    parser.add_argument('--duration', type=float, default=1800.0, help='[s] of simulation')
    parser.add_argument('--sample-every', type=float, default=30.0, help='[s wall]')
    parser.add_argument('--warm-up', type=float, default=120.0,
                        help='[s wall] memory growth counts from here (imports, caches)')
    parser.add_argument('--stop', choices=('end', 'ctrl-c'), default='end',
                        help='let the run end by itself, or interrupt it at --duration')
    parser.add_argument('--compose', default='none')
    parser.add_argument('--out', type=Path,
                        default=Path('runs') / time.strftime('soak-%Y%m%d-%H%M%S'))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    run_dir = args.out / 'run'
    duration = args.duration + (600.0 if args.stop == 'ctrl-c' else 0.0)
    cmd = [sys.executable, '-m', 'sim_bridge.run.launcher', scenario_arg(args, args.out),
           '--realtime', '--duration', str(duration), '--no-record', '--no-plots',
           '--compose', args.compose, '--run-dir', str(run_dir)]
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print(f'[soak] {" ".join(cmd[3:])}', flush=True)
    log = open(args.out / 'launch.log', 'w')
    launch = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    start = time.monotonic()
    samples: Dict[str, List[tuple]] = {}
    next_sample = 0.0
    stop_began = None
    try:
        while launch.poll() is None:
            now = time.monotonic() - start
            if now >= next_sample:
                for name, pid in _pids(run_dir).items():
                    samples.setdefault(name, []).append((now, rss_mib(pid)))
                total = sum(s[-1][1] for s in samples.values() if s and s[-1][0] == now)
                print(f'[soak] {now:7.0f} s wall: {len(samples)} processes, '
                      f'{total:.0f} MiB resident', flush=True)
                next_sample = now + args.sample_every
            if args.stop == 'ctrl-c' and stop_began is None and now >= args.duration:
                stop_began = time.monotonic()
                launch.send_signal(signal.SIGINT)
            time.sleep(0.2)
    finally:
        if launch.poll() is None:
            launch.kill()
        launch.wait()
        log.close()
    summary = (run_dir / 'summary.md').read_text() if (run_dir / 'summary.md').exists() else ''
    shutdown = next((line[len('- shutdown: '):] for line in summary.splitlines()
                     if line.startswith('- shutdown')), 'no shutdown line in the summary')
    rows = growth_rows(samples, args.warm_up)
    worst = max((r[3] for r in rows), default=float('nan'))
    memory = memory_verdict(worst, args.warm_up)
    lines = [f'# Soak: {" ".join(cmd[3:])}', '',
             f'Machine: {os.cpu_count()} cores. {time.monotonic() - start:.0f} s wall; '
             f'launcher exit code {launch.returncode}'
             + (f'; Ctrl-C to launcher exit {time.monotonic() - stop_began:.1f} s'
                if stop_began else '') + '.', '',
             f'- shutdown: {shutdown} (bound {STOP_BOUND_S:g} s, no SIGKILL)',
             f'- memory: {memory}', '',
             '| process | MiB after warm-up | MiB at the end | growth [MiB] | rate [MiB/h] |',
             '|---|---|---|---|---|']
    lines += [f'| {n} | {m0:.1f} | {m1:.1f} | {g:+.1f} | {r:+.2f} |' for n, m0, m1, g, r in rows]
    text = '\n'.join(lines) + '\n'
    (args.out / 'soak.md').write_text(text)
    print(text, flush=True)
    return 0 if launch.returncode in (0, 130) else 1


if __name__ == '__main__':
    sys.exit(main())
