"""Benchmark of the whole system (not a test): 1 to 10 robots in a wedge, every hosting
mode; lockstep real-time factor against the plant's physics alone, start-up, memory; in
real time, late periods and odom -> command latency.

    python -m sim_bridge.tools.bench_system [--robots 1,2,3,5,10] [--rough 3]
        [--compose none,robot,all] [--physics-workers 0,1] [--physics-ahead auto|none]
        [--duration 20] [--skip-realtime]
        [--realtime-robots 2,10] [--realtime-duration 60] [--out bench/system.md]

Lockstep rows: the launch of a generated wedge scenario, and just before it the plant's
physics alone on the same world (bench_physics.measure_world) and the messaging floor of
the same node graph and hosting (bench_messaging: stand-ins, no physics, no control).
Every row runs with each count of physics workers (the plant parameter physics_workers:
a share of the robots stepped in a copy of the world in another process; the wedge's
robots never come within reach of each other). All in one process, each lockstep count
of two robots or more also runs with robots stepped ahead (physics_ahead, about seven in ten
of them: split_plant.suggested_ahead). A lockstep step cannot take less than its physics
plus its messaging, so together they give the row's ceiling (not with robots stepped
ahead, whose physics runs while the chains do); the ratios to them do not depend much on
how fast the machine is. Real-time rows: the launch in real time;
once the plant has had every robot's first command, a window of --realtime-duration wall
seconds, then the bench stops the launch (Ctrl-C, as a user would) and reads the plant's
own figures of that window from its log (latency from a state to its command, late
commands, late ticks, periods missed: plant.answer_timing).
"""
from __future__ import annotations

import argparse
import datetime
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

from formation_base.interfaces import ACTUATOR_FOR_MODE
from formation_base.planar import PlanarState
from formation_kinematics.virtual_robot import virtual_position
from sim_bridge.physics.split_plant import suggested_ahead
from sim_bridge.plant import config as plant_config
from sim_bridge.plant.answer_timing import EVERY_ROBOT_ANSWERED
from sim_bridge.run.launcher import COMPOSE_MODES, repo_root
from sim_bridge.run.scenario import Scenario, load_scenario
from sim_bridge.tools import bench_messaging, bench_physics, machine

MODE = 'cm_dynamics'             # inner loop of every robot (torques: the plant's effort input)
SPEED_M_S = 2.0                  # leader's cruise speed
RANK_RHO_M = 7.0                 # follower of rank k stands rho = 7 k m behind the leader
WEDGE_PHI_RAD = math.radians(30.0)   # alternately right (+) and left (-) of the leader
LOAD_KG = 2000.0                 # constant load of every robot
ROUGH_SOURCE = 'sim2_canyon'     # rough rows use this scenario's rough ground (no canyon)
ROUGH_MARGIN_M = 10.0            # rough: last follower this far inside the heightfield
SAMPLE_PERIOD_S = 1.0            # [s wall] between memory samples
COUNT_PERIOD_S = 0.25            # [s wall] between counts of the processes (~5 ms of /proc each)
CHAINS_UP_TIMEOUT_S = 180.0      # [s wall] real time: until the plant saw every robot answer
RT_EXTRA_DURATION_S = 900.0      # real time: the plant's duration beyond the window
STOP_TIMEOUT_S = 60.0            # [s wall] for the launch to stop after Ctrl-C


# ---- scenarios ----------------------------------------------------------------------

def wedge_formation(count: int) -> Dict[str, Tuple[float, float]]:
    """Follower -> (rho [m], phi [rad]): r2 rank 1 right, r3 rank 1 left, r4 rank 2
    right, ...; rho grows with the rank so that no two robots share a place."""
    places = {}
    for index in range(2, count + 1):
        rank = index // 2
        sign = 1.0 if index % 2 == 0 else -1.0
        places[f'r{index}'] = (RANK_RHO_M * rank, sign * WEDGE_PHI_RAD)
    return places


def rough_ground(root: Path) -> dict:
    """The rough ground of ROUGH_SOURCE (one source for it), without its canyon."""
    doc = yaml.safe_load((root / 'config' / ROUGH_SOURCE / 'params.yaml').read_text())
    return dict(doc['/plant']['ros__parameters']['world']['rough'])


def leader_start(count: int, rough: Optional[dict]) -> Tuple[float, float]:
    """Flat: the origin. Rough: near the heightfield's -x edge, with the last follower
    ROUGH_MARGIN_M inside it, so that the wedge drives ~(extent - 2 rho_max) m on it."""
    if rough is None:
        return 0.0, 0.0
    rho_max = max((rho for rho, _ in wedge_formation(count).values()), default=0.0)
    cx, cy = (float(v) for v in rough['centre_xy'])
    return cx - 0.5 * float(rough['extent']) + ROUGH_MARGIN_M + rho_max, cy


def wedge_params(count: int, rough: Optional[dict] = None, physics_workers: int = 0,
                 physics_ahead: int = 0) -> dict:
    """The params file of a wedge of ``count`` robots: the leader r1 on a straight line
    along +x at SPEED_M_S, every follower starting at its place in the formation (the
    run is steady from t = 0), constant load; flat ground unless ``rough`` is given; the
    plant with ``physics_workers`` and ``physics_ahead``."""
    robots = [f'r{i}' for i in range(1, count + 1)]
    x0, y0 = leader_start(count, rough)
    world = {'terrain': 'flat'} if rough is None else {'terrain': 'rough', 'rough': rough}
    plant = {'control_period': 0.025, 'physics_workers': physics_workers,
             'physics_ahead': physics_ahead, 'world': world,
             'r1': {'initial_pose': [x0, y0, 0.0],
                    'load': {'schedule': 'constant', 'initial': LOAD_KG}}}
    doc = {'/**': {'ros__parameters': {'robots': robots, 'wheelbase': 1.9,
                                       'wheel_radius': 0.4, 'max_steering_angle': 0.6}},
           '/plant': {'ros__parameters': plant},
           '/r1/leader_planner': {'ros__parameters': {'trajectory': {
               'type': 'straight', 'start': [x0, y0], 'heading': 0.0, 'speed': SPEED_M_S}}}}
    leader = PlanarState(x0, y0, 0.0, 0.0, 0.0)
    for robot, (rho, phi) in wedge_formation(count).items():
        x, y = virtual_position(leader, rho, phi)
        plant[robot] = {'initial_pose': [round(x, 4), round(y, 4), 0.0],
                        'load': {'schedule': 'constant', 'initial': LOAD_KG}}
        doc[f'/{robot}/virtual_robot'] = {'ros__parameters': {
            'leader': 'r1', 'rho': rho, 'phi': phi, 'variant': 'paper'}}
    doc['/**/kinematic_controller'] = {'ros__parameters': {'k1': 1.0, 'k2': 0.5, 'k3': 1.0}}
    return doc


def write_wedge_scenario(directory: Path, count: int, terrain: str, duration_s: float,
                         root: Optional[Path] = None, physics_workers: int = 0,
                         physics_ahead: int = 0) -> Path:
    """scenario.yaml and params.yaml of a wedge in ``directory``; the scenario.yaml."""
    rough = rough_ground(root or repo_root()) if terrain == 'rough' else None
    directory.mkdir(parents=True, exist_ok=True)
    (directory / 'params.yaml').write_text(
        '# Generated by sim_bridge.tools.bench_system\n'
        + yaml.safe_dump(wedge_params(count, rough, physics_workers, physics_ahead),
                         sort_keys=False))
    roles = {f'r{i}': {'role': 'leader' if i == 1 else 'follower'} for i in range(1, count + 1)}
    scenario = {'scenario': {
        'description': f'Benchmark: wedge of {count} robot(s) on {terrain} ground, '
                       f'leader straight at {SPEED_M_S:g} m/s, constant load',
        'duration': float(duration_s), 'mode': MODE, 'params': 'params.yaml',
        'robots': roles}}
    path = directory / 'scenario.yaml'
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    return path


def _flatten(mapping: dict, prefix: str = '') -> dict:
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def plant_config_for(scenario: Scenario, mode: str = MODE):
    """The PlantConfig the plant node builds from this scenario's params file (its
    '/**' and '/plant' entries, the launch's actuator): physics alone times this world."""
    doc = yaml.safe_load(scenario.params_file.read_text()) or {}
    values = {}
    for key in ('/**', '/plant'):
        values.update(_flatten((doc.get(key) or {}).get('ros__parameters') or {}))
    robots = list(scenario.robots)
    known = set(plant_config.all_param_specs(robots))
    values = {k: v for k, v in values.items() if k in known}
    values['robots'] = robots
    values.update({f'{r}.actuator': ACTUATOR_FOR_MODE[mode] for r in robots})
    return plant_config.build_config(values)


def physics_alone(scenario: Scenario, steps: int) -> dict:
    """bench_physics.measure_world on the scenario's world, robots and plant settings."""
    cfg = plant_config_for(scenario)
    return bench_physics.measure_world(cfg.world, cfg.robots, steps,
                                       control_period=cfg.settings.control_period,
                                       physics_substeps=cfg.settings.physics_substeps,
                                       workers=cfg.settings.physics_workers,
                                       ahead=cfg.settings.physics_ahead)


# The stand-in hosting (bench_messaging) of each launcher hosting, in lockstep: a composed
# lockstep run passes messages by the in-process bus.
MESSAGING_HOSTING = {'none': 'node', 'robot': 'robot', 'all': 'bus'}


def messaging_floor(robots: int, compose: str, seconds: float) -> dict:
    """bench_messaging's stand-in graph of ``robots`` hosted as the launch would be, in a
    Python of its own under the scheduling policy a lockstep launch would set
    (bench_messaging.measure_apart)."""
    return bench_messaging.measure_apart(robots, seconds, MESSAGING_HOSTING[compose])


def ceiling_rtf(physics_rtf: float, messaging_rtf: float) -> float:
    """The fastest a lockstep run can step: each step's physics, then its messages
    (the plant waits for every command before it steps again): 1 / (1/a + 1/b). With
    the physics engine's rate alone (no PlantSim around it): the row's floor."""
    if not physics_rtf or not messaging_rtf or math.isnan(physics_rtf + messaging_rtf):
        return math.nan
    return 1.0 / (1.0 / physics_rtf + 1.0 / messaging_rtf)


# ---- what a launch reports ------------------------------------------------------------

_SIMULATED = re.compile(r'- simulated ([\d.]+) s in ([\d.]+) s wall')
_TIMING = re.compile(r'- timing: stepping ([\d.]+) s wall for ([\d.]+) s simulated '
                     r'\(real-time factor ([\d.]+) from t = 0\)(?:; start-up ([\d.]+) s)?'
                     r'(?:; late ticks (\d+))?')
_OUTCOME = re.compile(r'- outcome: (\w+)')


def parse_timing(text: str) -> dict:
    """From summary.md (or the same lines elsewhere): outcome, sim_s, wall_s (launch to
    end), stepping_s, rtf (stepping only), startup_s, late_ticks; what is absent is left
    out."""
    out = {}
    if m := _OUTCOME.search(text):
        out['outcome'] = m.group(1)
    if m := _SIMULATED.search(text):
        out['sim_s'], out['wall_s'] = float(m.group(1)), float(m.group(2))
    if m := _TIMING.search(text):
        out['stepping_s'], out['rtf'] = float(m.group(1)), float(m.group(3))
        out['sim_s'] = float(m.group(2))
        if m.group(4) is not None:
            out['startup_s'] = float(m.group(4))
        if m.group(5) is not None:
            out['late_ticks'] = int(m.group(5))
    return out


# ---- processes and memory -----------------------------------------------------------

def processes_with(marker: str) -> List[int]:
    """PIDs whose command line contains ``marker`` (as pgrep -f), this one excepted."""
    pids = []
    needle = marker.encode()
    for entry in os.listdir('/proc'):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            if needle in Path(f'/proc/{entry}/cmdline').read_bytes():
                pids.append(int(entry))
        except OSError:
            pass
    return pids


def with_descendants(pids: List[int]) -> List[int]:
    """``pids`` and every process below them (a plant's physics workers, whose command
    lines do not name the run)."""
    parent_of = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                stat = Path(f'/proc/{entry}/stat').read_text()
                parent_of[int(entry)] = int(stat[stat.rindex(')') + 2:].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    found, todo = set(pids), list(pids)
    while todo:
        parent = todo.pop()
        for pid, ppid in parent_of.items():
            if ppid == parent and pid not in found:
                found.add(pid)
                todo.append(pid)
    return sorted(found)


def _proc_kib(path: str, key: str) -> int:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0


def memory_mib(pids: List[int]) -> Tuple[float, float]:
    """(RSS, PSS) [MiB] summed over pids. RSS counts shared pages (the Python and ROS
    libraries) once per process; PSS shares them out."""
    rss = sum(_proc_kib(f'/proc/{p}/status', 'VmRSS:') for p in pids)
    pss = sum(_proc_kib(f'/proc/{p}/smaps_rollup', 'Pss:') for p in pids)
    return rss / 1024.0, pss / 1024.0


class MemorySampler:
    """Counts the launch's processes every COUNT_PERIOD_S in a thread and reads their
    memory every SAMPLE_PERIOD_S and whenever there are more of them than ever (so that
    a launch shorter than a memory period is counted whole); keeps, of the samples with
    the most node processes, the one with the most resident memory (near the end, before
    they are stopped: a process on its way out has already given most of its memory
    back, which made one-process rows read 73-87 MiB instead of 230-280)."""

    def __init__(self, marker: str, launcher_pid: int):
        self.marker, self.launcher_pid = marker, launcher_pid
        self.processes, self.rss_mib, self.pss_mib = 0, math.nan, math.nan
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def sample(self, memory_due: bool = True) -> bool:
        """Count the processes; read their memory if due or if they are more than ever.
        True if it read the memory."""
        pids = with_descendants(processes_with(self.marker))
        nodes = [p for p in pids if p != self.launcher_pid]
        if not nodes or len(nodes) < self.processes:
            return False
        if len(nodes) == self.processes and not memory_due:
            return False
        rss, pss = memory_mib(pids)
        if len(nodes) > self.processes or math.isnan(self.rss_mib) or rss >= self.rss_mib:
            self.processes = len(nodes)
            self.rss_mib, self.pss_mib = rss, pss
        return True

    def _run(self) -> None:
        read_at = time.monotonic()
        while not self._stop.wait(COUNT_PERIOD_S):
            if self.sample(memory_due=time.monotonic() - read_at >= SAMPLE_PERIOD_S):
                read_at = time.monotonic()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


# ---- real time: the plant's answer timing --------------------------------------------

# The plant measures its robots' answers itself (sim_bridge.plant.answer_timing): a
# listener here would make a composed process send the chains' messages through DDS.
_PLANT_LINE = re.compile(r'\[(\d+\.\d+)\] \[plant\]: (.*)')
_ANSWERS = re.compile(
    r'answers over ([\d.]+) s since every robot answered: odom->command median '
    r'([\d.]+|nan) ms, p99 ([\d.]+|nan) ms, max ([\d.]+) ms; (\d+) of (\d+) late; '
    r'(\d+) late ticks of (\d+); (\d+) periods missed; real-time factor ([\d.]+|nan)')


def answers_started_at(log_text: str) -> Optional[float]:
    """[s, wall clock] when the plant saw every robot answer (its log line), else None."""
    for stamp, text in _PLANT_LINE.findall(log_text):
        if text.startswith(EVERY_ROBOT_ANSWERED):
            return float(stamp)
    return None


def answer_figures(log_text: str) -> dict:
    """The plant's last answer-timing figures in its log ({} if it wrote none)."""
    found = [m for _stamp, text in _PLANT_LINE.findall(log_text)
             if (m := _ANSWERS.search(text))]
    if not found:
        return {}
    g = found[-1].groups()
    return {'window_s': float(g[0]), 'latency_median_ms': float(g[1]),
            'latency_p99_ms': float(g[2]), 'latency_max_ms': float(g[3]),
            'commands_late': int(g[4]), 'states': int(g[5]),
            'plant_late_ticks': int(g[6]), 'ticks': int(g[7]), 'missed_periods': int(g[8]),
            'rtf': float(g[9])}


# ---- runs -----------------------------------------------------------------------------

@dataclass
class Case:
    robots: int
    terrain: str
    compose: str
    realtime: bool
    workers: int = 0            # the plant's physics_workers
    ahead: int = 0              # the plant's physics_ahead (its own worker)

    @property
    def name(self) -> str:
        return (f"{self.robots}r-{self.terrain}-{self.compose}-{self.physics_tag}-"
                f"{'realtime' if self.realtime else 'lockstep'}")

    @property
    def physics_tag(self) -> str:
        return f'a{self.ahead}' if self.ahead else f'w{self.workers}'

    @property
    def workers_cell(self) -> str:
        """The table's physics workers: robots stepped ahead have one of their own."""
        return f'1 ({self.ahead} ahead)' if self.ahead else str(self.workers)

    def describe(self) -> str:
        physics = (f'{self.ahead} robot(s) stepped ahead in a worker' if self.ahead
                   else f'{self.workers} physics worker(s)')
        return (f"{self.robots} robot{'s' if self.robots > 1 else ''} {self.terrain}, "
                f"compose {self.compose}, {physics}"
                f"{', real time' if self.realtime else ''}")


@dataclass
class Row:
    case: Case
    exit_code: Optional[int] = None
    wall_s: float = math.nan
    processes: int = 0
    rss_mib: float = math.nan
    pss_mib: float = math.nan
    timing: dict = field(default_factory=dict)
    physics: dict = field(default_factory=dict)
    messaging: dict = field(default_factory=dict)
    chains: dict = field(default_factory=dict)
    note: str = ''


def _launch_argv(scenario_path: Path, case: Case, duration_s: float, run_dir: Path) -> list:
    argv = [sys.executable, '-m', 'sim_bridge.run.launcher', str(scenario_path),
            '--compose', case.compose, '--duration', f'{duration_s:g}', '--no-record',
            '--no-plots', '--quiet', '--run-dir', str(run_dir)]
    return argv + (['--realtime'] if case.realtime else [])


def _start(argv: list, out_path: Path, run_dir: Path) -> subprocess.Popen:
    """The launch, its output to out_path, in a run directory of its own: what a run
    before it left there (a --run-root used again) would be read as this run's."""
    shutil.rmtree(run_dir, ignore_errors=True)
    with open(out_path, 'w') as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, cwd=repo_root())


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors='replace').splitlines() if ln.strip()]
    except OSError:
        return ''
    return lines[-1][:160] if lines else ''


def run_lockstep(case: Case, scenario_path: Path, duration_s: float, run_dir: Path) -> Row:
    """One lockstep launch to its end; timing from its summary.md, memory sampled."""
    row = Row(case)
    out = run_dir.parent / f'{run_dir.name}.out'
    start = time.monotonic()
    proc = _start(_launch_argv(scenario_path, case, duration_s, run_dir), out, run_dir)
    sampler = MemorySampler(str(run_dir), proc.pid)
    try:
        row.exit_code = proc.wait()
    finally:
        sampler.stop()
        if proc.poll() is None:
            proc.kill()
    row.wall_s = time.monotonic() - start
    row.processes, row.rss_mib, row.pss_mib = sampler.processes, sampler.rss_mib, sampler.pss_mib
    try:
        row.timing = parse_timing((run_dir / 'summary.md').read_text())
    except OSError:
        pass
    if row.exit_code != 0:
        row.note = _last_line(out)
    return row


def _plant_log(run_dir: Path) -> str:
    for name in ('plant.log', 'all.log'):
        path = run_dir / 'logs' / name
        if path.is_file():
            return path.read_text(errors='replace')
    return ''


def run_realtime(case: Case, scenario: Scenario, window_s: float, run_dir: Path) -> Row:
    """One real-time launch: once the plant has seen every robot answer (start-up), a
    window of window_s wall seconds, then Ctrl-C; the figures are the plant's own."""
    row = Row(case)
    out = run_dir.parent / f'{run_dir.name}.out'
    start, start_epoch = time.monotonic(), time.time()
    proc = _start(_launch_argv(scenario.path, case, window_s + RT_EXTRA_DURATION_S, run_dir),
                  out, run_dir)
    sampler = MemorySampler(str(run_dir), proc.pid)
    answered_at = None
    try:
        while proc.poll() is None and time.monotonic() - start <= CHAINS_UP_TIMEOUT_S:
            answered_at = answers_started_at(_plant_log(run_dir))
            if answered_at is not None:
                break
            time.sleep(0.1)
        if answered_at is not None and proc.poll() is None:
            row.timing['startup_s'] = answered_at - start_epoch
            time.sleep(window_s)
            sampler.sample()
        else:
            row.note = (f'not every chain answered within {CHAINS_UP_TIMEOUT_S:g} s'
                        if proc.poll() is None else _last_line(out))
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)     # the launcher stops every node in order
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        sampler.stop()
    row.exit_code = proc.returncode
    row.wall_s = time.monotonic() - start
    row.processes, row.rss_mib, row.pss_mib = sampler.processes, sampler.rss_mib, sampler.pss_mib
    if answered_at is not None:
        row.chains = answer_figures(_plant_log(run_dir))
        if row.exit_code == 130:                # stopped by us: the expected end
            row.exit_code = 0
    return row


# ---- the report -----------------------------------------------------------------------

def _f(value, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    return f'{value:.{digits}f}'


LOCKSTEP_HEAD = ('| robots | terrain | hosting | physics workers | processes | lockstep RTF | '
                 'physics-alone RTF | system / physics | messaging-floor RTF | ceiling RTF | '
                 'system / ceiling | engine-alone RTF | floor RTF | start-up [s] | '
                 'start-up floor [s] | RSS [MiB] | PSS [MiB] | wall [s] |\n'
                 '|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|'
                 '---:|---:|')
REALTIME_HEAD = ('| robots | hosting | physics workers | processes | window [s] | RTF in window | '
                 'late ticks | missed periods | commands late | states | '
                 'odom→command median [ms] | p99 [ms] | max [ms] | start-up [s] | '
                 'RSS [MiB] | PSS [MiB] |\n'
                 '|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')


def _failed(row: Row) -> str:
    """A failed run's row, as many cells as its table's head has."""
    c = row.case
    columns = (REALTIME_HEAD if c.realtime else LOCKSTEP_HEAD).splitlines()[0].count('|') - 1
    cells = ([str(c.robots), c.terrain, c.compose, c.workers_cell] if not c.realtime
             else [str(c.robots), c.compose, c.workers_cell])
    cells.append(f'FAILED (exit {row.exit_code}): {row.note.replace("|", "/")}')
    return '| ' + ' | '.join(cells + [''] * (columns - len(cells))) + ' |'


def lockstep_line(row: Row) -> str:
    c, t, ph, msg = row.case, row.timing, row.physics, row.messaging
    if row.exit_code != 0 or 'rtf' not in t:
        return _failed(row)
    ratio = t['rtf'] / ph['rtf'] if ph.get('rtf') else math.nan
    # robots stepped ahead: their physics runs while the chains do, not before them
    ceiling = math.nan if c.ahead else ceiling_rtf(ph.get('rtf'), msg.get('rtf'))
    floor = ceiling_rtf(ph.get('raw_rtf'), msg.get('rtf'))
    return (f"| {c.robots} | {c.terrain} | {c.compose} | {c.workers_cell} | {row.processes} | "
            f"{_f(t['rtf'])} | "
            f"{_f(ph.get('rtf'))} | {_f(ratio, 3)} | {_f(msg.get('rtf'))} | {_f(ceiling)} | "
            f"{_f(t['rtf'] / ceiling, 3)} | {_f(ph.get('raw_rtf'))} | {_f(floor)} | "
            f"{_f(t.get('startup_s'), 1)} | "
            f"{_f(msg.get('startup_s'), 1)} | "
            f"{_f(row.rss_mib, 0)} | {_f(row.pss_mib, 0)} | {_f(row.wall_s, 1)} |")


def realtime_line(row: Row) -> str:
    c, ch = row.case, row.chains
    if row.exit_code != 0 or not ch:
        return _failed(row)
    return (f"| {c.robots} | {c.compose} | {c.workers_cell} | {row.processes} | "
            f"{_f(ch['window_s'], 1)} | "
            f"{_f(ch['rtf'], 3)} | {ch['plant_late_ticks']} | {ch['missed_periods']} | "
            f"{ch['commands_late']} | {ch['states']} | {_f(ch['latency_median_ms'], 2)} | "
            f"{_f(ch['latency_p99_ms'], 2)} | {_f(ch['latency_max_ms'], 1)} | "
            f"{_f(row.timing.get('startup_s'), 1)} | {_f(row.rss_mib, 0)} | "
            f"{_f(row.pss_mib, 0)} |")


HOW_TO_READ = (
    '**How to read it.** *Lockstep RTF* is simulated time over the wall time of the '
    'stepping (start-up apart): how much faster than real time the whole system runs when '
    'the plant waits for every command. *Physics-alone RTF* is the plant\'s PlantSim '
    'stepping the same world and robots with no ROS at all (with the row\'s physics '
    'workers: SplitPlantSim), timed in this bench just before the launch; *system / physics* = lockstep RTF / physics-alone RTF is the share '
    'of the physics rate the system keeps, which depends much less on the machine than '
    'either rate (1 would mean ROS costs nothing). *Messaging-floor RTF* is the same node '
    'graph, hosted the same way, with stand-ins for the plant and the controllers (no '
    'physics, no control: `scripts/bench_messaging.sh`, hostings node/robot/bus for '
    'none/robot/all), timed just after the launch: what publishing, delivering and taking '
    'the messages alone allows. *Ceiling RTF* = 1 / (1/physics + 1/messaging): a lockstep '
    'step is its physics, then its messages, so no run of that row can step faster; '
    '*system / ceiling* is how close the run came (the rest is the controllers\' and the '
    'plant node\'s own Python). *Engine-alone RTF* counts only the time PyBullet\'s '
    '`p.stepSimulation` took in those physics-alone periods (none of PlantSim\'s drive '
    'modules, rack, contact reads and wheel torques; not measured with a worker), and '
    '*floor RTF* = '
    '1 / (1/engine + 1/messaging): with the physics engine and the messages alone, as if '
    'PlantSim, the controllers and the plant node cost nothing, no run of that row could '
    'step faster. *1 (k ahead)* under physics workers: the first k robots each in a world '
    'of its own in one worker process, each stepped there as soon as its command is in '
    'while the plant\'s process computes the other robots\' commands, the rest stepped by '
    'the plant once all are in (the plant parameter physics_ahead, in lockstep with the '
    'chains delivered first); such a row\'s physics runs while its chains do, so it has no '
    'ceiling, and its physics alone is that split world\'s (with no commands to wait for). '
    '*Start-up* is from the launch until '
    'the plant\'s first state (lockstep) or until the plant had every robot\'s first '
    'command (real time); *start-up floor* is the messaging floor\'s: from starting its '
    'stand-ins (as many processes, started as a launch starts its nodes, forks of a Python '
    'that has imported rclpy, and discovering each other; all in one, building them in '
    'the bench\'s process) until every chain was connected, without the real nodes\' '
    'set-up, the plant\'s world or the launcher: what so many ROS processes cost to '
    'start on this machine. *RSS* is summed over the launch\'s processes (the nodes and the launcher), '
    'sampled near the end, so shared libraries count once per process; *PSS* shares them '
    'out and is closer to what the launch really costs. In real time, the figures are the '
    'plant\'s own (`sim_bridge.plant.answer_timing`; nothing outside the run listens to the '
    'chains, which would send a composed process\'s messages through DDS), over a window '
    'that opens when every robot has answered once and closes at Ctrl-C: *late ticks* are '
    'steps more than 1.5 periods after the previous one (the plant overran a period); '
    '*missed periods* are the whole periods of the window in which the plant made no step '
    '(delays that build up over several steps make its timer skip a period with no gap '
    'reaching 1.5 periods: a period missed shows here, and as an RTF below 1); '
    '*commands late* are states whose command was not in before the robot\'s next state '
    'went out (that step used its previous command); *states* are states sent, summed '
    'over the robots; the latency runs from the plant handing a robot its state to the '
    'plant\'s callback taking the command that answers it.')


def write_report(path: Path, rows: List[Row], header: str, done: bool, total: int) -> None:
    lockstep = [r for r in rows if not r.case.realtime]
    realtime = [r for r in rows if r.case.realtime]
    parts = [header]
    if not done:
        parts.append(f'**Partial: {len(rows)} of {total} runs done (the bench is running or '
                     'was stopped).**\n')
    parts.append('## Lockstep\n')
    parts.append('\n'.join([LOCKSTEP_HEAD] + [lockstep_line(r) for r in lockstep]) + '\n'
                 if lockstep else '(none run)\n')
    parts.append('## Real time\n')
    parts.append('\n'.join([REALTIME_HEAD] + [realtime_line(r) for r in realtime]) + '\n'
                 if realtime else '(none run)\n')
    parts.append(HOW_TO_READ + '\n')
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('\n'.join(parts))


def make_header(args, load_start, load_end, started: datetime.datetime,
                steal: Optional[float] = None) -> str:
    """The report's title and machine: ``steal`` the share of CPU time the host took over
    the bench (machine.steal_share; None until it ends)."""
    from formation_base.node_main import executor_kind
    end = (f'{load_end[0]:.2f} {load_end[1]:.2f} {load_end[2]:.2f}' if load_end
           else '(not finished)')
    stolen = (f'; {machine.steal_text(steal)} over the bench' if load_end else '')
    return (f'# System benchmark\n\n'
            f'{started:%Y-%m-%d %H:%M} UTC; {machine.describe()}; load average at the '
            f'start {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f}, at the end '
            f'{end}{stolen} (the machine may be shared: absolute rates vary with other load '
            f'and with the processor). '
            f'Executor of every node process: {executor_kind()} (FORMATION_EXECUTOR); '
            f'CPU scheduling policy: the launcher\'s defaults, batch in lockstep (the '
            f'messaging floor too), in real time as started (--sched); '
            f'RMW {os.environ.get("RMW_IMPLEMENTATION", "default")}.\n\n'
            f'Scenarios: generated wedges (leader r1 straight along +x at {SPEED_M_S:g} m/s, '
            f'follower of rank k at rho = {RANK_RHO_M:g} k m, phi = ±30° alternating, starting '
            f'at their places; constant load {LOAD_KG:g} kg; inner loop {MODE}); rough rows on '
            f'the rough ground of {ROUGH_SOURCE} (without its canyon). Options: robots '
            f'{args.robots}, rough {args.rough or "none"}, hosting {args.compose}, physics '
            f'workers {args.physics_workers}, robots stepped ahead {args.physics_ahead}, '
            f'lockstep '
            f'{args.duration:g} s simulated, physics alone {args.physics_steps} periods (best '
            f'of 2), messaging floor {args.messaging_seconds:g} s; real time '
            + ('skipped' if args.skip_realtime else
               f'{args.realtime_robots} robots, {args.realtime_duration:g} s window')
            + '.\n')


def cases(args) -> List[Case]:
    """Every run of the bench, in order: lockstep (flat, then rough), then real time."""
    composes = _names(args.compose, COMPOSE_MODES, '--compose')
    workers = _worker_counts(args.physics_workers)

    def rows(counts, terrain, realtime):
        # a world per robot at most: one robot has no share to give a worker
        out = []
        for n in _counts(counts):
            for c in composes:
                out += [Case(n, terrain, c, realtime, w) for w in workers if w < n]
                if c == 'all' and not realtime and n > 1 and args.physics_ahead == 'auto':
                    out.append(Case(n, terrain, c, realtime, ahead=suggested_ahead(n)))
        return out
    out = rows(args.robots, 'flat', False) + rows(args.rough, 'rough', False)
    if not args.skip_realtime:
        out += rows(args.realtime_robots, 'flat', True)
    return out


def _worker_counts(text: str) -> List[int]:
    counts = [int(x) for x in text.split(',') if x.strip()]
    if not counts or any(w < 0 or w > 15 for w in counts):
        raise ValueError(f'--physics-workers: counts in [0, 15], got {text!r}')
    return counts


def _counts(text: str) -> List[int]:
    counts = [int(x) for x in text.split(',') if x.strip()]
    if any(n < 1 for n in counts):
        raise ValueError(f'robot counts must be >= 1, got {text!r}')
    return counts


def _names(text: str, known, option: str) -> List[str]:
    names = [x.strip() for x in text.split(',') if x.strip()]
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise ValueError(f'{option}: unknown {bad} (known: {", ".join(known)})')
    return names


def summary_line(row: Row) -> str:
    if row.exit_code != 0:
        return f'FAILED (exit {row.exit_code}) {row.note}'
    if row.case.realtime:
        ch = row.chains
        return (f"RTF {_f(ch.get('rtf'), 3)}, latency median {_f(ch.get('latency_median_ms'))} "
                f"ms, p99 {_f(ch.get('latency_p99_ms'))} ms, {ch.get('commands_late')} late "
                f"commands, {ch.get('plant_late_ticks')} late ticks, "
                f"{ch.get('missed_periods')} periods missed, "
                f"{row.processes} processes, RSS {_f(row.rss_mib, 0)} MiB")
    t, ph, msg = row.timing, row.physics, row.messaging
    return (f"RTF {_f(t.get('rtf'))} (physics alone {_f(ph.get('rtf'))}, messaging floor "
            f"{_f(msg.get('rtf'))}{', ' + msg['error'] if 'error' in msg else ''}), start-up "
            f"{_f(t.get('startup_s'), 1)} s (floor {_f(msg.get('startup_s'), 1)} s), "
            f"{row.processes} processes, RSS "
            f"{_f(row.rss_mib, 0)} MiB, wall {row.wall_s:.1f} s")


def run_case(case: Case, index: int, args, run_root: Path) -> Row:
    duration = args.realtime_duration if case.realtime else args.duration
    scenario_path = write_wedge_scenario(run_root / 'scenarios' / f'wedge{case.robots}-'
                                         f'{case.terrain}-{case.physics_tag}', case.robots,
                                         case.terrain, duration,
                                         physics_workers=case.workers,
                                         physics_ahead=case.ahead)
    scenario = load_scenario(scenario_path, repo_root() / 'config' / 'formations.yaml')
    run_dir = run_root / f'{index:02d}-{case.name}'
    if case.realtime:
        return run_realtime(case, scenario, args.realtime_duration, run_dir)
    physics = physics_alone(scenario, args.physics_steps)
    row = run_lockstep(case, scenario_path, args.duration, run_dir)
    row.physics = physics
    if args.messaging_seconds > 0:
        row.messaging = messaging_floor(case.robots, case.compose, args.messaging_seconds)
    return row


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--robots', default='1,2,3,5,10', help='robot counts on flat ground')
    parser.add_argument('--rough', default='3', help='robot counts on rough ground ("" none)')
    parser.add_argument('--compose', default=','.join(COMPOSE_MODES),
                        help='hosting modes (launcher --compose)')
    parser.add_argument('--physics-workers', default='0,1',
                        help='the plant\'s physics_workers of every row (each count below '
                             'the row\'s robots)')
    parser.add_argument('--physics-ahead', choices=('auto', 'none'), default='auto',
                        help='auto: each lockstep count of 2 robots or more, all in one '
                             'process, also with robots stepped ahead (physics_ahead, '
                             'split_plant.suggested_ahead); none: no such rows')
    parser.add_argument('--duration', type=float, default=20.0,
                        help='lockstep: simulated seconds per run')
    parser.add_argument('--physics-steps', type=int, default=200,
                        help='control periods of physics alone timed per lockstep row')
    parser.add_argument('--messaging-seconds', type=float, default=5.0,
                        help='[s wall] the messaging floor timed per lockstep row (0: not)')
    parser.add_argument('--skip-realtime', action='store_true', help='lockstep rows only')
    parser.add_argument('--realtime-robots', default='2,10', help='robot counts in real time')
    parser.add_argument('--realtime-duration', type=float, default=60.0,
                        help='real time: wall seconds measured per run')
    parser.add_argument('--out', type=Path, default=repo_root() / 'bench' / 'system.md')
    parser.add_argument('--run-root', type=Path, help='where scenarios and runs go '
                        '(default: runs/bench-system-<time>)')
    args = parser.parse_args(argv)
    if args.duration <= 0 or args.realtime_duration <= 0 or args.physics_steps < 1:
        parser.error('--duration, --realtime-duration and --physics-steps must be > 0')
    try:
        args.cases = cases(args)
    except ValueError as exc:
        parser.error(str(exc))
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    started = datetime.datetime.now(datetime.timezone.utc)
    run_root = args.run_root or repo_root() / 'runs' / f'bench-system-{started:%Y%m%d-%H%M%S}'
    run_root.mkdir(parents=True, exist_ok=True)
    load_start = os.getloadavg()
    cpu_start = machine.cpu_times()
    rows: List[Row] = []
    total = len(args.cases)
    for index, case in enumerate(args.cases, start=1):
        print(f'[{index}/{total}] {case.describe()}: running ...', flush=True)
        row = run_case(case, index, args, run_root)
        rows.append(row)
        print(f'[{index}/{total}] {case.describe()}: {summary_line(row)}', flush=True)
        write_report(args.out, rows, make_header(args, load_start, None, started), False, total)
    header = make_header(args, load_start, os.getloadavg(), started,
                         machine.steal_share(cpu_start, machine.cpu_times()))
    write_report(args.out, rows, header, True, total)
    print(args.out.read_text())
    print(f'bench: written to {args.out}; runs in {run_root}')
    return 0 if all(r.exit_code == 0 for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
