"""The plant node: one PyBullet world for all robots, the owner of /clock.

Thin: parameters (schema and checks in plant_config), topics, timers, message conversion
(ros_conversions); the lockstep, run-phase and watchdog bookkeeping lives in lockstep.py (the
phase of the run: starting, paused, stepping, final wait, finished), the physics in
plant.PlantSim. Single-threaded: readiness is checked in the command callbacks (the step
runs as soon as the last command for t_k arrives) and a steady-clock timer, re-armed at
every step, wakes the node when a wait needs attention (policy wait: a note after
lockstep_timeout, the end of the run after stall_timeout; policies hold/stop: the policy
after lockstep_timeout). Nothing busy-waits.

Run: ``plant --ros-args --params-file config/plant_example.yaml``.
"""
import math
import sys
import time

from rclpy.clock import Clock, ClockType
from formation_base.in_process import FormationNode, start_direct_delivery
from sim_bridge.plant.answer_timing import EVERY_ROBOT_ANSWERED, AnswerTiming
from sim_bridge.plant.gc_hold import CollectorHold
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from formation_base.input_checks import Refusal
from formation_base.node_main import run_node
from formation_base.messages import yaw_from_quaternion
from formation_base.interfaces import DIAGNOSTICS, plant_startup_links
from formation_base.lazy_output import LazyOutput
from formation_base.qos import (CLOCK_QOS, DIAGNOSTICS_QOS, LATCHED_QOS, MARKER_QOS,
                                OUTPUT_DEPTH, OUTPUT_QOS, STATE_QOS)
from formation_base.ros_parameters import DeclaredParameters
from sim_bridge.plant import lockstep
from sim_bridge.plant import config as plant_config
from sim_bridge.plant import conversions as conv
from sim_bridge.physics import model_truth
from sim_bridge.physics.uncertainty import measured_state

WARN_THROTTLE_S = 2.0
STARTUP_POLL_S = 0.05
MATCH_POLL_S = 0.01        # [s wall] first release: how often to look at matching
EXIT_STALLED = lockstep.EXIT_STALLED
REPORT_ACK_TIMEOUT_S = 5.0  # at exit: for the readers of /plant/run_report to have it
# [s wall] the plant's way out (report delivery, closing the physics) before node_main's
# watchdog cuts it: the results are all published by then. Once, in a real-time run with
# a killed and restarted node, the plant never exited after its duration (where it hung
# is not known; not reproduced in 17 runs since).
EXIT_LIMIT_S = REPORT_ACK_TIMEOUT_S + 3.0
GUI_EVERY = 2               # --gui: redraw the camera and markers every this many steps


def _load_mass_message(load_mass: float) -> Float64:
    """/<robot>/load_mass: the ground-truth load [kg]."""
    return Float64(data=load_mass)


class PlantNode(FormationNode):
    """Steps the PlantSim once per control period; publishes /clock and every robot's state."""

    starts_direct_delivery = True   # its process's in-process bus begins when it says so

    def __init__(self, plant_factory=None, **node_kwargs):
        """ConfigError (naming the parameter) if the configuration is unusable.

        plant_factory: PlantSim or a stand-in with its API (default: sim_bridge.physics.plant_sim.PlantSim).
        """
        super().__init__('plant', automatically_declare_parameters_from_overrides=False,
                         **node_kwargs)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._force_wall_time()
        self.config = self._declare_all()
        self.settings = s = self.config.settings
        self.robots = [spec.name for spec in self.config.robots]
        self._actuator = {spec.name: spec.actuator for spec in self.config.robots}
        self.plant = self._make_plant(plant_factory)
        self._ahead = frozenset(getattr(self.plant, 'ahead', ()))   # physics_ahead's robots
        self._close_pairs = set()     # robot pairs of different physics worlds within reach

        self._period_ns = s.period_ns
        self._step_index = 0
        self._phase = lockstep.RunPhase()   # starting, paused, stepping, final wait, finished
        self._gate = lockstep.LockstepGate(self.robots, s.lockstep_timeout,
                                           s.missing_command_policy, s.stall_timeout)
        self.exit_code = 0
        self._wait_noted = False      # policy wait: "still waiting" logged for this step
        self._watchdog = lockstep.CommandWatchdog(self.robots, s.command_timeout)
        self._held = {name: None for name in self.robots}     # real-time mode
        self._answers = AnswerTiming(self.robots, self._period_ns)   # real time: latency
        self._gc_hold = CollectorHold()   # real time: no collection inside a step (gc_hold)
        self._refused = {name: 0 for name in self.robots}   # commands refused
        self._late = {name: 0 for name in self.robots}      # lockstep steps without its command
        self._warned_at = {}
        self._marker_every = (max(1, round(s.marker_period / s.control_period))
                              if s.marker_period > 0.0 else 0)
        truth_period = self.config.model_truth_period
        self._truth_every = (max(1, round(truth_period / s.control_period))
                             if truth_period > 0.0 else 0)
        self._duration_ns = round(s.duration * 1e9)
        self._pauses_ns = [round(t * 1e9) for t in s.pause_at]
        self._create_topics()
        self._republished = 0         # states published again for a late reader
        self._gui = None              # --gui: the window's camera, labels, virtual robots
        if s.gui:
            self._start_gui()

        self._wall_start = time.monotonic()
        self._stats = lockstep.RunStats(self._period_ns, self._wall_start)  # from t = 0 out
        self._wait_timer = None
        self._step_timer = None
        self._max_rtf = s.max_real_time_factor   # lockstep pace; 0 = as fast as answered
        self._released_at = None      # [s monotonic] the last state released (lockstep)
        self._pace_timer = None       # max_real_time_factor: the next release (lockstep)
        self._startup_timer = None
        self._last_progress = -math.inf
        if s.progress_period > 0.0:
            self.create_timer(s.progress_period, self._on_progress, clock=self._steady)
        if s.mode == 'lockstep':
            self._startup_timer = self.create_timer(STARTUP_POLL_S, self._on_startup_poll,
                                                    clock=self._steady)
        else:
            self._start_realtime()
        self.get_logger().info(
            f'plant: robots {self.robots} ({", ".join(self._actuator.values())}), '
            f'mode {s.mode}, T = {s.control_period} s x {s.physics_substeps} substeps, '
            f'duration {s.duration or "unlimited"} s{self._worlds_text()}')

    def _worlds_text(self) -> str:
        """', N physics worlds (...)' when the robots are stepped in more than one."""
        worlds = getattr(self.plant, 'worlds', 1)
        if worlds == 1:
            return ''
        if self._ahead:
            return (f', {worlds} physics worlds ({", ".join(self.plant.ahead)} stepped '
                    f'ahead in a worker: physics_ahead)')
        return f', {worlds} physics worlds (physics_workers {self.settings.physics_workers})'

    def _create_topics(self):
        """State publishers per robot, both command subscriptions per robot (the wrong
        actuator's topic is heard only to refuse it with a clear warning), /clock, markers."""
        self._clock_pub = self.create_publisher(ClockMsg, '/clock', CLOCK_QOS)
        self._odom_pub, self._joint_pub, self._load_out, self._truth_out = {}, {}, {}, {}
        self._state_pubs = {}     # absolute topic -> its publisher (start-up matching)
        for name in self.robots:
            self._odom_pub[name] = self.create_publisher(Odometry, f'/{name}/odom', OUTPUT_QOS)
            self._joint_pub[name] = self.create_publisher(JointState, f'/{name}/joint_states',
                                                          OUTPUT_QOS)
            # what only bags and tools read is built once someone listens (lazy_output)
            self._load_out[name] = LazyOutput(
                self.create_publisher(Float64, f'/{name}/load_mass', OUTPUT_QOS),
                _load_mass_message, OUTPUT_DEPTH)
            if self._truth_every:
                self._truth_out[name] = LazyOutput(
                    self.create_publisher(DiagnosticArray, f'/{name}/model_truth', OUTPUT_QOS),
                    self._model_truth, OUTPUT_DEPTH)
            self._state_pubs[f'/{name}/odom'] = self._odom_pub[name]
            self._state_pubs[f'/{name}/joint_states'] = self._joint_pub[name]
            self.create_subscription(JointState, f'/{name}/cmd_effort',
                                     lambda msg, n=name: self._on_command(n, 'effort', msg),
                                     STATE_QOS)
            self.create_subscription(TwistStamped, f'/{name}/cmd_drive',
                                     lambda msg, n=name: self._on_command(n, 'drive', msg),
                                     STATE_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, '/plant/markers', MARKER_QOS)
        # Pausing (lockstep): /plant/paused_at carries the simulation time [s] of the state
        # held back (-1 while running); /plant/resume publishes it and carries on.
        self._paused_pub = self.create_publisher(Float64, '/plant/paused_at', LATCHED_QOS)
        self._paused_pub.publish(Float64(data=-1.0))
        self.create_service(Trigger, '/plant/resume', self._on_resume)
        # The run's lockstep record (fully lockstep or not, late steps, stall), published
        # once when the run ends; latched, so recorders and the launcher have it.
        self._report_pub = self.create_publisher(DiagnosticArray, '/plant/run_report',
                                                 LATCHED_QOS)
        # Real time: the watchdog's braking and resuming, per robot, stamped with the
        # simulation time (a bag then shows when a robot was braked).
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                      DIAGNOSTICS_QOS)

    # ---- parameters -------------------------------------------------------------------

    def _force_wall_time(self):
        """The plant stamps with its own simulation time; it must not follow /clock."""
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warn('use_sim_time:=true ignored: the plant owns /clock '
                                   'and runs on the wall clock')
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])

    def _declare_all(self):
        """`robots` first, then every parameter of the schema for those robots."""
        robots_spec = plant_config.ParamSpec(
            'robots', 'string_array', ['r1'], 'names of the robots (each gets /<name>/... topics)')
        self.params = DeclaredParameters(self, [robots_spec], on_applied=self._on_applied)
        names = plant_config.check_robot_names(self.params['robots'])
        self.params.extend(plant_config.all_param_specs(names).values(), check_together=False)
        self.add_on_set_parameters_callback(self._refuse_sim_time)
        return plant_config.build_config(dict(self.params.values))

    def _refuse_sim_time(self, params):
        for param in params:
            if param.name == 'use_sim_time':
                reason = plant_config.runtime_change_error({}, param.name, param.value)
                if reason:
                    self.params.refusals.refuse('parameter use_sim_time',
                                                Refusal('rule', reason))
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _on_applied(self, changes):
        """Run-time changes that take effect at once (the others are read-only)."""
        for name, value in changes.items():
            if name == 'lockstep_timeout':
                self._gate.timeout_s = value
            elif name == 'stall_timeout':
                self._gate.stall_timeout_s = value
            elif name == 'missing_command_policy':
                self._gate.policy = value
            elif name == 'command_timeout':
                self._watchdog.timeout_s = value
            elif name == 'max_real_time_factor':
                self._max_rtf = value
        if self._wait_timer is not None and not self._phase.finished:
            self._arm_wait_timer()

    def _make_plant(self, plant_factory):
        extra = {}
        if plant_factory is None and (self.settings.physics_workers or self.settings.physics_ahead):
            from sim_bridge.physics.split_plant import SplitPlantSim as plant_factory
            extra['workers'] = self.settings.physics_workers or 1
            extra['ahead'] = self.settings.physics_ahead
        elif plant_factory is None:
            from sim_bridge.physics.plant_sim import PlantSim as plant_factory
        try:
            return plant_factory(self.config.world, self.config.robots,
                                 control_period=self.settings.control_period,
                                 physics_substeps=self.settings.physics_substeps, **extra)
        except ValueError as err:
            raise plant_config.ConfigError('plant', f'plant refused the configuration: {err}') \
                from None

    # ---- commands ---------------------------------------------------------------------

    def _on_command(self, robot, kind, msg):
        if self._phase.finished:
            return
        if kind != self._actuator[robot]:
            self._warn_throttled((robot, kind, 'actuator'),
                                 f'{robot} is a {self._actuator[robot]} robot: its cmd_{kind} is '
                                 f'refused (publish /{robot}/cmd_{self._actuator[robot]})')
            return
        parse = (conv.effort_command_from_joint_state if kind == 'effort'
                 else conv.drive_command_from_twist)
        try:
            stamp_ns, command = parse(robot, msg, self.config.bounds)
        except conv.CommandError as err:
            # Refused: not an answer for its stamp (lockstep keeps waiting for a good
            # command, as if this one had not come), the robot keeps its last command.
            self._refused[robot] += 1
            self._warn_throttled(err.key, f'refused command: {err}; not taken as {robot}\'s '
                                 f'answer, {robot} keeps its last command '
                                 f'({self._refused[robot]} refused so far)')
            return
        if self.settings.mode == 'realtime':
            # Simulation time: the state this command answers (a stale one, late beyond
            # the watchdog's limit, is not taken: the robot is not alive by it).
            answered_s = min(stamp_ns, self._step_index * self._period_ns) * 1e-9
            if answered_s < self._now_s() - self._watchdog.timeout_s:
                return
            self._held[robot] = command
            self._answers.answer_received(robot, stamp_ns, time.monotonic_ns())
            if self._watchdog.note_command(robot, answered_s):
                self.get_logger().info(f'watchdog: commands from {robot} resumed')
                self._report_watchdog(robot, DiagnosticStatus.OK, 'commands resumed')
            return
        verdict = self._gate.offer(robot, stamp_ns, command)
        if verdict != lockstep.ACCEPTED:
            # stale: a repeat that came after the step (normal) or an old stamp; future:
            # a state not yet published cannot be answered.
            self._warn_throttled((robot, 'stamp', verdict),
                                 f'ignored {verdict} command from {robot} stamped '
                                 f'{lockstep.format_stamp(stamp_ns)} s (waiting for '
                                 f'{self._waited_for()})',
                                 level='info' if verdict == lockstep.STALE else 'warn')
            return
        if robot in self._ahead and not self._phase.in_final_wait:
            self._dispatch(robot, command)
        if self._gate.ready():
            self._lockstep_step()

    def _dispatch(self, robot, command):
        """physics_ahead: a robot stepped ahead starts its period now, in the worker,
        while the other robots' commands are computed; a repeat for the same stamp comes
        too late for it."""
        if robot in self.plant.begun:
            self._warn_throttled((robot, 'repeat'),
                                 f'{robot} sent a second command stamped '
                                 f'{lockstep.format_stamp(self._gate.stamp_ns)} s; with '
                                 f'physics_ahead its period had begun with the first one, '
                                 f'which stays')
            return
        self._apply({robot: command})
        self.plant.dispatch(robot)

    def _waited_for(self):
        stamp_ns = self._gate.stamp_ns
        return 'the first state' if stamp_ns is None else f'{lockstep.format_stamp(stamp_ns)} s'

    def _warn_throttled(self, key, text, level='warn'):
        """At most one line per kind of fault every WARN_THROTTLE_S of wall time."""
        now = time.monotonic()
        if now - self._warned_at.get(key, -math.inf) >= WARN_THROTTLE_S:
            self._warned_at[key] = now
            if level == 'info':   # rclpy wants one severity per call site
                self.get_logger().info(text)
            else:
                self.get_logger().warn(text)

    # ---- lockstep ---------------------------------------------------------------------

    def _on_startup_poll(self):
        # A robot is ready when its command topic has a publisher and its state a reader
        # (a state published before anyone listens would only cost a lockstep timeout):
        # the links of interfaces.plant_startup_links, readers as matched by our writers.
        waiting = []
        for r in self.robots:
            command, states = plant_startup_links(r, self._actuator[r])
            if self.count_publishers(command) == 0 or not any(
                    self._state_pubs[topic].get_subscription_count() for topic in states):
                waiting.append(r)
        elapsed = time.monotonic() - self._wall_start
        if waiting and elapsed < self.settings.startup_timeout:
            return
        if waiting:
            then = ('the first step waits for every command' if self._gate.waits else
                    f'policy {self._gate.policy!r} applies after lockstep_timeout')
            self.get_logger().warn(
                f'start-up: no command publisher (or no state reader) for {waiting} after '
                f'{self.settings.startup_timeout} s; publishing t = 0 anyway ({then})')
        self._startup_timer.cancel()
        self.destroy_timer(self._startup_timer)
        self._startup_timer = None
        self._wait_timer = self.create_timer(self.settings.lockstep_timeout,
                                             self._on_wait_timer, clock=self._steady)
        self._wait_timer.cancel()
        self._pace_timer = self.create_timer(self.settings.control_period,
                                             self._on_pace_timer, clock=self._steady)
        self._pace_timer.cancel()
        if self.settings.start_paused:
            self._pause()
        else:
            self._phase.start_stepping()
            self._release_state()

    # ---- pausing (lockstep) -------------------------------------------------------------

    def _pause(self):
        """Hold the state of the current step back until /plant/resume (or pause_timeout)."""
        self._phase.pause(time.monotonic())
        t = self._step_index * self._period_ns * 1e-9
        self._paused_pub.publish(Float64(data=t))
        self.get_logger().info(f'paused before publishing t = {t:.3f} s; waiting for '
                               '/plant/resume')
        self._arm_wait_timer()

    def _on_resume(self, _request, response):
        if not self._phase.is_paused:
            response.success = False
            response.message = 'not paused'
            return response
        t = self._step_index * self._period_ns * 1e-9
        self._resume()
        response.success = True
        response.message = f'resumed at t = {t:.3f} s'
        return response

    def _resume(self):
        self._phase.resume()
        self._paused_pub.publish(Float64(data=-1.0))
        self._release_state()

    def _release_state(self):
        """Publish the state of the current step and wait for its commands."""
        if self._step_index == 0 and self._unmatched_readers():
            self._wait_for_matching()
            return
        if self._step_index == 0:
            start_direct_delivery(chains_first=bool(self.settings.physics_ahead))   # the run begins
        self._released_at = time.monotonic()
        self._publish_state()
        if not self._phase.finished:
            self._open_gate()

    def _unmatched_readers(self):
        """State topics that a reader in the graph has not yet matched: the state of t = 0
        is published once, and a volatile reader that matches after it never gets it."""
        return [topic for robot in self.robots
                for topic, pub in ((f'/{robot}/odom', self._odom_pub[robot]),
                                   (f'/{robot}/joint_states', self._joint_pub[robot]))
                if pub.get_subscription_count() < self.count_subscribers(topic)]

    def _wait_for_matching(self):
        """Retry the first release until every reader has matched (bounded by the stall
        limit, then released anyway: the lockstep wait names whoever does not answer)."""
        started = time.monotonic()

        def retry():
            unmatched = self._unmatched_readers()
            if unmatched and time.monotonic() - started < self._gate.stall_timeout_s:
                return
            timer.cancel()
            self.destroy_timer(timer)
            if unmatched:
                self.get_logger().warn(f'start-up: readers of {unmatched} still not matched '
                                       f'after {self._gate.stall_timeout_s:g} s; publishing t = 0')
            self._publish_state()
            if not self._phase.finished:
                self._open_gate()

        timer = self.create_timer(MATCH_POLL_S, retry, clock=self._steady)

    def _open_gate(self):
        self._gate.open(self._step_index * self._period_ns, time.monotonic())
        self._wait_noted = False
        self._arm_wait_timer()

    def _arm_wait_timer(self):
        """Wake when the current wait (or pause) next needs attention; idle otherwise."""
        now = time.monotonic()
        if self._phase.is_paused:
            due = (self._phase.paused_since + self.settings.pause_timeout
                   if self.settings.pause_timeout > 0.0 else None)
        elif self._gate.is_open and not self._phase.finished:
            waited = self._gate.waited_s(now)
            if self._gate.waits and not self._wait_noted:
                due = now + max(0.0, min(self._gate.timeout_s, self._gate.stall_timeout_s)
                                - waited)
            elif self._gate.waits:
                # publish the waited-for state again every lockstep_timeout until the stall
                due = min(self._gate.deadline(), now + self._gate.timeout_s)
            else:
                due = self._gate.deadline()
        else:
            due = None
        if due is None:
            self._wait_timer.cancel()
            return
        _fire_in(self._wait_timer, max(1_000_000, round((due - now) * 1e9)))

    def _on_wait_timer(self):
        now = time.monotonic()
        if self._phase.is_paused:
            if (self.settings.pause_timeout > 0.0
                    and now - self._phase.paused_since >= self.settings.pause_timeout):
                self.get_logger().warn(f'nobody called /plant/resume within '
                                       f'{self.settings.pause_timeout} s (pause_timeout); '
                                       'resuming')
                self._resume()
            else:
                self._arm_wait_timer()
            return
        if self._phase.finished or not self._gate.is_open or self._gate.ready():
            self._wait_timer.cancel()
            return
        if self._gate.stalled(now):
            self._on_stall(now)
        elif self._gate.timed_out(now):
            self._lockstep_step()
        else:
            if self._gate.waits and not self._wait_noted:
                self._wait_noted = True
                self.get_logger().warn(
                    f'lockstep: waiting {self._gate.waited_s(now):.1f} s for the commands '
                    f'stamped {lockstep.format_stamp(self._gate.stamp_ns)} s from '
                    f'{self._gate.missing()} (policy wait: the plant does not step without '
                    f'them; the run ends after stall_timeout = '
                    f'{self._gate.stall_timeout_s:g} s); publishing that state again every '
                    f'{self._gate.timeout_s:g} s meanwhile')
            if self._gate.waits:
                # A reader that matched after the state went out (a node starting late, a
                # virtual robot subscribing to a new leader; discovery on its side can lag
                # the plant's) never gets it: publish the same state again. A node that
                # answered it sends the same answer again (LastAnswer), down the chain.
                self._republished += 1
                self._publish_state()
            self._arm_wait_timer()

    def _on_stall(self, now):
        stall = self._gate.stall(now)
        what = 'the last state' if self._phase.in_final_wait else 'that state'
        self._gate.close()
        self._phase.finish('stalled', stall)
        topics = ', '.join(f'/{r}/cmd_{self._actuator[r]}' for r in stall.robots)
        self.get_logger().error(
            f'lockstep stalled: {stall.describe()} (stall_timeout '
            f'{self._gate.stall_timeout_s:g} s): nothing on {topics} for t = '
            f'{lockstep.format_stamp(stall.stamp_ns)} s; the chain of '
            f'{", ".join(stall.robots)} did not answer {what}. Ending the run '
            f'(exit code {EXIT_STALLED}); {self.summary()}')
        self._end(EXIT_STALLED)

    def _lockstep_step(self):
        if self._phase.in_final_wait:
            # The answers to the last state are in (or late): every node has seen it.
            self._gate.close()
            self._finish()
            return
        if self._wait_noted:
            self.get_logger().info(
                f'lockstep: every command stamped {lockstep.format_stamp(self._gate.stamp_ns)}'
                f' s is in after {self._gate.waited_s(time.monotonic()):.1f} s; stepping')
        decision = self._gate.decide()
        for robot in decision.late:
            self._late[robot] += 1
        if decision.newly_late:
            self.get_logger().warn(
                f'lockstep: no command stamped {decision.stamp_ns * 1e-9:.3f} s from '
                f'{decision.newly_late} within {self._gate.timeout_s} s; applying policy '
                f'{self._gate.policy!r} and stepping')
        elif decision.late:
            self.get_logger().warn(
                f'lockstep: still late: {decision.late} (policy {self._gate.policy!r})',
                throttle_duration_sec=WARN_THROTTLE_S)
        if decision.resumed:
            self.get_logger().info(f'lockstep: commands from {decision.resumed} back on time')
        begun = getattr(self.plant, 'begun', ())      # physics_ahead: already applied
        self._apply({r: c for r, c in decision.commands.items() if r not in begun})
        self._step()
        if self._phase.phase != lockstep.STEPPING:    # final wait, or finished
            return
        if self._pauses_ns and self._step_index * self._period_ns >= self._pauses_ns[0]:
            while self._pauses_ns and self._step_index * self._period_ns >= self._pauses_ns[0]:
                self._pauses_ns.pop(0)
            self._pause()
        else:
            self._release_paced()

    def _release_paced(self):
        """max_real_time_factor: the next state goes out no sooner than T / factor of wall
        time after the last one (a steady pace, no catching up after a pause or a wait);
        at once without it. Only when states go out changes, never what they hold."""
        if self._max_rtf > 0.0 and self._released_at is not None:
            wait_s = (self._released_at + self.settings.control_period / self._max_rtf
                      - time.monotonic())
            if wait_s > 0.0:
                _fire_in(self._pace_timer, max(1, round(wait_s * 1e9)))
                return
        self._release_state()

    def _on_pace_timer(self):
        self._pace_timer.cancel()
        if not self._phase.finished:
            self._release_state()

    # ---- real time --------------------------------------------------------------------

    def _start_realtime(self):
        self.get_logger().info('realtime: every robot is braked until its first command')
        self._phase.start_stepping()
        self._publish_state()
        self._step_timer = self.create_timer(self.settings.control_period,
                                             self._on_realtime_tick, clock=self._steady)

    def _on_realtime_tick(self):
        if self._phase.finished:
            return
        self._stats.note_tick(time.monotonic())
        if self._answers.every_robot_answered and not self._answers.counting:
            # Once (this step's states start the counting): hosted with the chains, they
            # are all connected now (formation_base.in_process)
            start_direct_delivery(chains_first=True)
            if self.settings.hold_gc:
                self._gc_hold.hold()
            self.get_logger().info(
                f'{EVERY_ROBOT_ANSWERED}; answer timing counts from the next state'
                + ('; garbage collector off while stepping (realtime_hold_gc)'
                   if self._gc_hold.held else ''))
        for robot in self._watchdog.check(self._now_s()):
            self.get_logger().warn(
                f'watchdog: no command from {robot} for {self._watchdog.timeout_s} s: braking')
            self._report_watchdog(robot, DiagnosticStatus.WARN,
                                  f'braked: no command for {self._watchdog.timeout_s:g} s')
        self._apply({r: None if self._watchdog.braked(r) else self._held[r]
                     for r in self.robots})
        self._advance()

    def _now_s(self):
        """[s] simulation time of the latest state published."""
        return self._step_index * self._period_ns * 1e-9

    def _report_watchdog(self, robot, level, message):
        status = DiagnosticStatus(level=level, name=f'plant: watchdog {robot}',
                                  hardware_id=robot, message=message,
                                  values=[KeyValue(key='robot', value=robot),
                                          KeyValue(key='command_timeout_s',
                                                   value=repr(self._watchdog.timeout_s))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = conv.ns_to_time(self._step_index * self._period_ns)
        self._diagnostics_pub.publish(msg)

    # ---- stepping and publishing ------------------------------------------------------

    def _apply(self, commands):
        for robot, command in commands.items():
            if command is None:
                self.plant.brake(robot)
            elif isinstance(command, conv.EffortCommand):
                self.plant.set_effort(robot, command.drive_torque, command.steering_torque)
            else:
                self.plant.set_drive(robot, command.speed, command.steering_angle)

    def _warn_of_close_pairs(self, pairs) -> None:
        """Once per approach: robots simulated in different worlds (physics_workers,
        physics_ahead) near enough to touch pass through each other instead."""
        s = self.settings
        option = (f'physics_ahead {s.physics_ahead}' if s.physics_ahead
                  else f'physics_workers {s.physics_workers}')
        for a, b in set(pairs) - self._close_pairs:
            self.get_logger().warning(
                f'{a} and {b} are within reach of each other at t = '
                f'{self._step_index * self._period_ns * 1e-9:.3f} s, but {option} simulates '
                f'them in different worlds: they cannot collide (set {option.split()[0]} to 0 '
                f'to simulate every contact)')
        self._close_pairs = set(pairs)

    def _step(self):
        """One control period of physics; finishes the run once `duration` is reached."""
        try:
            self.plant.step()
        except RuntimeError as err:       # a physics worker died or hung: the run cannot go on
            self.get_logger().error(
                f'the physics failed stepping from t = '
                f'{self._step_index * self._period_ns * 1e-9:.3f} s: {err}; ending the run')
            raise
        self._step_index += 1
        self._stats.count_step()
        self._warn_of_close_pairs(getattr(self.plant, 'close_pairs', ()))
        if self._duration_ns and self._step_index * self._period_ns >= self._duration_ns:
            self._publish_state()
            if self.settings.mode == 'lockstep':
                # Wait (policy wait: bounded by stall_timeout; hold/stop: lockstep_timeout)
                # for the commands answering the last state, so the nodes' outputs for
                # it exist before the plant exits.
                self._phase.begin_final_wait()
                self._open_gate()
            else:
                self._finish()

    def _start_gui(self):
        """The window's view, and the virtual robots' poses it draws (read only here:
        nothing the plant does depends on them)."""
        from sim_bridge.physics.gui_view import GuiMirror
        from sim_bridge.physics.plant_sim import PlantSim
        s = self.settings
        leader = s.gui_leader or self.robots[0]
        if leader not in self.robots:
            raise plant_config.ConfigError('gui.leader', f'{leader!r} is not one of robots '
                                           f'{self.robots}')
        try:     # the window's own copy of the world, never stepped
            view = PlantSim(self.config.world, self.config.robots,
                            control_period=s.control_period,
                            physics_substeps=s.physics_substeps, gui=True)
        except RuntimeError as err:
            raise plant_config.ConfigError('gui.enabled', str(err)) from None
        self._gui = GuiMirror(view, self.robots, s.gui_follow, leader)
        self._virtual = {}
        for name in self.robots:
            self.create_subscription(Odometry, f'/{name}/virtual_odom',
                                     lambda msg, n=name: self._on_virtual(n, msg), STATE_QOS)
        self.get_logger().info(f'gui: window open, camera follows {s.gui_follow} '
                               f'(leader {leader}; keys c / l switch)')

    def _on_virtual(self, robot, msg):
        pose = msg.pose.pose
        self._virtual[robot] = (pose.position.x, pose.position.y,
                                yaw_from_quaternion(pose.orientation))

    def _advance(self):
        self._step()
        if not self._phase.finished:
            self._publish_state()

    def _publish_state(self):
        stamp_ns = self._step_index * self._period_ns
        if self._step_index == 0:
            self._stats.start(time.monotonic())  # the run's wall time counts from t = 0 out
        stamp = conv.ns_to_time(stamp_ns)
        self._clock_pub.publish(ClockMsg(clock=stamp))
        states = {}
        noise = self.config.uncertainty
        realtime = self.settings.mode == 'realtime'
        sent_ns = {}     # real time: when each robot's joint_states and odom were out [ns wall]
        for index, robot in enumerate(self.robots):     # the chains' inputs first
            state = self.plant.state(robot)
            states[robot] = state
            measured = measured_state(noise, index, self._step_index, state)
            self._joint_pub[robot].publish(conv.joint_state_from_state(measured, stamp_ns))
            self._odom_pub[robot].publish(conv.odometry_from_state(robot, measured, stamp_ns))
            if realtime:
                sent_ns[robot] = time.monotonic_ns()
        if realtime:
            self._answers.states_sent(stamp_ns, sent_ns)
        for robot, state in states.items():             # then what bags and tools read
            load_mass = float(state.load_mass)
            self._load_out[robot].publish(load_mass)
            if self._truth_every and self._step_index % self._truth_every == 0:
                self._truth_out[robot].publish((robot, load_mass, stamp))
        if self._marker_every and self._step_index % self._marker_every == 0:
            self._marker_pub.publish(self._markers(states, stamp))
        if self._gui is not None and self._step_index % GUI_EVERY == 0:
            self._gui.update(self.plant, states, self._virtual)

    def _model_truth(self, snapshot):
        """/<robot>/model_truth from (robot, load [kg], stamp): the true eq. 12 coefficients
        of both axes at that load (physics.model_truth), one status per axis as the inner
        loop's cm_state."""
        robot, load_mass, stamp = snapshot
        models = model_truth.axis_models(
            self.config.robot_params, load_mass, self._actuator[robot],
            self.settings.control_period, self.settings.physics_substeps,
            self.plant.drive_gains(robot))
        msg = DiagnosticArray()
        msg.header.stamp = stamp
        for axis, model in models.items():
            msg.status.append(DiagnosticStatus(
                level=DiagnosticStatus.OK, name=f'{robot}/model_truth/{axis}',
                hardware_id=robot, message=f'{self._actuator[robot]} input',
                values=[KeyValue(key=k, value=repr(float(v)))
                        for k, v in model.as_dict().items()]
                + [KeyValue(key='load_kg', value=repr(load_mass))]))
        return msg

    def _markers(self, states, stamp):
        """Robot bodies (chassis boxes) with name labels, canyon walls, friction patches."""
        p = self.config.robot_params
        out = MarkerArray()

        def box(mid, xyz, yaw_or_quat, scale, rgba, kind=Marker.CUBE):
            m = Marker(ns='plant', id=mid, type=kind, action=Marker.ADD)
            m.header.stamp = stamp
            m.header.frame_id = conv.WORLD_FRAME
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in xyz)
            q = (conv.quaternion_from_rpy(0.0, 0.0, yaw_or_quat)
                 if isinstance(yaw_or_quat, float) else yaw_or_quat)
            m.pose.orientation.x, m.pose.orientation.y = q[0], q[1]
            m.pose.orientation.z, m.pose.orientation.w = q[2], q[3]
            m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
            m.color.r, m.color.g, m.color.b, m.color.a = rgba
            out.markers.append(m)
            return m

        ahead = 0.5 * p.wheelbase_m     # chassis centre ahead of the rear axle [m]
        for index, robot in enumerate(self.robots):
            st = states[robot]
            centre = (st.x + ahead * math.cos(st.yaw), st.y + ahead * math.sin(st.yaw),
                      st.z + p.chassis_above_axle_m)
            box(2 * index, centre, conv.quaternion_from_rpy(st.roll, st.pitch, st.yaw),
                (p.chassis_length_m, p.chassis_width_m, p.chassis_height_m), (0.8, 0.5, 0.1, 1.0))
            label = box(2 * index + 1, (centre[0], centre[1], centre[2] + p.chassis_height_m),
                        0.0, (0.0, 0.0, 0.8), (1.0, 1.0, 1.0, 1.0), Marker.TEXT_VIEW_FACING)
            label.text = robot
        mid = 2 * len(self.robots)
        world = self.config.world
        if world.canyon is not None:
            for centre, half, yaw in world.canyon.wall_boxes(ground_depth_m=0.0):
                box(mid, centre, float(yaw), [2.0 * h for h in half], (0.5, 0.45, 0.4, 0.8))
                mid += 1
        for patch in world.friction_patches:
            box(mid, (patch.centre_xy[0], patch.centre_xy[1], 0.01), float(patch.yaw_rad),
                (patch.size_xy[0], patch.size_xy[1], 0.02), (0.2, 0.4, 0.9, 0.5))
            mid += 1
        return out

    def _on_progress(self):
        # In a composed process the EventsExecutor sometimes calls this wall-clock timer
        # at every step for a while (seen: 52 times in 0.6 s, cause not found): one line
        # per period, whatever the executor does.
        now = time.monotonic()
        if now - self._last_progress < 0.5 * self.settings.progress_period:
            return
        self._last_progress = now
        self.get_logger().info(f'progress: {self._stats.format(now)}{self._answers_text()}')

    def _answers_text(self):
        """Real time: '; ' and the answer timing line, once it counts; else ''."""
        text = self._answers.format()
        return f'; {text}' if text else ''

    def run_report(self):
        """The run's lockstep record (lockstep.RunReport)."""
        return lockstep.RunReport(
            mode=self.settings.mode, policy=self._gate.policy, steps=self._step_index,
            late_steps=list(self._gate.late_steps), outcome=self._phase.outcome,
            stall=self._phase.stall, robots=tuple(self.robots), timing=self.timing())

    def timing(self):
        """Start-up [s wall] (plant created -> t = 0 out), then the stepping: sim time [s],
        wall time [s], real-time factor; in real time also the late ticks and the longest
        gap between ticks [s] (for the summary and benchmarks)."""
        s = self._stats.summary(time.monotonic())
        return {'startup_s': self._stats.startup_s or 0.0, 'sim_time_s': s['sim_time_s'],
                'wall_s': s['wall_s'], 'real_time_factor': s['real_time_factor'],
                **self._stats.tick_figures(),
                **{f'answers.{k}': v for k, v in self._answers.figures().items()}}

    def summary(self):
        """Run figures for the log: stats, per robot late steps / refused commands, and
        whether the run was fully lockstep."""
        faults = ', '.join(f'{r}: {self._late[r]} late, {self._refused[r]} refused'
                           for r in self.robots)
        again = (f'; {self._republished} waited-for state(s) published again'
                 if self._republished else '')
        return (f'{self._stats.format(time.monotonic())}{self._answers_text()} ({faults}); '
                f'{self.run_report().describe()}{again}')

    def publish_run_report(self):
        """Publish /plant/run_report (latched): once at the end of the run."""
        report = self.run_report()
        if report.outcome == 'stalled':
            level = DiagnosticStatus.ERROR
        elif report.fully_lockstep and report.outcome == 'completed':
            level = DiagnosticStatus.OK
        else:
            level = DiagnosticStatus.WARN
        status = DiagnosticStatus(level=level, name='plant: lockstep', hardware_id='plant',
                                  message=report.describe(),
                                  values=[KeyValue(key=k, value=v)
                                          for k, v in report.to_key_values()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = conv.ns_to_time(self._step_index * self._period_ns)
        self._report_pub.publish(msg)

    def wait_for_report_delivery(self, timeout_s=REPORT_ACK_TIMEOUT_S):
        """Before exiting: until every reader of /plant/run_report acknowledged it."""
        from rclpy.duration import Duration
        try:
            return self._report_pub.wait_for_all_acked(
                Duration(nanoseconds=round(timeout_s * 1e9)))
        except Exception:       # an rmw without the call: nothing to wait for
            return False

    def _end(self, code):
        """The run has finished (the phase says how): exit code, no more waits, report."""
        self.exit_code = code
        if self._wait_timer is not None:
            self._wait_timer.cancel()
        self.publish_run_report()

    def _finish(self):
        self._phase.finish('completed')
        self._end(0)
        self.get_logger().info(f'duration {self.settings.duration} s reached: {self.summary()}')
        self._release_gc()

    def _release_gc(self):
        line = self._gc_hold.release()
        if line is not None:
            self.get_logger().info(line)

    @property
    def finished(self):
        return self._phase.finished

    exit_limit_s = EXIT_LIMIT_S     # formation_base.node_main bounds the way out with it

    def on_stop(self, reason):
        """Called once when spinning ends: a signal stops the run with a report and a
        summary; either way the run report is delivered before the plant exits."""
        if reason.startswith('signal'):
            if not self.finished:
                self._phase.finish('interrupted')
                self.publish_run_report()
            self.get_logger().info(f'{reason}: shutting down; {self.summary()}')
        self._release_gc()
        self.wait_for_report_delivery()

    def close(self):
        """Release the physics and the window, the garbage collector as it was
        (idempotent)."""
        hold = getattr(self, '_gc_hold', None)
        if hold is not None:
            hold.release()
        plant, self.plant = getattr(self, 'plant', None), None
        if plant is not None:
            plant.close()
        gui, self._gui = getattr(self, '_gui', None), None
        if gui is not None:
            gui.close()


def _fire_in(timer, period_ns: int) -> None:
    """(Re)start a steady timer of the plant's so that it next fires ``period_ns`` from
    now (its callback cancels it, or sets it again, when it should not repeat)."""
    if timer.timer_period_ns != period_ns:
        timer.timer_period_ns = period_ns
    timer.reset()


def main(args=None):
    """Console script `plant`: 0 on duration reached, Ctrl-C, SIGTERM or external shutdown;
    2 on an invalid configuration; 3 when lockstep stalled (stall_timeout)."""
    return run_node(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
