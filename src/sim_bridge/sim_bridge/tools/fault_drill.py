"""fault_drill: inject faults into real-time runs and measure what the system does.

    python -m sim_bridge.tools.fault_drill [--scenario quick] [--duration 40] [--fault-at 10]
                                           [--faults NAME,...] [--out DIR]

Each fault gets a run of its own (real time, supervision respawn, recorded): at
``--fault-at`` seconds of simulation time one process is killed (SIGKILL), stopped for
2 s (SIGSTOP, then SIGCONT), or, for the plant, killed while the launcher is held
(so that what the orphaned nodes do can be watched). Afterwards the bag tells:

- detected after: from the fault to the launcher's report of the death on /diagnostics
  (for a stopped process, which does not die: to the plant's watchdog braking its robot);
- braked after: from the robot's last command to the watchdog's brake (target <= 0.2 s);
- rejoined after: from the fault to the robot's first command again;
- formation recovered: the follower's position error back under the bound and staying;
- data lost: what the bag misses (the recorder's fault: what recovery gets back).

Prints the table and writes it to ``<out>/fault_drill.md``. Times are simulation time
from the stamps (real time: close to wall time; the run's real-time factor is given).
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import yaml

RECOVERY_BOUND_M = 0.5     # [m] the follower's position error counted as recovered
STOP_S = 2.0               # [s wall] how long a SIGSTOP lasts
CPU_WINDOW_S = 2.0         # [s wall] the plant's fault: nodes watched for spinning

# name -> (process as the launcher names it, how, the robot it affects)
FAULTS = {
    'kill leader_planner': ('r1/leader_planner', 'kill', 'r1'),
    'kill virtual_robot': ('r2/virtual_robot', 'kill', 'r2'),
    'kill kinematic_controller': ('r2/kinematic_controller', 'kill', 'r2'),
    'kill inner_loop': ('r2/inner_loop', 'kill', 'r2'),
    'stop inner_loop 2 s': ('r2/inner_loop', 'stop', 'r2'),
    'kill recorder': ('recorder', 'kill', None),
    'kill plant': ('plant', 'kill plant', None),
}


@dataclass
class FaultResult:
    fault: str
    injected_at_s: Optional[float] = None     # [s sim]
    detected_after_s: Optional[float] = None
    braked_after_s: Optional[float] = None
    rejoined_after_s: Optional[float] = None
    recovered: str = ''
    data_lost: str = ''
    launcher_exit: Optional[int] = None
    notes: List[str] = field(default_factory=list)

    def row(self) -> str:
        def s(v):
            return '-' if v is None else f'{v:.3f} s'
        return (f'| {self.fault} | {s(self.detected_after_s)} | {s(self.braked_after_s)} | '
                f'{s(self.rejoined_after_s)} | {self.recovered or "-"} | '
                f'{self.data_lost or "-"} | {self.launcher_exit} |')


TABLE_HEAD = ('| fault | detected after | braked after | rejoined after | formation recovered '
              f'(pos. error < {RECOVERY_BOUND_M:g} m) | data lost | launcher exit |\n'
              '|---|---|---|---|---|---|---|')


# ---- reading a run's bag (pure apart from the bag library) ---------------------------

def command_gap(stamps: List[float], after_s: float) -> Tuple[Optional[float], Optional[float]]:
    """(last command before the first gap (> 0.1 s) in ``stamps`` that ends after
    ``after_s``, first command after it) [s]: the silence a fault caused; (last command,
    None) if none ended. Stamps sorted, one per period."""
    for a, b in zip(stamps, stamps[1:]):
        if b > after_s and b - a > 0.1:
            return a, b
    # No silence that ended: the commands stopped for good (or never did) at the last.
    return (stamps[-1] if stamps else None), None


def recovery(errors: List[Tuple[float, float]], after_s: float, bound_m: float) -> str:
    """When the position error (t, |e|) is under bound_m from then on, after after_s."""
    tail = [(t, e) for t, e in errors if t >= after_s]
    if not tail:
        return 'no data'
    peak = max(e for _t, e in tail)
    settled = None
    for t, e in reversed(tail):
        if e >= bound_m:
            break
        settled = t
    if settled is None:
        return f'no: {tail[-1][1]:.2f} m at the end (peak {peak:.2f} m)'
    return f'yes, {settled - after_s:.1f} s after the fault (peak {peak:.2f} m)'


def read_run(bag: Path, robot: str) -> dict:
    """From a run's bag: the robot's command stamps, diagnostics, r2's formation error."""
    from sim_bridge.bag import decode, open_bag
    reader = open_bag(bag, allow_truncated=True)
    commands, diagnostics, errors = [], [], []
    topics = [t for t in (f'/{robot}/cmd_effort', f'/{robot}/cmd_drive') if robot] + [
        '/diagnostics', '/r2/formation_error']
    for m in reader.messages(topics=[t for t in topics if t in reader.topics]):
        msg = decode(m.type_name, m.data)
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if m.topic == '/diagnostics':
            diagnostics += [(stamp, s.name, s.message) for s in msg.status]
        elif m.topic == '/r2/formation_error':
            errors.append((stamp, math.hypot(msg.vector.x, msg.vector.y)))
        else:
            commands.append(stamp)
    return {'commands': sorted(set(commands)), 'diagnostics': diagnostics,
            'errors': sorted(errors)}


def summary_deaths(summary_text: str, process: str) -> List[float]:
    """The simulation times [s] at which summary.md says ``process`` died."""
    found = re.findall(rf'^- death: {re.escape(process)} died \(exit code -?\d+\) at t = '
                       r'([0-9.]+) s', summary_text, flags=re.M)
    return [float(t) for t in found]


def formation_error_norms(csv_path: Path, robot: str = 'r2') -> List[Tuple[float, float]]:
    """(t, |(x_e, y_e)|) of a robot from the run's formation_errors.csv (the launcher
    receives them all, whatever happened to the recorder)."""
    out = []
    with open(csv_path) as f:
        for row in csv.DictReader(f):
            if row['robot'] == robot:
                out.append((float(row['t_s']),
                            math.hypot(float(row['x_e_m']), float(row['y_e_m']))))
    return out


def measure(result: FaultResult, process: str, robot: Optional[str], bag: Path,
            run_dir: Path) -> None:
    """Fill the result's columns from the run's bag, its summary and its errors."""
    run = read_run(bag, robot)
    t0 = result.injected_at_s
    deaths = [t for t, name, msg in run['diagnostics']
              if name == f'launch: {process}' and msg.startswith('died') and t >= t0 - 0.5]
    if not deaths and (run_dir / 'summary.md').exists():   # the recorder's own death
        deaths = [t for t in summary_deaths((run_dir / 'summary.md').read_text(), process)
                  if t >= t0 - 0.5]
    if deaths:
        result.detected_after_s = max(0.0, deaths[0] - t0)
    if robot:
        last, first = command_gap(run['commands'], t0 - 0.5)
        brakes = [t for t, name, msg in run['diagnostics']
                  if name == f'plant: watchdog {robot}' and msg.startswith('braked')
                  and last is not None and t >= last]
        if last is not None and brakes:
            result.braked_after_s = brakes[0] - last
            if not deaths:
                result.detected_after_s = max(0.0, brakes[0] - t0)
        if first is not None:
            result.rejoined_after_s = first - t0
    csv_path = run_dir / 'formation_errors.csv'
    errors = formation_error_norms(csv_path) if csv_path.exists() else run['errors']
    result.recovered = recovery(errors, t0, RECOVERY_BOUND_M)


# ---- running one fault -------------------------------------------------------------

class ClockWatch:
    """The latest /clock [s], in a thread of its own (rclpy, on the run's domain)."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        rclpy.init()
        self.node = rclpy.create_node('fault_drill')
        self.now = None
        self.node.create_subscription(
            Clock, '/clock', self._on_clock,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self._running:
            self.executor.spin_once(timeout_sec=0.05)

    def _on_clock(self, msg) -> None:
        self.now = msg.clock.sec + msg.clock.nanosec * 1e-9

    def close(self) -> None:
        import rclpy
        self._running = False
        self.thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def _pids(run_dir: Path) -> Dict[str, int]:
    try:
        return yaml.safe_load((run_dir / 'pids.yaml').read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}


def _cpu_ticks(pid: int) -> Optional[int]:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return int(fields[11]) + int(fields[12])      # utime + stime [clock ticks]
    except (OSError, IndexError, ValueError):
        return None


def node_cpu(pids: Dict[str, int], window_s: float) -> Dict[str, float]:
    """CPU share [%] of each process over window_s of wall time."""
    before = {n: _cpu_ticks(p) for n, p in pids.items()}
    time.sleep(window_s)
    hz = os.sysconf('SC_CLK_TCK')
    out = {}
    for n, p in pids.items():
        after = _cpu_ticks(p)
        if before[n] is not None and after is not None:
            out[n] = 100.0 * (after - before[n]) / hz / window_s
    return out


def run_fault(name: str, args, clock: ClockWatch, out: Path) -> FaultResult:
    process, how, robot = FAULTS[name]
    run_dir = out / name.replace(' ', '_')
    cmd = [sys.executable, '-m', 'sim_bridge.run.launcher', args.scenario, '--realtime',
           '--duration', str(args.duration), '--supervision', 'respawn', '--run-dir',
           str(run_dir), '--no-plots', '--quiet']
    result = FaultResult(name)
    shutil.rmtree(run_dir, ignore_errors=True)      # a run of this drill's own, afresh
    print(f'[drill] {name}: {" ".join(cmd[3:])}', flush=True)
    log = open(out / f'{run_dir.name}.launch.log', 'w')
    launch = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120 + args.fault_at * 3
        while (clock.now or 0.0) < args.fault_at and launch.poll() is None:
            if time.monotonic() > deadline:
                result.notes.append('the run did not reach the fault time')
                return result
            time.sleep(0.02)
        pid = _pids(run_dir).get(process)
        if pid is None:
            result.notes.append(f'no live process {process}')
            return result
        result.injected_at_s = clock.now
        if launch.poll() is not None:
            result.notes.append(f'the run ended before the fault (exit {launch.returncode})')
            return result
        if how == 'kill':
            os.kill(pid, signal.SIGKILL)
        elif how == 'stop':
            os.kill(pid, signal.SIGSTOP)
            time.sleep(STOP_S)
            os.kill(pid, signal.SIGCONT)
        else:
            _kill_plant(launch, pid, run_dir, result)
        launch.wait(timeout=args.duration * 4 + 120)
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.wait()
        log.close()
    result.launcher_exit = launch.returncode
    bag = run_dir / 'bag'
    if how == 'kill plant':
        return result
    if process == 'recorder':
        result.data_lost = _recovered(bag, run_dir / 'bag_recovered', result.injected_at_s)
        bag = run_dir / 'bag_recovered'
    else:
        result.data_lost = 'none (bag complete)' if _complete(bag) else 'bag truncated'
    try:
        measure(result, process, robot, bag, run_dir)
    except Exception as exc:      # a drill reports what it could not measure, and goes on
        result.notes.append(f'could not read {bag}: {exc}')
    return result


def _kill_plant(launch, pid, run_dir, result) -> None:
    """Hold the launcher (so it does not stop the nodes at once), kill the plant, watch
    the orphaned nodes' CPU, then let the launcher stop everything: how long it takes."""
    os.kill(launch.pid, signal.SIGSTOP)
    try:
        os.kill(pid, signal.SIGKILL)
        others = {n: p for n, p in _pids(run_dir).items() if n != 'plant'}
        cpu = node_cpu(others, CPU_WINDOW_S)
    finally:
        os.kill(launch.pid, signal.SIGCONT)
    began = time.monotonic()
    launch.wait(timeout=120)
    busiest = max(cpu.items(), key=lambda kv: kv[1]) if cpu else ('-', float('nan'))
    result.recovered = (f'n/a: nodes idle without the plant (busiest {busiest[0]} '
                        f'{busiest[1]:.1f} % CPU over {CPU_WINDOW_S:g} s); all stopped '
                        f'{time.monotonic() - began:.1f} s after the launcher saw it')
    result.detected_after_s = None
    summary = (run_dir / 'summary.md')
    text = summary.read_text() if summary.exists() else ''
    shutdown = [line for line in text.splitlines() if line.startswith('- shutdown')]
    result.data_lost = ('bag complete' if _complete(run_dir / 'bag') else 'bag truncated') + (
        f'; {shutdown[0][2:]}' if shutdown else '')


def _complete(bag: Path) -> bool:
    from sim_bridge.bag import BagError, open_bag
    try:
        return all(not f.truncation for f in open_bag(bag, allow_truncated=True).files)
    except BagError:
        return False


def _recovered(bag: Path, destination: Path, killed_at_s: Optional[float]) -> str:
    """Recover a bag whose recorder was killed; what came back and what was lost."""
    from sim_bridge.bag import BagError, open_bag, recover_bag
    try:
        recover_bag(bag, destination, overwrite=True)
        reader = open_bag(destination)
    except BagError as exc:
        return f'recovery failed: {exc}'
    times = [m.log_time_ns for m in reader.messages()]
    last_ns, count = max(times, default=None), len(times)
    if last_ns is None or killed_at_s is None:
        return f'{count} messages recovered'
    # Log times are the recorder's receive times on the simulation clock.
    lost = killed_at_s - last_ns * 1e-9
    return f'{count} messages recovered, up to {lost:.2f} s before the kill lost'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='fault_drill', description=__doc__.split('\n')[0])
    parser.add_argument('--scenario', default='quick')
    parser.add_argument('--duration', type=float, default=40.0, help='[s] per run')
    parser.add_argument('--fault-at', type=float, default=10.0, help='[s] simulation time')
    parser.add_argument('--faults', help=f'comma-separated, of: {", ".join(FAULTS)} '
                        '(default: all)')
    parser.add_argument('--out', type=Path, default=Path('runs') / time.strftime(
        'fault_drill-%Y%m%d-%H%M%S'))
    args = parser.parse_args(argv)
    names = list(FAULTS) if not args.faults else [n.strip() for n in args.faults.split(',')]
    unknown = [n for n in names if n not in FAULTS]
    if unknown:
        print(f'fault_drill: unknown fault(s) {unknown}; known: {", ".join(FAULTS)}',
              file=sys.stderr)
        return 2
    if not 0 < args.fault_at < args.duration:
        print('fault_drill: --fault-at must lie inside the run', file=sys.stderr)
        return 2
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    args.out.mkdir(parents=True, exist_ok=True)
    clock = ClockWatch()
    results = []
    try:
        for name in names:
            clock.now = None
            result = run_fault(name, args, clock, args.out)
            results.append(result)
            print(f'[drill] {result.row()}', flush=True)
    finally:
        clock.close()
    lines = [f'# Fault drill: {args.scenario}, real time, supervision respawn, '
             f'{args.duration:g} s runs, fault at t = {args.fault_at:g} s', '',
             f'Machine: {os.cpu_count()} cores; ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}.'
             ' Times from the bags\' stamps (simulation time).', '', TABLE_HEAD]
    lines += [r.row() for r in results]
    notes = [f'- {r.fault}: {n}' for r in results for n in r.notes]
    if notes:
        lines += ['', 'Notes:'] + notes
    text = '\n'.join(lines) + '\n'
    (args.out / 'fault_drill.md').write_text(text)
    print(text, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
