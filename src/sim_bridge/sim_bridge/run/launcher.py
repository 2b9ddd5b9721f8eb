"""launch_formation: start a whole formation scenario, one process per node, and supervise it.

    launch_formation [SCENARIO] [--mode M] [--duration S] [--realtime] [--record DIR]
                                [--no-record] [--run-dir DIR] [--no-plots] [--quiet]
                                [--stall-timeout S] [--compose none|robot|all]
                                [--supervision fail|respawn] [--respawn-delay S]
                                [--respawn-limit N]
                                [--part all|plant|robots] [--robots R1,R2,...]
                                [--gui] [--gui-follow centroid|leader]
                                [--foxglove [PORT]] [--foxglove-address ADDR]
                                [--sched batch|normal] [--physics-ahead N|auto]
                                [--max-rtf X]

Starts the plant and, per robot, its reference node (leader_planner or virtual_robot), its
kinematic_controller and its inner_loop: one process per node (``--compose none``, the
default), one process per robot hosting its three nodes (``robot``), or the plant and
every robot's nodes in one process (``all``), each process with its own log file under the
run directory (the recorder has a process of its own, except in a lockstep ``all`` run,
where it joins the others and, as they do, gets their messages without DDS:
formation_base.in_process); waits until the simulation runs; carries out the scenario's
events through the
parameter services at their simulation time; shows progress (sim time, real-time factor);
stops everything cleanly at the end or on Ctrl-C. A node that dies is reported by name
(with the tail of its log) and, under supervision policy ``fail`` (the default in
lockstep), makes the launch exit non-zero; under ``respawn`` (the default in real time) it
is started again with the parameters in force and the run goes on (run/supervision.py).
So does a lockstep stall (a
robot's chain not answering a state for the stall limit), naming the node that did not
produce its output for that stamp. The run is recorded as a
rosbag2 MCAP bag (``<run dir>/bag`` unless ``--record DIR`` or ``--no-record``) and figures
are drawn from it; at the end it prints the final and peak formation errors per follower
and writes ``summary.md``.

``--part`` splits a run over computers that share a ROS domain: ``plant`` starts the plant
(and the recorder) and does all of the above; ``robots`` starts only the robots' chain
nodes (``--robots``: a subset of them), reports a death and ends with the plant's run.

``--gui`` opens the plant's PyBullet window (it needs an X display: without one the launch
says so and exits 2 before starting anything); ``--foxglove [PORT]`` adds one supervised
process, ``sim_bridge.foxglove.node``, serving every topic over the Foxglove WebSocket
protocol on 127.0.0.1:PORT (8765; ``--foxglove-address`` for another address). Neither
costs anything when not asked for.

``--sched`` sets the Linux CPU scheduling policy of every process of the launch: ``batch``
(the default in lockstep: a woken node does not preempt the process that woke it) or
``normal``; without it a real-time launch keeps the policy it was started with
(run/scheduling.py says why).
"""
from __future__ import annotations

import argparse
import datetime
import os
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import yaml

from formation_base.container import IN_PROCESS_FLAG, ZEROED_FLAG
from formation_base.interfaces import (ACTUATOR_FOR_MODE, CMD_VEL, INNER_LOOP_MODES, VIRTUAL_ODOM,
                                       chain_nodes, command_topic, robot_topic)
from formation_kinematics.chain import CHAIN_REFERENCES
from sim_bridge.plant.lockstep import MAX_REAL_TIME_FACTOR, check_stall_timeout
from sim_bridge.run import forked, scheduling
from sim_bridge.run.scenario import (Scenario, ScenarioError,
                                 load_scenario, resolve_scenario_path)
from sim_bridge.run.supervision import (DEFAULT_RESPAWN_DELAY_S, DEFAULT_RESPAWN_LIMIT,
                                        POLICIES, SupervisionError, SupervisionPolicy,
                                        teardown_was_cut)

STOP_GRACE = 8.0         # [s wall] after SIGINT before SIGTERM, and again before SIGKILL


PLANT_NODE = 'plant'
PLANT_COMPONENT = 'sim_bridge.plant.node:PlantNode'
RECORDER_NODE = 'recorder'
RECORDER_COMPONENT = 'sim_bridge.bag_nodes.recorder:RecorderNode'
COMPOSE_MODES = ('none', 'robot', 'all')
PARTS = ('all', 'plant', 'robots')   # --part: what this computer runs of a run
FOXGLOVE_NODE = 'foxglove_bridge'
FOXGLOVE_DEFAULT_PORT = 8765         # sim_bridge.foxglove.bridge.DEFAULT_PORT (no import:
FOXGLOVE_DEFAULT_ADDRESS = '127.0.0.1'   # a run without --foxglove loads nothing of it)
GUI_FOLLOW = ('centroid', 'leader')


@dataclass
class ProcessSpec:
    name: str                     # e.g. r2/virtual_robot, r2 (composed), plant
    argv: List[str]
    essential: bool = True        # its death before the end is a failure
    stop_last: bool = False       # the recorder: stopped after everything else
    nodes: Tuple[str, ...] = ()   # the nodes it hosts (default: the one named like it)
    robot: Optional[str] = None   # the robot whose chain it runs (None: plant, recorder)

    @property
    def hosted(self) -> Tuple[str, ...]:
        return self.nodes or (self.name,)


@dataclass
class RunOptions:
    scenario: Scenario
    mode: str
    duration: float
    realtime: bool
    run_dir: Path
    record_dir: Optional[Path]
    plots: bool = True
    quiet: bool = False
    stall_timeout: Optional[float] = None   # [s wall] None: the scenario's (or the default)
    compose: str = 'none'         # hosting: one process per node, per robot, or one for all
    supervision: SupervisionPolicy = SupervisionPolicy()   # what a death does
    part: str = 'all'             # what this computer runs: everything, the plant, robots
    part_robots: Optional[Tuple[str, ...]] = None   # --part robots: these (None: every one)
    extra_params: Tuple[Path, ...] = ()   # --params: read after the scenario's params file
    gui: bool = False             # the plant's PyBullet window
    gui_follow: str = 'centroid'  # what its camera follows
    foxglove_port: Optional[int] = None   # None: no Foxglove bridge
    foxglove_address: str = FOXGLOVE_DEFAULT_ADDRESS
    chain_reference: Optional[str] = None   # --chain-reference: every virtual robot's option
    sched: Optional[str] = None   # --sched, else None: scheduling.launch_policy decides
    physics_ahead: Optional[int] = None   # --physics-ahead: the plant's physics_ahead
    max_rtf: Optional[float] = None   # --max-rtf: the plant's max_real_time_factor

    @property
    def compose_label(self) -> str:
        return {'none': 'one process per node', 'robot': 'one process per robot',
                'all': 'all nodes in one process'}[self.compose]


def repo_root() -> Path:
    return Path(os.environ.get('REPO_ROOT', Path.cwd()))


def chain_outputs(robot: str, role: str, mode: str) -> List[Tuple[str, str]]:
    """(node, output topic) along one robot's chain, in the order a step travels: the
    reference's virtual_odom, the kinematic controller's cmd_vel, the inner loop's
    command to the plant."""
    reference, controller, inner = chain_nodes(role)
    return [(f'{robot}/{reference.name}', robot_topic(robot, VIRTUAL_ODOM)),
            (f'{robot}/{controller.name}', robot_topic(robot, CMD_VEL)),
            (f'{robot}/{inner.name}', robot_topic(robot, command_topic(mode)))]


def silent_link(outputs: List[Tuple[str, str]], last_stamp_ns: Dict[str, Optional[int]],
                stamp_ns: int) -> Optional[Tuple[str, str]]:
    """The first (node, topic) of a chain that has not published its output for stamp_ns
    (last_stamp_ns: the latest stamp seen per topic); None if every output was seen."""
    for node, topic in outputs:
        last = last_stamp_ns.get(topic)
        if last is None or last < stamp_ns:
            return node, topic
    return None


def header_stamp_ns_from_cdr(data: bytes) -> int:
    """The header stamp [ns] of a serialized message that starts with std_msgs/Header
    (Odometry, TwistStamped, JointState): read without deserializing the rest."""
    if len(data) < 12 or data[1] not in (0, 1):
        raise ValueError('not a CDR message with a header')
    endian = '<' if data[1] == 1 else '>'
    sec, nanosec = struct.unpack_from(endian + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def configured_stall_timeout(opts: 'RunOptions') -> float:
    """The plant's stall limit for this run [s wall]: --stall-timeout, else the scenario's
    params file (the plant's entry, else ``/**``), else the plant's default."""
    if opts.stall_timeout is not None:
        return opts.stall_timeout
    try:
        return check_stall_timeout(opts.scenario.plant_parameter('stall_timeout'))
    except (OSError, yaml.YAMLError, ValueError):
        # unreadable here: the plant reads the same file and refuses it, saying why
        return opts.scenario.plant_default('stall_timeout')


def _module(module: str) -> List[str]:
    return [sys.executable, '-m', module]


def robot_node_specs(robot: str, role: str, params: List[str]) -> List[ProcessSpec]:
    """The processes of one robot's chain, in its namespace, on simulation time."""
    return [ProcessSpec(f'{robot}/{node.name}', _module(node.module) + [
                '--ros-args', '-r', f'__ns:=/{robot}'] + params + ['-p', 'use_sim_time:=true'],
                robot=robot)
            for node in chain_nodes(role)]


def container_spec(name: str, hosted: List[Tuple[str, str, str]],
                   params: List[str], robot: Optional[str] = None,
                   in_process: bool = False) -> ProcessSpec:
    """One process hosting nodes (formation_base.container); hosted: (node name,
    namespace, module:Class). The chain nodes run on simulation time; the plant, which
    owns /clock, refuses it in its own entry of the launch overrides. ``in_process``:
    the hosted nodes deliver to each other without DDS (formation_base.in_process); a
    recorder among them then gets the bus's bytes, so the process zeroes its allocations
    (``--zeroed-allocations``: the same bag bytes in every run)."""
    argv = _module('formation_base.container') + ([IN_PROCESS_FLAG] if in_process else [])
    if in_process and any(node == RECORDER_NODE for node, _ns, _c in hosted):
        argv.append(ZEROED_FLAG)
    for _node, namespace, component in hosted:
        argv += ['--node', namespace, component]
    argv += ['--ros-args'] + params + ['-p', 'use_sim_time:=true']
    return ProcessSpec(name, argv, nodes=tuple(node for node, _ns, _c in hosted), robot=robot)


def containers_use_the_bus(opts: RunOptions) -> bool:
    """Whether composed processes get --in-process (formation_base.in_process): in
    lockstep always; in real time only without a bag, whose recorder has a process of its
    own there and must get every message."""
    return not opts.realtime or opts.record_dir is None


def robot_components(robot: str, role: str) -> List[Tuple[str, str, str]]:
    return [(f'{robot}/{node.name}', f'/{robot}', node.component)
            for node in chain_nodes(role)]


def overrides_path(opts: RunOptions) -> Path:
    return opts.run_dir / 'launch_overrides.yaml'


def launch_overrides(opts: RunOptions) -> dict:
    """What the launch options change, as a params file read after the scenario's.

    A node-specific entry of a params file wins over ``-p`` on the command line (which
    applies to ``/**``), so the launch's choices go into a second params file, whose
    node-specific entries win over the scenario's because it comes later.
    """
    sc = opts.scenario
    actuator = ACTUATOR_FOR_MODE[opts.mode]
    plant = {'use_sim_time': False, 'duration': float(opts.duration),
             'mode': 'realtime' if opts.realtime else 'lockstep'}
    plant.update({f'{robot}.actuator': actuator for robot in sc.robots})
    if not opts.realtime:
        # Lockstep: the plant waits for the launcher before t = 0 (listeners connected)
        # and before each event, so events land on the same step in every run.
        plant['start_paused'] = True
        plant['pause_at'] = [float(e.time) for e in sc.events]
    if opts.stall_timeout is not None:
        plant['stall_timeout'] = float(opts.stall_timeout)
    if opts.max_rtf is not None:
        plant['max_real_time_factor'] = float(opts.max_rtf)
    if opts.physics_ahead is not None:     # its own worker: no other physics workers
        plant.update({'physics_ahead': opts.physics_ahead, 'physics_workers': 0})
    if opts.gui:
        plant.update({'gui.enabled': True, 'gui.follow': opts.gui_follow,
                      'gui.leader': sc.leader})
    overrides = {'/plant': {'ros__parameters': plant}}
    if opts.record_dir is not None and opts.compose == 'all' and not opts.realtime:
        overrides['/recorder'] = {'ros__parameters': {'output': str(opts.record_dir)}}
    # One source for the control period: the plant's. The inner loop's identifier and
    # sliding law run at it, so it gets the plant's value, never a default of its own.
    period = sc.plant_parameter('control_period')
    for robot in sc.robots:
        overrides[f'/{robot}/inner_loop'] = {'ros__parameters': {
            'mode': opts.mode, 'control_period': period}}
    # Which robots are followers (a chain option applies to a follower of a follower):
    # from the scenario's roles, so it never depends on what a node has heard yet.
    for robot in sc.followers:
        overrides[f'/{robot}/virtual_robot'] = {'ros__parameters': {
            'followers': list(sc.followers)}}
        if opts.chain_reference is not None:
            overrides[f'/{robot}/virtual_robot']['ros__parameters']['chain_reference'] = \
                opts.chain_reference
    return overrides


def build_process_specs(opts: RunOptions) -> List[ProcessSpec]:
    """Every process of the run, in start order (pure: testable without starting them)."""
    sc = opts.scenario
    params = ['--params-file', str(sc.params_file)]
    for extra in opts.extra_params:
        params += ['--params-file', str(extra)]
    params += ['--params-file', str(overrides_path(opts))]
    specs: List[ProcessSpec] = []
    if opts.foxglove_port is not None:
        specs.append(ProcessSpec(FOXGLOVE_NODE, _module('sim_bridge.foxglove.node') + [
            '--ros-args', '-p', f'port:={opts.foxglove_port}',
            '-p', f'address:={opts.foxglove_address}', '-p', 'use_sim_time:=true']))
    # In a lockstep run with every node in one process, the recorder joins them: it then
    # gets their messages without DDS too (formation_base.in_process), and is the last
    # node of the process to stop. Otherwise it has a process of its own, stopped last.
    recorder_hosted = opts.compose == 'all' and not opts.realtime
    in_process = containers_use_the_bus(opts)
    if opts.record_dir is not None and not recorder_hosted:
        specs.append(ProcessSpec(RECORDER_NODE, _module('sim_bridge.bag_nodes.recorder') + [
            '--ros-args', '-p', f'output:={opts.record_dir}', '-p', 'use_sim_time:=true'],
            stop_last=True))
    if opts.compose == 'all':
        hosted = [c for robot, role in sc.robots.items() for c in robot_components(robot, role)]
        hosted.append((PLANT_NODE, '/', PLANT_COMPONENT))
        if opts.record_dir is not None and recorder_hosted:
            hosted.append((RECORDER_NODE, '/', RECORDER_COMPONENT))
        specs.append(container_spec('all', hosted, params, in_process=in_process))
        return specs
    for robot, role in sc.robots.items():
        if opts.compose == 'robot':
            specs.append(container_spec(robot, robot_components(robot, role), params,
                                        robot=robot, in_process=in_process))
        else:
            specs += robot_node_specs(robot, role, params)
    specs.append(ProcessSpec(PLANT_NODE, _module('sim_bridge.plant.node') + ['--ros-args']
                             + params))
    return specs


def part_specs(opts: RunOptions, specs: List[ProcessSpec]) -> List[ProcessSpec]:
    """The processes this computer starts of a run split with --part: ``plant`` the
    plant and the recorder, ``robots`` the chains of the robots chosen (all by default)."""
    if opts.part == 'all':
        return specs
    if opts.part == 'plant':
        return [s for s in specs if s.robot is None]
    return [s for s in specs if s.robot is not None
            and (opts.part_robots is None or s.robot in opts.part_robots)]


def split_discovery_warning(part: str, env: Dict[str, str]) -> Optional[str]:
    """Why a part of a split run would not find the others, if it would not: discovery
    confined to this computer (the default, LOCALHOST) without ROS_STATIC_PEERS, or off."""
    if part == 'all':
        return None
    scope = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST').strip().upper() or 'LOCALHOST'
    if scope == 'OFF' or (scope == 'LOCALHOST'
                          and not env.get('ROS_STATIC_PEERS', '').strip()):
        return (f'warning: --part {part} with ROS_AUTOMATIC_DISCOVERY_RANGE={scope} and no '
                'ROS_STATIC_PEERS finds nothing on other computers; set ROS_STATIC_PEERS to '
                'their addresses (or ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET)')
    return None


def parse_robot_list(text: str, scenario_robots) -> Tuple[str, ...]:
    """--robots r2,r3: names of the scenario's robots, in the scenario's order."""
    names = [n.strip().strip('/') for n in text.split(',') if n.strip()]
    unknown = [n for n in names if n not in scenario_robots]
    if not names or unknown:
        raise ScenarioError(f'--robots {text!r}: expected a comma-separated list of the '
                            f'scenario\'s robots ({", ".join(scenario_robots)})'
                            + (f'; unknown: {", ".join(unknown)}' if unknown else ''))
    return tuple(r for r in scenario_robots if r in names)


class Supervisor:
    """Starts processes with their own log files and stops all of them, always."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: Dict[str, subprocess.Popen] = {}
        self.specs: Dict[str, ProcessSpec] = {}
        self._logs = {}
        self._host: Dict[str, str] = {}      # node name -> the process hosting it
        self.stopped_by: Dict[str, str] = {}  # process -> signal that stopped it at the end
        self.cut_teardown: List[str] = []    # processes whose hung ROS teardown was cut
        self.ended_on_their_own: List[str] = []   # done, exited without being stopped
        self.stop_s = float('nan')           # [s wall] stop_all took (nan until then)
        # Start processes as forks of this one (run/forked.py): set by the launch only
        # while it has no ROS context (its first start of each process).
        self.fork = False

    def host(self, name: str) -> str:
        """The process that hosts node ``name`` (a process name stands for itself)."""
        return self._host.get(name, name)

    def runs_here(self, name: str) -> bool:
        """Whether this launcher started the process of node ``name`` (a run split with
        --part has the others on other computers)."""
        return self.host(name) in self.specs

    def log_path(self, name: str) -> Path:
        """The log of a process, or of the process hosting node ``name``."""
        return self.log_dir / (self.host(name).replace('/', '_') + '.log')

    def start(self, spec: ProcessSpec, env: Dict[str, str]) -> None:
        for node in spec.hosted:
            self._host[node] = spec.name
        log = open(self.log_path(spec.name), 'w')
        self._logs[spec.name] = log
        self.specs[spec.name] = spec
        self._env = env
        self._popen(spec.name, spec.argv)

    def _popen(self, name: str, argv: List[str]) -> None:
        # Own process group: a Ctrl-C in the terminal reaches the launcher only, which
        # then stops the nodes in order (recorder last, so it sees everything).
        if self.fork and forked.forkable(argv):
            self.procs[name] = forked.fork_module(argv, self._env, self._logs[name].fileno())
        else:
            self.procs[name] = subprocess.Popen(
                argv, stdout=self._logs[name], stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, env=self._env, start_new_session=True)
        self.write_pids()

    def restart(self, name: str, extra_params: Optional[Path] = None) -> None:
        """Start a dead process again with its arguments (and a params file read after
        its own, the parameters in force when it died); its log goes on in the same file."""
        log = self._logs[name]
        log.write(f'\n[launch] ---- restarted (the previous process exited with code '
                  f'{self.procs[name].returncode}) ----\n')
        log.flush()
        # Without the in-process bus: a listener of another process (the recorder) may
        # not have matched the new process's publishers when its run begins.
        argv = [a for a in self.specs[name].argv if a != IN_PROCESS_FLAG]
        if extra_params is not None:
            argv += ['--params-file', str(extra_params)]   # argv ends in its --ros-args
        self._popen(name, argv)

    def pids(self) -> Dict[str, int]:
        return {n: p.pid for n, p in self.procs.items() if p.poll() is None}

    def write_pids(self) -> None:
        """<log dir>/../pids.yaml: process name -> pid of the live processes (for tools
        such as the fault drill, which send them signals)."""
        path = self.log_dir.parent / 'pids.yaml'
        partial = path.with_suffix('.yaml.partial')
        partial.write_text(yaml.safe_dump(self.pids(), sort_keys=False))
        partial.replace(path)          # atomic: a reader never sees half a file

    def exited(self) -> Dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def tail(self, name: str, lines: int = 12) -> str:
        """The last lines of the log of a process (or of the one hosting node name)."""
        try:
            text = self.log_path(name).read_text(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join('    ' + line for line in text[-lines:])

    def stop(self, names: List[str]) -> Dict[str, int]:
        """SIGINT, then SIGTERM, then SIGKILL, each after a grace period; exit codes.

        Each signal is followed by SIGCONT, so that a stopped (SIGSTOP) node handles it.
        ``stopped_by`` records which signal ended each process that was still running."""
        live = [n for n in names if self.procs[n].poll() is None]
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            for n in live:
                self.stopped_by[n] = sig.name
            for n in live:
                try:
                    os.killpg(self.procs[n].pid, sig)
                    if sig != signal.SIGKILL:
                        os.killpg(self.procs[n].pid, signal.SIGCONT)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + STOP_GRACE
            while time.monotonic() < deadline and any(self.procs[n].poll() is None
                                                      for n in live):
                time.sleep(0.05)
            live = [n for n in live if self.procs[n].poll() is None]
            if not live:
                break
        return {n: self.procs[n].returncode for n in names}

    def escalated(self) -> Dict[str, str]:
        """Processes that did not stop on SIGINT: name -> the signal that stopped them."""
        return {n: s for n, s in self.stopped_by.items() if s != 'SIGINT'}

    def stop_all(self) -> Dict[str, int]:
        """Stop everything (the recorder last); ``stop_s`` is how long it took [s wall].
        A process whose ROS teardown hung and was cut short after its work was done
        (formation_base.node_main) is listed in ``cut_teardown``, its code counted as 0."""
        began = time.monotonic()
        first = [n for n, s in self.specs.items() if not s.stop_last]
        codes = self.stop(first)
        codes.update(self.stop([n for n, s in self.specs.items() if s.stop_last]))
        self.stop_s = time.monotonic() - began
        for log in self._logs.values():
            log.close()
        self.cut_teardown = sorted(
            n for n, c in codes.items() if c == 1
            and (n in self.stopped_by or n in self.ended_on_their_own)
            and teardown_was_cut(self.log_path(n).read_text(errors='replace')))
        codes.update({n: 0 for n in self.cut_teardown})
        return codes


def parse_args(argv: Optional[List[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='launch_formation', description=__doc__.split('\n')[0])
    parser.add_argument('scenario', nargs='?', default='sim1_circle',
                        help='scenario name in config/, directory, or scenario.yaml '
                        '(default: sim1_circle)')
    parser.add_argument('--mode', choices=INNER_LOOP_MODES, help='inner-loop mode for every '
                        'robot (default: the scenario\'s)')
    parser.add_argument('--duration', type=float, help='simulation time to run [s] '
                        '(default: the scenario\'s)')
    parser.add_argument('--realtime', action='store_true', help='plant steps on the wall '
                        'clock instead of lockstep')
    parser.add_argument('--record', type=Path, metavar='DIR', help='record the bag into DIR '
                        '(must not exist yet; default: <run dir>/bag)')
    parser.add_argument('--no-record', action='store_true', help='do not record a bag')
    parser.add_argument('--run-dir', type=Path, help='where logs and the summary go '
                        '(default: runs/<scenario>-<mode>-<time>)')
    parser.add_argument('--no-plots', action='store_true', help='skip figures from the bag')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    parser.add_argument('--stall-timeout', type=float, metavar='S',
                        help='lockstep: end the run with an error when a robot\'s chain does '
                        'not answer a state for S s of wall time (the plant\'s stall_timeout; '
                        'default: the scenario\'s, else 30)')
    parser.add_argument('--supervision', choices=POLICIES,
                        help='what the death of a node does: fail (end the run with an '
                        'error; the default in lockstep) or respawn (start it again with the '
                        'parameters in force and go on; the default in real time); default: '
                        'the scenario\'s supervision field, else by mode')
    parser.add_argument('--respawn-delay', type=float, metavar='S',
                        help=f'respawn: wait S s of wall time before the restart '
                        f'(default {DEFAULT_RESPAWN_DELAY_S:g})')
    parser.add_argument('--respawn-limit', type=int, metavar='N',
                        help=f'respawn: at most N restarts per process, then the run fails '
                        f'(default {DEFAULT_RESPAWN_LIMIT})')
    parser.add_argument('--compose', choices=COMPOSE_MODES, default='none',
                        help='host the nodes one per process (none, the default), one '
                        'process per robot (robot), or all with the plant in one process '
                        '(all); the nodes, topics and results are the same')
    parser.add_argument('--part', choices=PARTS, default='all',
                        help='split the run over computers in one ROS domain: the plant '
                        '(with the recorder, events, summary) or the robots\' chain nodes; '
                        'give both parts the same scenario and options (default: all)')
    parser.add_argument('--gui', action='store_true',
                        help='open the plant\'s PyBullet 3-D window (needs an X display); '
                        'it only draws: the results are those of a headless run')
    parser.add_argument('--gui-follow', choices=GUI_FOLLOW, default='centroid',
                        help='with --gui: the camera follows the formation\'s centroid '
                        '(default) or the leader; keys c and l switch in the window')
    parser.add_argument('--foxglove', nargs='?', type=int, const=FOXGLOVE_DEFAULT_PORT,
                        metavar='PORT', help='serve every topic live over the Foxglove '
                        f'WebSocket protocol on PORT (default {FOXGLOVE_DEFAULT_PORT}), '
                        f'bound to {FOXGLOVE_DEFAULT_ADDRESS} unless --foxglove-address')
    parser.add_argument('--foxglove-address', metavar='ADDR',
                        help='with --foxglove: the address to bind (e.g. 0.0.0.0 for every '
                        'interface: reachable from other computers; default '
                        f'{FOXGLOVE_DEFAULT_ADDRESS}, this computer only)')
    parser.add_argument('--robots', metavar='R1,R2',
                        help='with --part robots: start only these robots\' chains (the '
                        'others run on other computers; default: every robot)')
    parser.add_argument('--params', type=Path, action='append', default=[], metavar='FILE',
                        help='a ROS 2 params file read after the scenario\'s (repeatable, '
                        'later files win): e.g. the plant\'s noise.* for a seeded run; the '
                        'launch options (--mode, --duration, ...) still win over it')
    parser.add_argument('--chain-reference', choices=CHAIN_REFERENCES,
                        help='what a follower of a follower builds its reference from '
                        '(the virtual robots\' chain_reference; default: the params file\'s, '
                        'else path)')
    parser.add_argument('--sched', choices=scheduling.POLICIES,
                        help='Linux CPU scheduling policy of every process of the launch: '
                        'batch (the default in lockstep: a woken node does not preempt the '
                        'process that woke it; the results are the same) or normal (the '
                        'usual one); default in real time: as the launch was started')
    parser.add_argument('--physics-ahead', metavar='N|auto',
                        help='the plant\'s physics_ahead: the first N robots each in a '
                        'physics world of its own in a worker, each stepped as soon as its '
                        'command is in (lockstep; fastest all in one process); auto: about '
                        'seven in ten; robots of different worlds cannot touch (default: the '
                        'scenario\'s, usually none)')
    parser.add_argument('--max-rtf', type=float, metavar='X',
                        help='lockstep: step at most X times faster than real time (1: '
                        'real time, e.g. to watch a run live; the results are the same at '
                        'any pace); default: as fast as the nodes answer')
    return parser.parse_args(argv)


def parse_physics_ahead(text: str, robots: int) -> int:
    """--physics-ahead: a robot count in [1, robots], or 'auto' (split_plant.suggested_ahead)."""
    if text == 'auto':
        if robots < 2:
            raise ScenarioError('--physics-ahead auto needs 2 robots or more (one robot '
                                'has nothing to compute while its world steps)')
        from sim_bridge.physics.split_plant import suggested_ahead  # PyBullet: only then
        return suggested_ahead(robots)
    try:
        count = int(text)
    except ValueError:
        count = 0
    if not 1 <= count <= robots:
        raise ScenarioError(f'--physics-ahead {text}: a number of robots from 1 to the '
                            f'scenario\'s {robots}, or auto')
    return count


def check_params_file(path: Path) -> Path:
    """A --params file: readable YAML mapping node names to {ros__parameters: {...}}."""
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ScenarioError(f'--params {path}: cannot read it ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f'--params {path}: not valid YAML: {exc}') from None
    if not isinstance(data, dict) or not all(
            isinstance(v, dict) and isinstance(v.get('ros__parameters'), dict)
            for v in data.values()):
        raise ScenarioError(f'--params {path}: must map node names to '
                            '{ros__parameters: {...}}, as a ROS 2 params file does')
    return path.resolve()


def make_options(args: argparse.Namespace) -> RunOptions:
    root = repo_root()
    path = resolve_scenario_path(args.scenario, root / 'config')
    scenario = load_scenario(path, formations_file=root / 'config' / 'formations.yaml')
    mode = args.mode or scenario.mode
    duration = args.duration if args.duration is not None else scenario.duration
    if not duration > 0:
        raise ScenarioError(f'--duration must be > 0, got {duration}')
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    run_dir = args.run_dir or root / 'runs' / f'{scenario.name}-{mode}-{stamp}'
    record = None if args.no_record else (args.record or run_dir / 'bag')
    stall_timeout = None
    if args.stall_timeout is not None:
        try:
            stall_timeout = check_stall_timeout(args.stall_timeout)
        except ValueError as exc:
            raise ScenarioError(f'--stall-timeout: {exc}') from None
        if stall_timeout < 0.1:
            raise ScenarioError(f'--stall-timeout must be >= 0.1 s, got {stall_timeout}')
    if args.robots is not None and args.part != 'robots':
        raise ScenarioError('--robots goes with --part robots (the plant part waits for '
                            'every robot of the scenario)')
    if args.part != 'all' and args.compose == 'all':
        raise ScenarioError(f'--part {args.part} needs the plant and the robots in '
                            'separate processes: --compose none or robot, not all')
    part_robots = (parse_robot_list(args.robots, list(scenario.robots))
                   if args.robots is not None else None)
    if args.part == 'robots':
        record = None            # the plant's part records the run
    if args.gui and args.part == 'robots':
        raise ScenarioError('--gui opens the plant\'s window: give it to the plant\'s part')
    if args.gui_follow != 'centroid' and not args.gui:
        raise ScenarioError('--gui-follow goes with --gui')
    if args.foxglove_address is not None and args.foxglove is None:
        raise ScenarioError('--foxglove-address goes with --foxglove [PORT]')
    address = args.foxglove_address or FOXGLOVE_DEFAULT_ADDRESS
    if args.foxglove is not None:
        from sim_bridge.foxglove.bridge import address_problem
        if not 0 <= args.foxglove <= 65535:
            raise ScenarioError(f'--foxglove {args.foxglove}: a TCP port is 0..65535 '
                                '(0: any free port, named in the bridge\'s log)')
        problem = address_problem(address)
        if problem:
            raise ScenarioError(f'--foxglove-address: {problem}')
        if args.part == 'robots':
            raise ScenarioError('--foxglove goes with the plant\'s part of a split run')
    if record is not None and record.exists():
        raise ScenarioError(f'--record {record}: already exists; choose a new directory '
                            '(nothing was overwritten)')
    return RunOptions(scenario=scenario, mode=mode, duration=duration,
                      realtime=args.realtime, run_dir=run_dir, record_dir=record,
                      plots=not args.no_plots, quiet=args.quiet, stall_timeout=stall_timeout,
                      compose=args.compose, supervision=supervision_policy(args, scenario),
                      part=args.part, part_robots=part_robots, gui=args.gui,
                      gui_follow=args.gui_follow, foxglove_port=args.foxglove,
                      foxglove_address=address,
                      extra_params=tuple(check_params_file(p) for p in args.params),
                      chain_reference=args.chain_reference,
                      sched=args.sched,
                      physics_ahead=(None if args.physics_ahead is None else
                                     parse_physics_ahead(args.physics_ahead,
                                                         len(scenario.robots))),
                      max_rtf=check_max_rtf(args.max_rtf, args.realtime))


def check_max_rtf(value: Optional[float], realtime: bool) -> Optional[float]:
    """--max-rtf: a pace for lockstep, above 0 and at most the plant's
    MAX_REAL_TIME_FACTOR."""
    if value is None:
        return None
    if realtime:
        raise ScenarioError('--max-rtf paces lockstep; a --realtime run runs at real time')
    if not (0.0 < value <= MAX_REAL_TIME_FACTOR):
        raise ScenarioError(f'--max-rtf {value:g}: a factor above 0 and at most '
                            f'{MAX_REAL_TIME_FACTOR:g}')
    return value


def supervision_policy(args: argparse.Namespace, scenario: Scenario) -> SupervisionPolicy:
    """The run's policy: the options, else the scenario's field, else by mode (fail in
    lockstep, respawn in real time)."""
    base = scenario.supervision or SupervisionPolicy('respawn' if args.realtime else 'fail')
    policy = args.supervision or base.policy
    delay = base.delay_s if args.respawn_delay is None else args.respawn_delay
    limit = base.limit if args.respawn_limit is None else args.respawn_limit
    try:
        return SupervisionPolicy(policy, delay, limit)
    except SupervisionError as exc:
        raise ScenarioError(f'--supervision: {exc}') from None


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    try:
        opts = make_options(args)
    except ScenarioError as exc:
        print(f'launch_formation: {exc}', file=sys.stderr)
        return 2
    try:
        forked.spawn_mode()                     # FORMATION_SPAWN, checked before anything
    except ValueError as exc:
        print(f'launch_formation: {exc}', file=sys.stderr)
        return 2
    if opts.gui:
        # Before anything starts: a plant that cannot open its window would fail later,
        # after the robots' nodes are up.
        from sim_bridge.physics.gui_view import display_problem
        problem = display_problem(os.environ)
        if problem:
            print(f'launch_formation: {problem}', file=sys.stderr)
            return 2
    specs = part_specs(opts, build_process_specs(opts))
    policy = scheduling.launch_policy(opts.sched, opts.realtime)
    problem = policy and scheduling.apply_policy(policy)   # before anything starts: all inherit it
    if problem:
        print(f'launch_formation: {problem}', file=sys.stderr)
    opts.run_dir.mkdir(parents=True, exist_ok=True)
    overrides_path(opts).write_text(yaml.safe_dump(launch_overrides(opts), sort_keys=False))
    warning = split_discovery_warning(opts.part, dict(os.environ))
    if warning:
        print(f'launch_formation: {warning}', file=sys.stderr)
    if opts.part == 'robots':
        from sim_bridge.run.robots_part import run_robots_part
        return run_robots_part(opts, specs, Supervisor)
    from sim_bridge.run.monitor import run_supervised
    return run_supervised(opts, specs, Supervisor)


if __name__ == '__main__':
    sys.exit(main())
