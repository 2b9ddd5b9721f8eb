"""Runs a study's runs: in parallel (one ROS domain each), resumable, with progress.

Each run is a real launch (``sim_bridge.run.launcher``, lockstep, recording a bag) in
``<out>/runs/<run id>/``: ``params.yaml`` (its overrides), ``launch.log`` and ``bag/``
(large, not kept in git). When it succeeded, what the report needs is kept apart, small
enough to commit, in ``<out>/results/``: ``<run id>.npz`` (the series the figures draw)
and ``<run id>.json`` (the run's metrics, written last and atomically). A run with a
result of the same fingerprint is finished and is not run again; a failed or interrupted
run is. So a clone of the repository can rewrite a study's report and resume it.
"""
from __future__ import annotations

import fcntl
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional

import yaml

from sim_bridge.study.spec import RunPlan, StudySpec

PROGRESS_PERIOD_S = 10.0
RUN_TIMEOUT_FACTOR = 20.0     # a run may take this many times its simulated time [s wall]
RUN_TIMEOUT_MIN_S = 300.0
DOMAIN_RANGE = range(1, 102)  # FastDDS's usable ROS_DOMAIN_IDs on Linux


@dataclass
class RunOutcome:
    plan: RunPlan
    ok: bool
    wall_s: float
    message: str = ''
    reused: bool = False


def code_version(repo_root: Path) -> str:
    """The commit the run's code came from ('+' if the tree had changes), or 'unknown'.
    Not part of the fingerprint: a study resumes across commits; --rerun runs it all again."""
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=repo_root,
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=repo_root, capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return (commit + ('+' if dirty else '')) or 'unknown'


def run_dir(out: Path, plan: RunPlan) -> Path:
    """Where a run is launched: its params, log and bag."""
    return out / 'runs' / plan.run_id


def result_path(out: Path, plan: RunPlan) -> Path:
    """The run's metrics (JSON), kept once it finished."""
    return out / 'results' / f'{plan.run_id}.json'


def traces_path(out: Path, plan: RunPlan) -> Path:
    """The run's traces for the figures (npz), kept once it finished."""
    return out / 'results' / f'{plan.run_id}.npz'


def finished_result(out: Path, spec: StudySpec, plan: RunPlan) -> Optional[dict]:
    """The stored result of a run that finished with this study's fingerprint, else None."""
    try:
        result = json.loads(result_path(out, plan).read_text())
    except (OSError, ValueError):
        return None
    return result if result.get('fingerprint') == spec.fingerprint(plan) else None


class DomainPool:
    """ROS_DOMAIN_IDs held with exclusive file locks (the scheme test/conftest.py uses),
    one per parallel run, so that runs (and test sessions) never hear each other."""

    def __init__(self, count: int, lock_dir: Optional[Path] = None):
        self._lock_dir = Path(lock_dir or os.environ.get('TMPDIR', '/tmp'))
        self._handles = []
        self.free: 'queue.Queue[int]' = queue.Queue()
        for domain in DOMAIN_RANGE:
            if len(self._handles) == count:
                break
            handle = open(self._lock_dir / f'formation-ros-domain-{domain}.lock', 'w')
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                continue
            self._handles.append(handle)
            self.free.put(domain)
        if len(self._handles) < count:
            self.release()
            raise RuntimeError(f'only {len(self._handles)} free ROS_DOMAIN_IDs for {count} '
                               'parallel runs')

    def release(self) -> None:
        for handle in self._handles:
            handle.close()
        self._handles = []


def launch_command(spec: StudySpec, plan: RunPlan, where: Path) -> List[str]:
    cmd = [sys.executable, '-m', 'sim_bridge.run.launcher', spec.scenario, '--mode', plan.mode,
           '--compose', spec.compose, '--quiet', '--no-plots', '--run-dir', str(where / 'launch'),
           '--record', str(where / 'bag'), '--params', str(where / 'params.yaml')]
    if spec.duration is not None:
        cmd += ['--duration', repr(spec.duration)]
    return cmd


class StudyRunner:
    """Runs what is not finished yet, ``jobs`` at a time; reports progress."""

    def __init__(self, spec: StudySpec, out: Path, jobs: int, repo_root: Path,
                 evaluate: Callable[[StudySpec, RunPlan, Path, Path], dict],
                 say: Callable[[str], None] = print):
        self.spec, self.out, self.jobs, self.repo_root = spec, Path(out), int(jobs), repo_root
        self.evaluate, self.say = evaluate, say
        self.outcomes: List[RunOutcome] = []
        self._lock = threading.Lock()
        self._running: Dict[str, float] = {}
        self._stop = threading.Event()
        self._procs: Dict[str, subprocess.Popen] = {}

    rerun = False       # run every run again, finished or not

    def pending(self) -> List[RunPlan]:
        if self.rerun:
            return self.spec.runs()
        return [p for p in self.spec.runs() if finished_result(self.out, self.spec, p) is None]

    def run(self) -> List[RunOutcome]:
        plans = self.spec.runs()
        todo = self.pending()
        done_before = len(plans) - len(todo)
        self.began = time.monotonic()
        self.total, self.done_before = len(plans), done_before
        self.say(f'study {self.spec.name}: {len(plans)} runs ({self.spec.seeds} seeds x '
                 f'{len(self.spec.modes)} modes x {len(self.spec.variants)} variants), '
                 f'{done_before} already finished, {len(todo)} to run, {self.jobs} at a time')
        if not todo:
            return []
        pool = DomainPool(min(self.jobs, len(todo)))
        previous = signal.signal(signal.SIGINT, self._on_interrupt) \
            if threading.current_thread() is threading.main_thread() else None
        ticker = threading.Thread(target=self._progress_loop, daemon=True)
        ticker.start()
        try:
            with ThreadPoolExecutor(max_workers=min(self.jobs, len(todo))) as executor:
                list(executor.map(lambda p: self._one(p, pool), todo))
        finally:
            self._stop.set()
            pool.release()
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
        self._progress(final=True)
        return self.outcomes

    def _on_interrupt(self, _signum, _frame):
        """Ctrl-C: stop starting runs; the running launches stop their nodes themselves
        (each got the signal too when run from a terminal; else they are sent SIGINT)."""
        if not self.interrupted:
            self.say('interrupted: stopping the running launches; finished runs are kept '
                     '(run the same command again to resume)')
        self.interrupted = True
        for proc in list(self._procs.values()):
            try:
                proc.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass

    interrupted = False

    def _one(self, plan: RunPlan, pool: DomainPool) -> None:
        if self.interrupted:
            return
        where = run_dir(self.out, plan)
        if where.exists():
            shutil.rmtree(where)           # an earlier failed or stale attempt
        for stale in (result_path(self.out, plan), traces_path(self.out, plan)):
            stale.unlink(missing_ok=True)
        where.mkdir(parents=True)
        (where / 'params.yaml').write_text(yaml.safe_dump(self.spec.run_params(plan),
                                                          sort_keys=False))
        domain = pool.free.get()
        began = time.monotonic()
        with self._lock:
            self._running[plan.run_id] = began
        try:
            outcome = self._launch(plan, where, domain)
        finally:
            pool.free.put(domain)
            with self._lock:
                self._running.pop(plan.run_id, None)
        outcome.wall_s = time.monotonic() - began
        with self._lock:
            self.outcomes.append(outcome)
        if not outcome.ok and not self.interrupted:
            self.say(f'  run {plan.run_id} failed: {outcome.message} (see {where}/launch.log)')

    def _launch(self, plan: RunPlan, where: Path, domain: int) -> RunOutcome:
        env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'REPO_ROOT': str(self.repo_root),
               'ROS_AUTOMATIC_DISCOVERY_RANGE': os.environ.get(
                   'ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')}
        began = time.monotonic()
        sim_s = self.spec.duration or 120.0
        limit = max(RUN_TIMEOUT_MIN_S, RUN_TIMEOUT_FACTOR * sim_s)
        with open(where / 'launch.log', 'w') as log:
            proc = subprocess.Popen(launch_command(self.spec, plan, where), cwd=self.repo_root,
                                    env=env, stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL)
            self._procs[plan.run_id] = proc
            try:
                code = proc.wait(timeout=limit)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                return RunOutcome(plan, False, 0.0, f'no end after {limit:.0f} s of wall time')
            finally:
                self._procs.pop(plan.run_id, None)
        if code != 0:
            return RunOutcome(plan, False, 0.0, f'the launch exited with code {code}')
        traces = traces_path(self.out, plan)
        traces.parent.mkdir(parents=True, exist_ok=True)
        try:
            result = self.evaluate(self.spec, plan, where, traces)
        except Exception as exc:    # noqa: BLE001 - a bad bag must not end the study
            return RunOutcome(plan, False, 0.0, f'evaluating its bag failed: {exc}')
        result.update(run_id=plan.run_id, variant=plan.variant.name, mode=plan.mode,
                      seed=plan.seed, fingerprint=self.spec.fingerprint(plan),
                      wall_s=time.monotonic() - began, commit=code_version(self.repo_root))
        final = result_path(self.out, plan)
        partial = final.with_name(final.name + '.partial')
        partial.write_text(json.dumps(result, indent=1, sort_keys=True, default=float))
        partial.replace(final)
        return RunOutcome(plan, True, 0.0)

    def _progress_loop(self) -> None:
        while not self._stop.wait(PROGRESS_PERIOD_S):
            self._progress()

    def _progress(self, final: bool = False) -> None:
        with self._lock:
            ok = sum(1 for o in self.outcomes if o.ok)
            failed = len(self.outcomes) - ok
            running = len(self._running)
        elapsed = time.monotonic() - self.began
        finished = self.done_before + ok
        rate = elapsed / max(1, len(self.outcomes))
        left = max(0, self.total - finished - failed)
        eta = '' if not self.outcomes or final else f', ~{_minutes(rate * left)} left'
        self.say(f'study {self.spec.name}: {finished}/{self.total} runs finished'
                 f'{f", {failed} failed" if failed else ""}'
                 f'{f", {running} running" if running else ""}, {_minutes(elapsed)} elapsed{eta}')


def _minutes(seconds: float) -> str:
    seconds = int(round(seconds))
    return f'{seconds // 60}m{seconds % 60:02d}s'
