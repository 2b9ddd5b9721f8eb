"""The launcher's ROS side: watches the clock and the formation errors, runs the events.

Kept apart from launcher.py so that building a run (which processes, which arguments) stays
pure and testable without ROS.
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Tuple

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from rclpy.parameter import parameter_value_to_python
from rcl_interfaces.msg import ParameterEvent
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from formation_kinematics.formation_cli import FormationClient
from formation_kinematics.metrics import string_stability, string_stability_table
from formation_kinematics.metrics import summarize_formation_errors, to_markdown_table
from formation_base.in_process import FormationNode
from formation_base.interfaces import DIAGNOSTICS, chain_links, required_readers
from formation_base.node_main import make_executor
from formation_base.qos import DIAGNOSTICS_QOS, OUTPUT_DEPTH
from formation_base.stamps import stamp_to_ns
from sim_bridge.plant import lockstep
from sim_bridge.run import forked, scheduling
from sim_bridge.run.launcher import (PLANT_NODE, chain_outputs, configured_stall_timeout,
                                     containers_use_the_bus, header_stamp_ns_from_cdr,
                                     silent_link)
from sim_bridge.run.supervision import (CARRY_ON, END_RUN, ParameterMemory, RespawnBook,
                                        teardown_was_cut)

PROGRESS_PERIOD = 5.0  # [s wall]
# [s wall] until the plant is up (lockstep: it has said it holds t = 0; real time: the
# clock advances). Past that point, in lockstep, every wait is bounded by the stall limit.
STARTUP_TIMEOUT = 90.0
# [s wall] from the plant's run report (it has reached its duration) until its process
# must have exited: its own exit path is bounded by about 9 s (report delivery 5 s, ROS
# teardown 3 s: plant.node, formation_base.node_main). Past it the run is complete but
# the plant hung on the way out: the launcher stops it and says so.
PLANT_EXIT_LIMIT = 15.0
# Deep enough to hold every formation_error of a few seconds of simulation while the
# launcher is busy (an event's service call blocks the loop): the summary misses nothing.
# Transient-local like the kinematic controllers' publishers: what they sent before the
# match is delivered too.
ERROR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
DISCOVERY_GRACE = 0.1    # [s wall] (see wait_for_listeners; docs/design.md, Start-up)
CHAIN_READ_S = 3.0       # [s wall] at a stall: for the chain outputs' histories to arrive
CHAIN_TYPES = {'virtual_odom': Odometry, 'cmd_vel': TwistStamped, 'cmd_effort': JointState,
               'cmd_drive': TwistStamped}
# As rclpy's parameter event publisher (qos_profile_parameter_events: depth 1000).
PARAMETER_EVENTS_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def wait_for_listeners(monitor, opts, scenario, limit_s, supervisor=None) -> List[str]:
    """Before t = 0 is published: every link of every robot's chain has its publisher and
    a node listening, the monitor hears every formation_error publisher, and the recorder
    (if any) subscribes to every published topic, so no one misses the first step.

    Waits up to limit_s [s wall] (the stall limit), or until a process exits; returns what
    is still missing (empty: all connected)."""
    deadline = time.monotonic() + limit_s
    missing = ['?']
    observers = {'recorder', monitor.get_name()}
    # Every node of a chain must read what the node graph says it reads: one reader of a
    # topic does not mean that all of them will get its first message.
    needed = {robot: required_readers(robot, role, opts.mode,
                                      leader=scenario.initial_leader(robot))
              for robot, role in scenario.robots.items()}
    while time.monotonic() < deadline:
        spin_pending(monitor, 0.05)
        if supervisor is not None and supervisor.exited():
            return ['(a process exited)']
        missing = [f'/{r}/formation_error' for r in scenario.robots
                   if monitor.count_publishers(f'/{r}/formation_error') == 0]
        for robot in scenario.robots:
            for topic in chain_links(robot, opts.mode):
                readers = {i.node_name for i in monitor.get_subscriptions_info_by_topic(topic)}
                if monitor.count_publishers(topic) == 0 or not readers - observers:
                    missing.append(f'link {topic}')
            for topic, nodes in needed[robot].items():
                readers = {f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                           for i in monitor.get_subscriptions_info_by_topic(topic)}
                missing += [f'{node} on {topic}' for node in sorted(nodes - readers)]
        if opts.record_dir is not None:
            for topic, _types in monitor.get_topic_names_and_types():
                if not monitor.get_publishers_info_by_topic(topic):
                    continue
                readers = {i.node_name for i in monitor.get_subscriptions_info_by_topic(topic)}
                if 'recorder' not in readers:
                    missing.append(f'recorder on {topic}')
        if not missing:
            # Seeing a publisher's endpoint does not prove it has matched our reader yet:
            # give discovery a moment to finish on the other side too. Short: nothing is
            # lost if it is not enough. The monitor's and the recorder's readers are
            # transient-local (they get the history), the plant publishes t = 0 only
            # once its publishers matched every reader, and under policy wait it repeats
            # a state whose answer went missing, which the chain answers again.
            end = time.monotonic() + DISCOVERY_GRACE
            while time.monotonic() < end:
                spin_pending(monitor, 0.05)
            return []
    return missing


def spin_pending(node, timeout: float) -> None:
    """Wait up to ``timeout`` [s] for work, then run every callback that is ready.

    With the node's own executor (added once): rclpy.spin_once(node) would add and
    remove the node from the global executor at every call, milliseconds per step."""
    node.executor.spin_once(timeout_sec=timeout)
    for _ in range(10_000):
        before = node.callbacks_run
        node.executor.spin_once(timeout_sec=0.0)
        if node.callbacks_run == before:
            return


class LaunchMonitor(FormationNode):
    """Collects every robot's formation_error (for the summary) and the simulation time.

    The simulation time is the newest stamp of the formation errors (each state's
    errors carry its stamp), not /clock: a subscriber from outside would make every node
    of a composed process take /clock through DDS at every step
    (formation_base.in_process). A FormationNode (the launcher enables no bus) for the
    codec that reads the formation errors (formation_base.cdr)."""

    def __init__(self, robots: List[str]):
        super().__init__('launch_monitor')
        self.sim_time = None            # [s] the newest formation error's stamp
        # What the nodes changed at run time (a restarted node gets it back) and what the
        # run reports on /diagnostics (deaths, restarts; the plant: its watchdog).
        self.parameters = ParameterMemory()
        self.create_subscription(ParameterEvent, '/parameter_events', self._on_parameters,
                                 PARAMETER_EVENTS_QOS)
        self.diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self.plant_events: List[Tuple[float, str, str]] = []   # (t [s], level name, message)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 DIAGNOSTICS_QOS)
        self.paused_at = None           # [s] state the plant holds back, -1 = running
        self.run_report = None          # lockstep.RunReport from /plant/run_report
        self.callbacks_run = 0
        self.create_subscription(Float64, '/plant/paused_at', self._on_paused, LATCHED_QOS)
        self.create_subscription(DiagnosticArray, '/plant/run_report', self._on_report,
                                 LATCHED_QOS)
        # The latest stamp on each link of a chain, read only when a run stalls
        # (read_chain_stamps): which node did not answer a state.
        self.chain_stamp_ns: Dict[str, int] = {}
        self._resume = self.create_client(Trigger, '/plant/resume')
        self.errors: Dict[str, list] = {r: [] for r in robots}
        self.stale_errors: Dict[str, int] = {}      # robot -> out-of-order errors dropped
        for robot in robots:
            self.create_subscription(Vector3Stamped, f'/{robot}/formation_error',
                                     lambda m, r=robot: self._on_error(r, m), ERROR_QOS)

    def _on_parameters(self, msg: ParameterEvent) -> None:
        self.callbacks_run += 1
        self.parameters.note(msg.node, [(p.name, parameter_value_to_python(p.value))
                                        for p in msg.changed_parameters])

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.callbacks_run += 1
        t = stamp_to_ns(msg.header.stamp) * 1e-9
        for status in msg.status:
            if status.name.startswith('plant'):
                self.plant_events.append((t, status.name, status.message))

    def report(self, level: bytes, process: str, message: str, values: Dict[str, object]) -> None:
        """One status on /diagnostics (and so in the bag): a death, a restart."""
        msg = DiagnosticArray()
        ns = int(round((self.sim_time or 0.0) * 1e9))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.status = [DiagnosticStatus(level=level, name=f'launch: {process}',
                                       message=message,
                                       values=[KeyValue(key=k, value=str(v))
                                               for k, v in values.items()])]
        self.diagnostics.publish(msg)

    def _on_paused(self, msg: Float64) -> None:
        self.callbacks_run += 1
        self.paused_at = msg.data

    def _on_report(self, msg: DiagnosticArray) -> None:
        self.callbacks_run += 1
        if msg.status:
            self.run_report = lockstep.RunReport.from_key_values(
                [(kv.key, kv.value) for kv in msg.status[0].values])

    def _on_chain(self, topic: str, data: bytes) -> None:
        self.callbacks_run += 1
        try:
            stamp = header_stamp_ns_from_cdr(data)
        except ValueError:
            return
        self.chain_stamp_ns[topic] = max(stamp, self.chain_stamp_ns.get(topic, -1))

    def read_chain_stamps(self, topics: List[str], limit_s: float = CHAIN_READ_S) -> None:
        """The latest stamp each chain output has published (into chain_stamp_ns).

        Read at a stall only, not during the run (a subscription to every link would
        cost the launcher a wake-up per message per step): the outputs are published
        transient-local with a deep history, so a late reader gets their last messages.
        A node that cannot answer (stopped, dead) delivers nothing: it has not answered.
        Raw: only the header stamp is read."""
        qos = QoSProfile(depth=OUTPUT_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        subs = [self.create_subscription(CHAIN_TYPES[t.rsplit('/', 1)[-1]], t,
                                         lambda data, t=t: self._on_chain(t, data), qos,
                                         raw=True) for t in topics]
        _spin_while(self, lambda: any(t not in self.chain_stamp_ns for t in topics),
                    limit_s)
        for sub in subs:
            self.destroy_subscription(sub)

    def resume_plant(self, timeout: float = 10.0) -> bool:
        if not self._resume.wait_for_service(timeout_sec=timeout):
            return False
        future = self._resume.call_async(Trigger.Request())
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        return future.done() and future.result().success

    def _on_error(self, robot: str, msg: Vector3Stamped) -> None:
        self.callbacks_run += 1
        t = stamp_to_ns(msg.header.stamp) * 1e-9
        series = self.errors[robot]
        if series and t <= series[-1][0]:
            # the same answer sent again for a repeated state (LastAnswer), or, in real
            # time, a late one overtaken by a newer: the series stays strictly increasing
            self.stale_errors[robot] = self.stale_errors.get(robot, 0) + (t < series[-1][0])
            return
        series.append((t, msg.vector.x, msg.vector.y, msg.vector.z))
        if t > (self.sim_time or 0.0):
            self.sim_time = t


def _say(text: str) -> None:
    print(f'[launch] {text}', flush=True)


def _spin_while(monitor, condition, limit_s: float) -> bool:
    """Spin until condition() is false or limit_s [s wall] passed; True if it became false."""
    end = time.monotonic() + limit_s
    while condition():
        if time.monotonic() >= end:
            return False
        spin_pending(monitor, 0.05)
    return True


def describe_stall(opts, monitor, supervisor, report) -> Tuple[List[str], List[str]]:
    """Error lines for a lockstep stall: per robot that did not answer, the node of its
    chain that has not produced its output for the stalled stamp, with its log tail;
    (lines, those nodes)."""
    stall = report.stall
    t = lockstep.format_stamp(stall.stamp_ns)
    lines, names = [], []
    monitor.read_chain_stamps([topic for robot in stall.robots for _node, topic in
                               chain_outputs(robot, opts.scenario.robots[robot], opts.mode)])
    for robot in stall.robots:
        outputs = chain_outputs(robot, opts.scenario.robots[robot], opts.mode)
        silent = silent_link(outputs, monitor.chain_stamp_ns, stall.stamp_ns)
        if silent is None:
            node, where = outputs[-1][0], (
                f'every node of its chain published its output for t = {t} s, '
                f'but the plant did not receive {outputs[-1][1]}')
        else:
            node, topic = silent
            index = [n for n, _ in outputs].index(node)
            before = (f' (its input {outputs[index - 1][1]} for that stamp was seen)'
                      if index > 0 else '')
            where = f'{node} has not published {topic} for t = {t} s{before}'
            if topic not in monitor.chain_stamp_ns and _in_process_delivery(opts):
                where += (' (or it did: the nodes of a composed lockstep process deliver '
                          'to each other directly, and what went that way cannot be read '
                          'from outside; see the log)')
        names.append(node)
        lines.append(f'ERROR: lockstep stalled at t = {t} s: no command from {robot} for '
                     f'{stall.waited_s:.1f} s of wall time (stall limit '
                     f'{configured_stall_timeout(opts):g} s); {where}; '
                     f'{node_log_text(supervisor, node)}')
    return lines, names


def _in_process_delivery(opts) -> bool:
    """Whether the run's containers deliver between their nodes without DDS."""
    return (opts.compose != 'none' and containers_use_the_bus(opts)
            and os.environ.get('FORMATION_IN_PROCESS', 'on').strip().lower() != 'off')


def node_environment(run_dir: Path) -> Dict[str, str]:
    """The nodes' environment: ROS logs in the run directory; discovery on this computer
    unless the user chose a range (ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS: a run
    split over computers with --part needs one)."""
    env = dict(os.environ)
    env['ROS_LOG_DIR'] = str(run_dir / 'ros_logs')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def node_log_text(supervisor, node: str) -> str:
    """Where to read about a node: the tail of its log, or, when another computer runs
    it (a run split with --part), that its log is there."""
    if not supervisor.runs_here(node):
        return f'{node} runs on another computer (--part robots): see its log there'
    return f'last lines of {supervisor.log_path(node)}:\n{supervisor.tail(node)}'


class SupervisedRun:
    """One launch from start to summary: the processes, the monitor, the scenario's events.

    The steps of run_supervised: prepare (signals, supervisor), start (the processes,
    forks of this one where run/forked.py can), connect (ROS), supervise (progress, events,
    the plant's pauses, deaths and stalls), stop (always), finish (summary, figures, exit
    code). The outcome is 'interrupted' until the run completes or fails.
    """

    def __init__(self, opts, supervisor_cls):
        """The environment of the nodes and the announcement of the run; nothing started."""
        self.opts = opts
        self.sc = opts.scenario
        self.run_dir: Path = opts.run_dir
        (self.run_dir / 'logs').mkdir(parents=True, exist_ok=True)
        self.env = env = node_environment(self.run_dir)
        self.stall_s = configured_stall_timeout(opts)
        self.supervisor_cls = supervisor_cls
        self.pending = list(self.sc.events)
        self.failures: List[str] = []
        self.outcome = 'interrupted'
        self.event_log: List[str] = []
        self.handled_pause = None
        self.started = False              # lockstep: t = 0 released to connected listeners
        self.first_time_wall = None
        self.first_time_sim = None
        self.plant_end_wall = None        # [s wall] since launch, when the plant ended
        self.stop_requested = []
        self.report_seen_wall = None      # [s monotonic] the plant's end-of-run report came
        self.hung_at_exit = None          # the plant's process, if it did not exit after it
        self.degraded: List[str] = []     # deaths the run went on without (the recorder)
        sc, stall_s = self.sc, self.stall_s
        _say(f"scenario {sc.name}: {sc.description.splitlines()[0] if sc.description else ''}")
        _say(f"mode {opts.mode}, {opts.duration:g} s of sim time, "
             f"{'real time' if opts.realtime else f'lockstep (stall limit {stall_s:g} s)'}, "
             f"ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID', '0')}, run dir {self.run_dir}")
        _say(f'supervision: {opts.supervision.describe()}')

    def prepare(self) -> None:
        """Catch Ctrl-C / SIGTERM (a stop request: everything is stopped in order), make
        the supervisor; the launch's wall clock starts."""
        self.previous_handlers = {
            s: signal.signal(s, lambda signum, _f: self.stop_requested.append(signum))
            for s in (signal.SIGINT, signal.SIGTERM)}
        self.supervisor = self.supervisor_cls(self.run_dir / 'logs')
        self.monitor = self.executor = None
        self.wall_start = time.monotonic()

    def connect(self) -> None:
        """Join ROS with the monitor and the event client (after start: the processes
        are forks of this one, and a process must not fork once it has joined)."""
        opts = self.opts
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.monitor = LaunchMonitor(list(self.sc.robots))
        self.executor = make_executor()          # monitor.executor (a weak reference)
        self.executor.add_node(self.monitor)
        # Lockstep: the plant holds the step until the event is applied, so waiting longer
        # changes nothing but the wall time; an event that cannot be applied fails the run.
        self.client = FormationClient(self.monitor,
                                      timeout=5.0 if opts.realtime else self.stall_s,
                                      executor=self.executor)

    def _make_book(self) -> RespawnBook:
        """After the processes started (the plant's host is known then)."""
        return RespawnBook(self.opts.supervision, self.supervisor.host(PLANT_NODE),
                           carry_on=[n for n, s in self.supervisor.specs.items()
                                     if s.stop_last])

    def start(self, specs) -> None:
        """Start every process, each with its own log: forks of this process where
        run/forked.py can (before connect; FORMATION_SPAWN=exec: never)."""
        self.supervisor.fork = forked.may_fork(self.env)
        if self.supervisor.fork:
            forked.load_type_support()     # once here, not in every child
        try:
            for spec in specs:
                self.supervisor.start(spec, self.env)
        finally:
            self.supervisor.fork = False          # restarts execute Python afresh
        _say(f'started {len(specs)} processes: ' + ', '.join(s.name for s in specs))
        self.book = self._make_book()
        self.last_progress = time.monotonic()

    def supervise(self) -> None:
        """Until the run completes or fails, or a stop is requested."""
        monitor = self.monitor
        while not self.stop_requested:
            spin_pending(monitor, 0.05)
            now = time.monotonic()
            t = monitor.sim_time
            if t is not None and t > 0 and self.first_time_wall is None:
                self.first_time_wall, self.first_time_sim = now, t
                _say(f'system up after {now - self.wall_start:.1f} s; simulating')
            exited = self._new_deaths()
            if exited and self._on_exited(exited):
                return
            self._restart_due(now)
            if self._startup_overdue(now) or self._plant_exit_overdue(now):
                return
            paused = monitor.paused_at
            if paused is not None and paused >= 0.0 and paused != self.handled_pause:
                if not self._on_pause(paused):
                    return
            elif self.opts.realtime:
                self._apply_due_events(t)
            self._show_progress(now, t)

    def _fail(self, failure: str, message: str) -> None:
        _say(message)
        self.outcome = 'failed'
        self.failures.append(failure)

    def _new_deaths(self) -> Dict[str, int]:
        """Processes that exited and are not yet dealt with (waiting for a restart, or
        carried on without)."""
        handled = self.book.handled()
        return {n: c for n, c in self.supervisor.exited().items() if n not in handled}

    def _on_exited(self, exited: Dict[str, int]) -> bool:
        """The plant alone exiting 0 is the end of the run; any other exit is a death,
        which the supervision policy ends the run for, or not. True if the run is over."""
        plant = self.supervisor.host(PLANT_NODE)
        if plant in exited and len(exited) == 1 and (
                exited[plant] == 0 or self._plant_cut_after_the_end(exited[plant])):
            self.supervisor.ended_on_their_own.append(plant)
            self._complete()
            return True
        if exited.get(plant) == lockstep.EXIT_STALLED:
            self._describe_stall()
        over = False
        for name, code in exited.items():
            record = self.book.decide(name, code, time.monotonic() - self.wall_start,
                                      self.monitor.sim_time)
            action = record.decision.action
            level = DiagnosticStatus.ERROR if action == END_RUN else DiagnosticStatus.WARN
            self.monitor.report(level, name, f'died (exit code {code}): '
                                f'{record.decision.reason}',
                                {'exit_code': code, 'action': action,
                                 'restart': record.decision.restart})
            prefix = 'ERROR' if action == END_RUN else 'warning'
            _say(f'{prefix}: {name} exited with code {code} before the end '
                 f'({action}: {record.decision.reason}); last lines of '
                 f'{self.supervisor.log_path(name)}:\n{self.supervisor.tail(name)}')
            if action == END_RUN:
                self.failures.append(name)
                over = True
            elif action == CARRY_ON:
                self.degraded.append(name)
        if over:
            self.outcome = 'failed'
        return over

    def _plant_cut_after_the_end(self, code: int) -> bool:
        """Exit code 1 from the teardown watchdog (formation_base.node_main) after the
        plant reported that it reached its duration: the run is complete, its way out hung."""
        report = self.monitor.run_report
        if code != 1 or report is None or report.outcome != 'completed':
            return False
        log = self.supervisor.log_path(self.supervisor.host(PLANT_NODE))
        return teardown_was_cut(log.read_text(errors='replace'))

    def _restart_due(self, now: float) -> None:
        """Start again every dead process whose respawn delay has passed, with the
        parameters its nodes had changed at run time (the formation in force)."""
        for record in self.book.due(now - self.wall_start):
            name = record.process
            params = self.monitor.parameters.params_file(self.supervisor.specs[name].hosted)
            path = None
            if params:
                path = self.run_dir / 'respawn' / (f'{name.replace("/", "_")}-'
                                                   f'{record.decision.restart}.yaml')
                path.parent.mkdir(exist_ok=True)
                path.write_text(yaml.safe_dump(params, sort_keys=False))
            self.supervisor.restart(name, path)
            record.restarted_wall_s = time.monotonic() - self.wall_start
            record.restarted_sim_s = self.monitor.sim_time
            kept = ', '.join(f'{k}={v}' for node in params.values()
                             for k, v in node['ros__parameters'].items()) or 'none changed'
            self.monitor.report(DiagnosticStatus.OK, name,
                                f'restarted ({record.decision.restart} of at most '
                                f'{self.opts.supervision.limit})',
                                {'restart': record.decision.restart,
                                 'pid': self.supervisor.procs[name].pid,
                                 'parameters_in_force': kept})
            _say(f'{name} restarted ({record.decision.restart} of at most '
                 f'{self.opts.supervision.limit}); parameters in force: {kept}')

    def _complete(self) -> None:
        """The plant exits 0 on its own only when `duration` is reached (and after the
        answers to its last state): the run is complete. Wait for what is still in flight
        to us: its run report and every robot's formation_error for the last state
        (bounded by the stall limit, never a fixed grace)."""
        self.plant_end_wall = time.monotonic() - self.wall_start
        monitor, opts, stall_s = self.monitor, self.opts, self.stall_s
        self.outcome = 'completed'
        if not _spin_while(monitor, lambda: monitor.run_report is None or any(
                not monitor.errors[r] or monitor.errors[r][-1][0] < opts.duration - 1e-9
                for r in self.sc.robots), stall_s):
            _say(f'warning: after {stall_s:g} s still missing the run report or the '
                 'last formation errors; the summary may be incomplete')
        monitor.sim_time = max(monitor.sim_time or 0.0, opts.duration)

    def _describe_stall(self) -> None:
        """A lockstep stall: name the node that did not answer, with its log."""
        monitor = self.monitor
        _spin_while(monitor, lambda: monitor.run_report is None, 5.0)
        report = monitor.run_report
        if report is not None and report.stall is not None:
            lines, names = describe_stall(self.opts, monitor, self.supervisor, report)
            for line in lines:
                _say(line)
            self.failures += names

    def _plant_exit_overdue(self, now: float) -> bool:
        """True (the run is over) if the plant reported that it reached its duration but
        its process is still there PLANT_EXIT_LIMIT later: the results are complete (the
        report came after the last step), so the run completes; stop() then stops the
        plant like any other process, and the summary names it as not stopped cleanly."""
        report = self.monitor.run_report
        if report is None or report.outcome != 'completed':
            return False
        if self.report_seen_wall is None:
            self.report_seen_wall = now
        if now - self.report_seen_wall <= PLANT_EXIT_LIMIT:
            return False
        plant = self.supervisor.host(PLANT_NODE)
        _say(f'warning: the plant reported the end of the run {PLANT_EXIT_LIMIT:g} s ago but '
             f'its process has not exited; stopping it (see {self.supervisor.log_path(plant)})')
        self.hung_at_exit = plant
        self._complete()
        return True

    def _startup_overdue(self, now: float) -> bool:
        """True (the run failed) if the plant is not up within the start-up limit."""
        plant_up = (self.first_time_wall is not None if self.opts.realtime
                    else self.monitor.paused_at is not None)
        limit = max(STARTUP_TIMEOUT, self.stall_s)
        if plant_up or now - self.wall_start <= limit:
            return False
        self._fail('startup', f'ERROR: the simulation did not start within {limit:g} s; see '
                   f'the logs in {self.run_dir / "logs"} (plant.log names the robots it '
                   'waits for)')
        return True

    def _on_pause(self, paused: float) -> bool:
        """The plant holds the state of `paused` back (lockstep): apply what is due, make
        sure every listener is connected, then let it go on. This makes events land on
        the same step in every run. False if the run failed."""
        stall_s = self.stall_s
        self.handled_pause = paused
        if paused == 0.0 and not self.started:
            missing = wait_for_listeners(self.monitor, self.opts, self.sc, stall_s,
                                         self.supervisor)
            if missing and not self.supervisor.exited():
                self._fail('startup', f'ERROR: not connected after {stall_s:g} s (the stall '
                           f'limit): {missing}')
                return False
            self.started = True
        if not self._apply_due_events(paused):
            self._fail('event', 'ERROR: a scenario event could not be applied; stopping (in '
                       'lockstep the run would no longer be the scenario)')
            return False
        if not self.monitor.resume_plant(timeout=stall_s) and not self.supervisor.exited():
            self._fail('plant', f'ERROR: /plant/resume did not answer within {stall_s:g} s')
            return False
        return True

    def _apply_due_events(self, t) -> bool:
        """True if every due event was applied (or refused by the node, with a reason)."""
        ok = True
        pending = self.pending
        while pending and t is not None and t >= pending[0].time - 1e-9:
            event = pending.pop(0)
            for robot, changes in event.changes.items():
                try:
                    result = self.client.switch(robot, changes)
                    line = f't={t:.3f} s (event at {event.time:g} s): {result.describe()}'
                except TimeoutError as exc:
                    line = f't={t:.3f} s: event {event.label}: {robot}: {exc}'
                    ok = False
                self.event_log.append(line)
                _say(line)
        return ok

    def _show_progress(self, now: float, t) -> None:
        """Every PROGRESS_PERIOD: sim time and real-time factor (unless --quiet)."""
        if self.opts.quiet or now - self.last_progress < PROGRESS_PERIOD or t is None:
            return
        self.last_progress = now
        # From the first time this launcher saw (in real time the plant may have run a
        # while before it connected: counting from t = 0 would overstate the factor).
        wall = now - (self.first_time_wall or now)
        rtf = (t - (self.first_time_sim or 0.0)) / wall if wall > 0 else float('nan')
        _say(f'sim time {t:7.2f} / {self.opts.duration:g} s, real-time factor {rtf:.2f}')

    def stop(self) -> None:
        """Always: stop every process, leave ROS, give the signals back."""
        self.wall = time.monotonic() - self.wall_start
        self.codes = self.supervisor.stop_all()
        self.report = self.monitor.run_report if self.monitor is not None else None
        if self.executor is not None:
            self.executor.shutdown()
        if self.monitor is not None:
            self.monitor.destroy_node()
        rclpy.try_shutdown()
        for s, handler in self.previous_handlers.items():
            signal.signal(s, handler)

    def finish(self) -> int:
        """Summary (printed and written), figures of a completed recorded run; the exit
        code: 0 completed and every process stopped cleanly, 130 interrupted, else 1."""
        opts, outcome = self.opts, self.outcome
        unclean = {n: c for n, c in self.codes.items()
                   if c not in (0, None) and n not in self.failures + self.degraded}
        if outcome == 'interrupted':
            _say('interrupted: all processes stopped')
        for name, code in unclean.items():
            _say(f'warning: {name} did not stop cleanly (exit code {code}); see '
                 f'{self.supervisor.log_path(name)}')
        sim_t = self.monitor.sim_time or 0.0
        summary = write_summary(opts, self.monitor.errors, self.event_log, outcome, self.wall,
                                sim_t, self.report, self.plant_end_wall,
                                extra=self.supervision_lines())
        print(summary, flush=True)
        if opts.record_dir is not None and opts.plots and outcome == 'completed':
            make_figures(opts)
        if self.degraded:
            _say(f'warning: the run went on without {", ".join(self.degraded)}: exit code 1')
        if outcome == 'completed' and not unclean and not self.degraded:
            return 0
        return 130 if outcome == 'interrupted' else 1


    def supervision_lines(self) -> List[str]:
        """The summary's lines on deaths, restarts, the plant's watchdog and the stop."""
        lines = [f'- supervision: {self.opts.supervision.describe()}; '
                 f'{len(self.book.records)} death(s), '
                 f'{sum(1 for r in self.book.records if r.restarted_wall_s is not None)} '
                 'restart(s)']
        lines += [f'- death: {r.describe()}' for r in self.book.records]
        lines += watchdog_lines(self.monitor.plant_events)
        if any(self.monitor.stale_errors.values()):
            lines.append('- formation errors received out of order (older than one already '
                         'received; left out): ' + ', '.join(
                             f'{r}: {n}' for r, n in sorted(self.monitor.stale_errors.items())))
        escalated = self.supervisor.escalated()
        stop_s = self.supervisor.stop_s
        if escalated:
            line = f'- shutdown: {stop_s:.1f} s; not stopped by SIGINT: ' + ', '.join(
                f'{n} ({sig})' for n, sig in sorted(escalated.items()))
        else:
            line = f'- shutdown: every process stopped on SIGINT within {stop_s:.1f} s'
        cut = self.supervisor.cut_teardown
        if cut:
            line += ('; the way out (ROS teardown, or the plant\'s report delivery) hung '
                     'and was cut short after the work was done: '
                     f'{", ".join(cut)} (the stack is in its log)')
        lines.append(line)
        return lines


WATCHDOG_EVENTS_LISTED = 4     # per robot in the summary (all of them are in the bag)


def watchdog_lines(events: List[Tuple[float, str, str]]) -> List[str]:
    """The summary's lines on the plant's watchdog: per robot, how often it braked, and
    the first few events ((t [s], status name, message) from /diagnostics)."""
    lines = []
    for name in sorted({n for _t, n, _m in events}):
        mine = [(t, m) for t, n, m in events if n == name]
        braked = sum(1 for _t, m in mine if m.startswith('braked'))
        listed = '; '.join(f't = {t:.3f} s {m}' for t, m in mine[:WATCHDOG_EVENTS_LISTED])
        more = f'; ... ({len(mine) - WATCHDOG_EVENTS_LISTED} more in the bag\'s /diagnostics)' \
            if len(mine) > WATCHDOG_EVENTS_LISTED else ''
        lines.append(f'- {name}: braked {braked} time(s): {listed}{more}')
    return lines


def run_supervised(opts, specs, supervisor_cls) -> int:
    """Run a launch: start the processes, supervise until the end, stop everything,
    summarize; the launcher's exit code."""
    run = SupervisedRun(opts, supervisor_cls)
    run.prepare()
    try:
        run.start(specs)
        run.connect()
        run.supervise()
    finally:
        run.stop()
    return run.finish()


def lockstep_lines(opts, report) -> List[str]:
    """The summary's lines on whether the run was fully lockstep."""
    if opts.realtime:
        return ['- lockstep: no (real time: the plant stepped on the wall clock)']
    if report is None:
        return ['- lockstep: unknown (the plant sent no run report)']
    lines = [f'- lockstep: {report.describe()}']
    if report.late_steps:
        listed = ', '.join(lockstep.format_stamp(s) for s, _ in report.late_steps)
        more = (f' (first {len(report.late_steps)} of {report.late_step_count})'
                if len(report.late_steps) < report.late_step_count else '')
        lines.append(f'- late steps{more}, t [s]: {listed}')
    return lines


def timing_line(report, plant_end_wall) -> List[str]:
    """The summary's line on where the wall time went: start-up (launch until the
    plant's first state), then stepping, with the real-time factor over the stepping."""
    timing = (report.timing if report is not None else None) or {}
    if 'wall_s' not in timing:
        return []
    line = (f"- timing: stepping {timing['wall_s']:.2f} s wall for "
            f"{timing['sim_time_s']:.2f} s simulated (real-time factor "
            f"{timing['real_time_factor']:.2f} from t = 0)")
    if plant_end_wall is not None:
        line += f'; start-up {max(0.0, plant_end_wall - timing["wall_s"]):.2f} s'
    if 'late_ticks' in timing:
        line += (f"; late ticks {timing['late_ticks']:.0f} (more than "
                 f"{lockstep.LATE_TICK_PERIODS:g} periods after the previous; longest gap "
                 f"{timing.get('max_tick_gap_s', float('nan')) * 1e3:.0f} ms)")
    if 'answers.states' in timing:
        line += (f"; answers since every robot answered ({timing['answers.window_s']:.1f} s): "
                 f"odom->command median {timing['answers.latency_median_ms']:.2f} ms, p99 "
                 f"{timing['answers.latency_p99_ms']:.2f} ms, "
                 f"{timing['answers.late_answers']:.0f} of {timing['answers.states']:.0f} late")
        if 'answers.missed_periods' in timing:
            line += f", {timing['answers.missed_periods']:.0f} periods missed"
    return [line]


def write_summary(opts, errors, event_log, outcome, wall, sim_t, report=None,
                  plant_end_wall=None, extra=()) -> str:
    sc = opts.scenario
    switch_times = tuple(e.time for e in sc.events)
    lines = [f'# Run summary: {sc.name} ({opts.mode})', '',
             f'- outcome: {outcome}',
             f"- simulated {sim_t:.2f} s in {wall:.1f} s wall "
             f"(real-time factor {sim_t / wall if wall > 0 else float('nan'):.2f}, "
             f"{'real time' if opts.realtime else 'lockstep'}, {opts.compose_label})"]
    lines.append(f'- CPU scheduling policy of the launch: {scheduling.current_policy()}')
    lines += timing_line(report, plant_end_wall)
    lines += lockstep_lines(opts, report)
    lines += list(extra)
    lines.append(
             f'- formation switches at: {", ".join(f"{t:g} s" for t in switch_times) or "none"}')
    if opts.record_dir is not None:
        lines.append(f'- bag: {opts.record_dir}')
    lines += [f'- event: {e}' for e in event_log]
    lines.append('')
    lines.append('| robot | role | final pos. error [m] | final angle error [deg] | '
                 'peak pos. error [m] | samples |')
    lines.append('|---|---|---|---|---|---|')
    detail = []
    for robot, role in sc.robots.items():
        series = errors.get(robot) or []
        if not series:
            lines.append(f'| {robot} | {role} | no data | | | 0 |')
            continue
        t, xe, ye, te = (list(c) for c in zip(*series))
        segments = summarize_formation_errors(t, xe, ye, te, switch_times=switch_times)
        last = segments[-1]
        peak = max(s.peak_position_error_m for s in segments)
        lines.append(f'| {robot} | {role} | {last.final_position_error_m:.4f} | '
                     f'{math.degrees(last.final_angle_error_rad):.3f} | {peak:.3f} | {len(t)} |')
        detail.append(f'\n## {robot} ({role}), per formation segment\n')
        detail.append(to_markdown_table(segments))
    detail += string_stability_lines(sc, errors)
    text = '\n'.join(lines + detail) + '\n'
    (opts.run_dir / 'summary.md').write_text(text)
    write_error_series(opts.run_dir / 'formation_errors.csv', errors)
    return text


def string_stability_lines(scenario, errors: Dict[str, list]) -> List[str]:
    """For a chain (a follower follows a follower at t = 0): the summary's section on
    string stability, peak and RMS errors per follower along the chain and the
    amplification ratios (sim_bridge.analysis.convoy)."""
    from sim_bridge.analysis.convoy import chain_leaders, is_chain
    if not is_chain(scenario):
        return []
    series = {robot: tuple(list(c) for c in zip(*rows)) for robot, rows in errors.items()
              if rows}
    result = string_stability(series, chain_leaders(scenario))
    return ['\n## String stability (the chain at t = 0)\n',
            f'- largest amplification ratio (peak error of a follower / of its leader): '
            f'{result.max_peak_ratio:.3f}\n',
            string_stability_table(result)]


def write_error_series(path: Path, errors: Dict[str, list]) -> None:
    """Every formation_error received, exactly (repr floats): robot, t, x_e, y_e, theta_e."""
    with open(path, 'w') as out:
        out.write('robot,t_s,x_e_m,y_e_m,theta_e_rad\n')
        for robot, series in errors.items():
            for row in series:
                out.write(robot + ',' + ','.join(repr(v) for v in row) + '\n')


def make_figures(opts) -> None:
    out = opts.run_dir / 'figures'
    cmd = [sys.executable, '-m', 'sim_bridge.analysis.plot_cli', str(opts.record_dir),
           '--out', str(out), '--leader', opts.scenario.leader]
    switch_times = [f'{e.time:g}' for e in opts.scenario.events]
    if switch_times:
        cmd += ['--switch-times', ','.join(switch_times)]
    result = subprocess.run(cmd, capture_output=True, text=True,
                            env={**os.environ, 'MPLBACKEND': 'Agg'})
    if result.returncode == 0:
        _say(f'figures in {out}')
    else:
        _say(f'warning: figures failed ({" ".join(cmd)}):\n{result.stderr[-2000:]}')
