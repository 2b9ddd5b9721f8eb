"""The robots' part of a run split over computers (``launcher --part robots``).

Starts the chain nodes of the robots chosen, reports any of them that dies, and ends when
the plant's run ends (its latched /plant/run_report), leaving the plant's part (on
another computer) to wait for listeners, carry out the events and write the summary.
Kept apart from monitor.py, whose SupervisedRun is the plant's side of the same run.
"""
from __future__ import annotations

import signal
import time
from typing import Dict, List, Set

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from formation_base.node_main import make_executor
from sim_bridge.plant import lockstep
from sim_bridge.run.launcher import PLANT_NODE, configured_stall_timeout
from sim_bridge.run.monitor import (LATCHED_QOS, STARTUP_TIMEOUT, node_environment,
                                    spin_pending)

GRAPH_PERIOD = 0.5             # [s wall] between looks at the node graph
PLANT_LAUNCHER_NODE = 'launch_monitor'   # the plant part's monitor (monitor.LaunchMonitor)


def _say(text: str) -> None:
    print(f'[robots] {text}', flush=True)


class RobotsPartMonitor(Node):
    """Hears the plant's run report; sees the plant and its launcher in the node graph.

    Nothing on /clock or the chains: this part costs the run no messages."""

    def __init__(self, name: str):
        super().__init__(name)
        self.run_report = None
        self.callbacks_run = 0
        self.create_subscription(DiagnosticArray, '/plant/run_report', self._on_report,
                                 LATCHED_QOS)

    def _on_report(self, msg: DiagnosticArray) -> None:
        self.callbacks_run += 1
        if msg.status:
            self.run_report = lockstep.RunReport.from_key_values(
                [(kv.key, kv.value) for kv in msg.status[0].values])

    def nodes_seen(self) -> Set[str]:
        return {f'{ns.rstrip("/")}/{name}' for name, ns in
                self.get_node_names_and_namespaces()}


def part_node_name(robots: List[str]) -> str:
    """A node name per robots' part, so that parts on several computers differ."""
    return 'robots_part_' + '_'.join(robots)


class RobotsPartRun:
    """start, supervise until the plant's run ends (or a stop, or the plant never shows
    up), stop (always), the exit code."""

    def __init__(self, opts, specs, supervisor_cls):
        self.opts, self.specs = opts, specs
        self.robots = sorted({s.robot for s in specs})
        (opts.run_dir / 'logs').mkdir(parents=True, exist_ok=True)
        self.env = node_environment(opts.run_dir)
        self.stall_s = configured_stall_timeout(opts)
        self.startup_limit = max(STARTUP_TIMEOUT, self.stall_s)
        self.supervisor = supervisor_cls(opts.run_dir / 'logs')
        self.failures: List[str] = []
        self.reported: Dict[str, int] = {}
        self.stop_requested: List[int] = []

    def connect(self) -> None:
        self.previous_handlers = {
            s: signal.signal(s, lambda signum, _f: self.stop_requested.append(signum))
            for s in (signal.SIGINT, signal.SIGTERM)}
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.monitor = RobotsPartMonitor(part_node_name(self.robots))
        self.executor = make_executor()
        self.executor.add_node(self.monitor)

    def start(self) -> None:
        env = self.env
        _say(f'robots {", ".join(self.robots)} of scenario {self.opts.scenario.name}, mode '
             f'{self.opts.mode}, ROS_DOMAIN_ID={env.get("ROS_DOMAIN_ID", "0")}, discovery '
             f'{env.get("ROS_AUTOMATIC_DISCOVERY_RANGE")}, static peers '
             f'{env.get("ROS_STATIC_PEERS") or "none"}, run dir {self.opts.run_dir}')
        self.wall_start = time.monotonic()
        for spec in self.specs:
            self.supervisor.start(spec, self.env)
        _say(f'started {len(self.specs)} processes: ' + ', '.join(s.name for s in self.specs))

    def supervise(self) -> None:
        """Until the plant's run ends, a stop is requested, every process has exited, or
        the plant is not seen within the start-up limit."""
        monitor, plant_seen, next_graph = self.monitor, False, 0.0
        while not self.stop_requested:
            spin_pending(monitor, 0.05)
            self._report_deaths()
            if len(self.reported) == len(self.specs):
                _say('ERROR: every process of this part has exited; stopping')
                return
            if monitor.run_report is not None:
                _say(f"the plant's run ended ({monitor.run_report.outcome}): "
                     f'{monitor.run_report.describe()}')
                self._wait_for_plant_launcher()
                return
            now = time.monotonic()
            if not plant_seen and now >= next_graph:
                next_graph = now + GRAPH_PERIOD
                plant_seen = f'/{PLANT_NODE}' in monitor.nodes_seen()
                if plant_seen:
                    _say(f'plant seen after {now - self.wall_start:.1f} s')
                elif now - self.wall_start > self.startup_limit:
                    self.failures.append('startup')
                    _say(f'ERROR: the plant was not seen within {self.startup_limit:g} s: is '
                         '--part plant running on a computer in the same ROS domain, and can '
                         'discovery reach it (ROS_STATIC_PEERS, ROS_AUTOMATIC_DISCOVERY_RANGE, '
                         'firewall)?')
                    return

    def _report_deaths(self) -> None:
        """A process that exits before the end: named once, with the tail of its log.
        The others keep running: the plant's part names the node that stopped answering."""
        for name, code in self.supervisor.exited().items():
            if name in self.reported:
                continue
            self.reported[name] = code
            self.failures.append(name)
            _say(f'ERROR: {name} exited with code {code} before the end; last lines of '
                 f'{self.supervisor.log_path(name)}:\n{self.supervisor.tail(name)}')

    def _wait_for_plant_launcher(self) -> None:
        """After the report, the plant's launcher still reads the last formation errors and
        the recorder the last messages: keep the nodes (their transient-local histories)
        until that launcher has left the graph, at most the stall limit."""
        end = time.monotonic() + self.stall_s
        while time.monotonic() < end and not self.stop_requested:
            if f'/{PLANT_LAUNCHER_NODE}' not in self.monitor.nodes_seen():
                return
            spin_pending(self.monitor, GRAPH_PERIOD)
        _say(f"warning: the plant's launcher was still there after {self.stall_s:g} s; "
             'stopping anyway')

    def stop(self) -> Dict[str, int]:
        codes = self.supervisor.stop_all()
        self.executor.shutdown()
        self.monitor.destroy_node()
        rclpy.try_shutdown()
        for s, handler in self.previous_handlers.items():
            signal.signal(s, handler)
        return codes

    def exit_code(self, codes: Dict[str, int]) -> int:
        """0 when the plant's run ended (or on a stop request) with every process of this
        part alive until then and stopped cleanly; 1 otherwise."""
        if self.stop_requested:
            _say('stop requested: all processes stopped')
        unclean = {n: c for n, c in codes.items()
                   if c not in (0, None) and n not in self.failures}
        for name, code in unclean.items():
            _say(f'warning: {name} did not stop cleanly (exit code {code}); see '
                 f'{self.supervisor.log_path(name)}')
        return 1 if self.failures or unclean else 0


def run_robots_part(opts, specs, supervisor_cls) -> int:
    """Run this computer's part: the robots' chain nodes, until the plant's run ends."""
    run = RobotsPartRun(opts, specs, supervisor_cls)
    run.connect()
    try:
        run.start()
        run.supervise()
    finally:
        codes = run.stop()
    return run.exit_code(codes)
