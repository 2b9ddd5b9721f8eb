"""scripts/study.sh: run a named study and write its report.

usage: study.sh STUDY [--seeds N] [--jobs J] [--duration S] [--out DIR] [--report-only]
       study.sh --list | --readme

STUDY is a name of config/studies/ (``study.sh --list`` lists them) or a YAML file.
Launches (bags) go to ``<out>/runs/``, finished runs' results to ``<out>/results/``; the
same command again resumes (only runs not finished with the same settings are run),
``--report-only`` rewrites the report from the results.
Exit codes: 0 every run finished, 1 some failed (the report covers the others),
2 a bad study or option, 130 interrupted (finished runs kept).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import List, Optional

from sim_bridge.study.spec import StudyError, load_study, resolve_study


def _repo_root() -> Path:
    return Path(os.environ.get('REPO_ROOT', Path.cwd()))


def _say(text: str) -> None:
    print(f'[study] {text}', flush=True)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='study.sh', description=__doc__.split('\n')[0])
    parser.add_argument('study', nargs='?', help='a name of config/studies/ or a YAML file')
    parser.add_argument('--seeds', type=int, help='seeds per cell (default: the study\'s, 10)')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='runs at a time (default: the number of CPUs)')
    parser.add_argument('--duration', type=float, help='[s] simulated per run (default: '
                        'the study\'s, else the scenario\'s)')
    parser.add_argument('--out', type=Path, help='default: study/<name>')
    parser.add_argument('--rerun', action='store_true',
                        help='run every run again, also the finished ones (after a code change)')
    parser.add_argument('--report-only', action='store_true',
                        help='write the report from the finished runs, run nothing')
    parser.add_argument('--list', action='store_true', help='list the studies and exit')
    parser.add_argument('--readme', action='store_true',
                        help='rewrite the README\'s study block from every study\'s finished '
                        'runs, run nothing')
    args = parser.parse_args(argv)
    root = _repo_root()
    studies = root / 'config' / 'studies'
    if args.readme:
        from sim_bridge.study.readme import rewrite_readme
        _say(f'rewrote {rewrite_readme(root)}')
        return 0
    if args.list or not args.study:
        for path in sorted(studies.glob('*.yaml')):
            try:
                print(f'{path.stem}: {load_study(path).description.splitlines()[0]}')
            except StudyError as exc:
                print(f'{path.stem}: (invalid: {exc})')
        return 0 if args.list else 2
    try:
        spec = load_study(resolve_study(args.study, studies))
        if args.seeds is not None:
            spec = spec.with_seeds(args.seeds)
        if args.duration is not None:
            spec = spec.with_duration(args.duration)
        if args.jobs < 1:
            raise StudyError(f'--jobs must be >= 1, got {args.jobs}')
    except StudyError as exc:
        print(f'study.sh: {exc}', file=sys.stderr)
        return 2
    out = args.out or root / 'study' / spec.name
    out.mkdir(parents=True, exist_ok=True)
    from sim_bridge.study.report import write_report     # matplotlib: only when needed
    began = time.monotonic()
    failed = 0
    interrupted = False
    if not args.report_only:
        from sim_bridge.study.evaluate import evaluate_run
        from sim_bridge.study.runner import StudyRunner
        runner = StudyRunner(spec, out, args.jobs, root, evaluate_run, say=_say)
        runner.rerun = args.rerun
        outcomes = runner.run()
        failed = sum(1 for o in outcomes if not o.ok)
        interrupted = runner.interrupted
    from sim_bridge.study.report import load_results
    if not load_results(spec, out) and (out / 'report.md').is_file():
        _say(f'no finished runs in {out / "results"}: {out / "report.md"} is left as it is')
    else:
        report = write_report(spec, out, wall_s=None if args.report_only else
                              time.monotonic() - began, runs_failed=failed)
        _say(f'report: {report}')
    if interrupted:
        return 130
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
