"""virtual_robot: a follower's reference, placed by the formation parameters (eq. 1).

Runs in the follower's namespace (``/r2``). For each odometry message of its leader
(``/<leader>/odom``, stamped t_k) it publishes ``virtual_odom`` stamped t_k.

The formation is this node's parameters ``leader``, ``rho`` [m] and ``phi`` [rad], changed
through the standard parameter services (``set_parameters`` or, for several at once,
``set_parameters_atomically``). A change that would break the formation is refused with a
reason and changes nothing: non-finite or non-positive rho, an unknown leader, the robot
itself as leader, or a leader cycle. Cycles are detectable because every virtual_robot
publishes its current leader, latched, on ``/<robot>/formation_leader``.

In a chain (the leader is itself a follower, one of ``followers``) ``chain_reference``
says what the reference is built from (formation_kinematics.chain): the leader's
odometry (``odom``, as for a head leader), its reference ``/<leader>/virtual_odom``
placed by eq. 1 (``reference``) or followed along its path (``path``; ``smooth_path``
averages that path over ``path_smoothing_m`` of arc length, the default), or the
leader's measured path (``odom_path``). A follower of a head leader is not affected.

Every step the reference is checked against what a car can do
(formation_kinematics.feasibility): when it is not drivable (it would need reversing,
a turn tighter than the steering allows, more than ``max_speed``) the node warns, naming
the robot, the simulation time and the reason (at most once per reason every
``FEASIBILITY_WARN_PERIOD_S`` of simulated time), and publishes the flag, latched, on
``formation_feasibility`` whenever it changes.
"""
from __future__ import annotations

import math
import sys
from typing import Dict, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from formation_base.in_process import FormationNode
from std_msgs.msg import Header, String

from formation_base.planar import wrap_angle
from formation_base.input_checks import (RefusalLog, odometry_problem, robot_name_problem,
                                         stamp_problem)
from formation_base.interfaces import WORLD_FRAME, base_frame, virtual_frame
from formation_base.messages import odometry_from_planar_state, planar_state_from_odometry
from formation_base.node_main import run_node
from formation_base.parameters import ParameterSpec
from formation_base.qos import LATCHED_QOS, OUTPUT_QOS, STATE_QOS
from formation_base.ros_parameters import DeclaredParameters
from formation_base.stamps import LastAnswer, stamp_to_ns
from formation_kinematics.chain import (CHAIN_REFERENCES, DEFAULT_SMOOTHING_M, FOLLOWS_PATH,
                                        READS_LEADER_REFERENCE, PathFollowingVirtualRobot)
from formation_kinematics.feasibility import CarLimits, virtual_robot_feasibility
from formation_kinematics.virtual_robot import make_virtual_robot

VARIANTS = ('paper', 'exact')
DEFAULT_CHAIN_REFERENCE = 'smooth_path'
FEASIBILITY_WARN_PERIOD_S = 5.0   # [s of simulated time] per reason


def feasibility_status(robot: str, t: float, feasible: bool, codes, reason: str,
                       leader: str, rho: float, phi: float) -> DiagnosticStatus:
    """The formation_feasibility status: level OK when the reference is drivable, WARN
    with the reason when not (docs/interfaces.md)."""
    values = {'feasible': 'true' if feasible else 'false', 'reasons': ','.join(codes),
              't': repr(float(t)), 'leader': leader, 'rho': repr(float(rho)),
              'phi': repr(float(phi))}
    return DiagnosticStatus(
        level=DiagnosticStatus.OK if feasible else DiagnosticStatus.WARN,
        name=f'{robot}/formation_feasibility', hardware_id=robot, message=reason,
        values=[KeyValue(key=k, value=v) for k, v in values.items()])


def find_leader_cycle(robot: str, new_leader: str, leaders: Dict[str, str]) -> Optional[list]:
    """The chain robot -> new_leader -> ... if it comes back to ``robot``, else None.

    ``leaders`` maps each follower to its current leader (robots without an entry lead
    no one, e.g. the formation leader).
    """
    chain = [robot, new_leader]
    seen = {robot}
    current = new_leader
    while current in leaders:
        if current in seen:
            return chain
        seen.add(current)
        current = leaders[current]
        chain.append(current)
        if current == robot:
            return chain
    return None


class VirtualRobotNode(FormationNode):

    def __init__(self, **node_kwargs):
        super().__init__('virtual_robot', **node_kwargs)
        self.robot = self.get_namespace().strip('/')
        self._known_leaders: Dict[str, str] = {}
        self._leader_subs = {}
        self.params = DeclaredParameters(self, [
            ParameterSpec('robots', ['r1', 'r2'],
                          'names of all robots of the formation (a leader must be one of them)',
                          read_only=True),
            ParameterSpec('leader', 'r1', 'robot whose odometry this follower keeps formation '
                          'with'),
            ParameterSpec('rho', 5.0, 'formation distance to the leader [m]', range=(0.1, 200.0)),
            ParameterSpec('phi', 0.0, 'formation bearing from the leader [rad]; 0 = behind, '
                          '-pi/2 = to the left, +pi/2 = to the right (wrapped to (-pi, pi])',
                          range=(-2.0 * math.pi, 2.0 * math.pi)),
            ParameterSpec('variant', 'exact', 'virtual robot: "paper" is eq. 1 as printed, '
                          '"exact" differentiates the offset point', choices=VARIANTS,
                          read_only=True),
            ParameterSpec('max_rho_rate', 1.0, 'exact variant: rate limit of a formation '
                          'switch in rho [m/s]', range=(1e-3, 100.0), read_only=True),
            ParameterSpec('max_phi_rate', 0.2, 'exact variant: rate limit of a formation '
                          'switch in phi [rad/s]', range=(1e-3, 100.0), read_only=True),
            ParameterSpec('chain_reference', DEFAULT_CHAIN_REFERENCE,
                          'in a chain (the leader is itself a follower): the reference is '
                          'built from the leader\'s odometry ("odom"), its reference placed '
                          'by eq. 1 ("reference"), its reference\'s path at an arc-length '
                          'delay ("path"; "smooth_path" averaged over path_smoothing_m), '
                          'or its measured path ("odom_path")',
                          choices=CHAIN_REFERENCES, read_only=True),
            ParameterSpec('path_smoothing_m', DEFAULT_SMOOTHING_M, 'smooth_path: the '
                          'arc-length window the leader\'s path is averaged over [m]',
                          range=(0.01, 20.0), read_only=True),
            ParameterSpec('head_reference', 'odom',
                          'for a follower of a head leader (a robot with a leader planner): '
                          'the same choices as chain_reference; "odom" is eq. 1 on its '
                          'odometry as in the paper, "path" follows its planned path',
                          choices=CHAIN_REFERENCES, read_only=True),
            ParameterSpec('followers', [], 'the robots that follow another (have a '
                          'virtual_robot; the launcher sets it from the scenario); empty: '
                          'those heard on /<robot>/formation_leader', kind='string_array',
                          read_only=True, check=self._check_followers),
            ParameterSpec('wheelbase', 1.9, 'feasibility check: wheelbase of the follower '
                          '[m]', range=(0.1, 20.0), read_only=True),
            ParameterSpec('max_steering_angle', 0.6, 'feasibility check: steering limit of '
                          'the follower [rad]', range=(0.01, 1.5), read_only=True),
            ParameterSpec('max_speed', 6.0, 'feasibility check: top speed of the follower '
                          '[m/s]', range=(0.01, 100.0), read_only=True),
        ], on_change=self._check_formation, on_applied=self._apply_formation)
        p = self.params
        self.limits = CarLimits(p['wheelbase'], p['max_steering_angle'], p['max_speed'])
        self._chain_kind: Optional[str] = None
        self.virtual = None
        self._feasible_state = None           # (feasible, codes) last published
        self._warned_at: Dict[str, float] = {}
        self._last_stamp_ns: Optional[int] = None
        self._answer = LastAnswer()
        self.refusals = RefusalLog(self.get_logger().warn)
        self.pub = self.create_publisher(Odometry, 'virtual_odom', OUTPUT_QOS)
        self.leader_pub = self.create_publisher(String, 'formation_leader', LATCHED_QOS)
        self.feasibility_pub = self.create_publisher(DiagnosticArray, 'formation_feasibility',
                                                     LATCHED_QOS)
        for other in p['robots']:
            if other != self.robot:
                self.create_subscription(String, f'/{other}/formation_leader',
                                         lambda msg, r=other: self._on_peer_leader(r, msg),
                                         LATCHED_QOS)
        self._subscribe_leader(p['leader'])
        source = '' if self._chain_kind == 'odom' else f', built on: {self._chain_kind}'
        self.get_logger().info(
            f"{self.robot} follows {p['leader']} at rho={p['rho']:.3f} m, "
            f"phi={math.degrees(wrap_angle(p['phi'])):.1f} deg ({p['variant']} virtual robot"
            f"{source})")

    # -- chains ----------------------------------------------------------------------
    def _check_followers(self, value) -> Optional[str]:
        robots = self.get_parameter('robots').value if self.has_parameter('robots') else None
        unknown = [r for r in value if robots is not None and r not in robots]
        if unknown:
            return f"unknown robot(s) {', '.join(unknown)}; the formation has " \
                   f"{', '.join(robots)}"
        return None

    def _leader_is_follower(self, leader: str) -> bool:
        followers = self.params['followers']
        return leader in followers if followers else leader in self._known_leaders

    def chain_kind(self, leader: str) -> str:
        """What the reference is built from for this leader: the chain_reference option
        for a follower, else head_reference ('odom' unless set)."""
        return self.params['chain_reference' if self._leader_is_follower(leader)
                           else 'head_reference']

    def _make_virtual(self, kind: str):
        p = self.params
        rho, phi = p['rho'], wrap_angle(p['phi'])
        if FOLLOWS_PATH[kind]:
            return PathFollowingVirtualRobot(
                rho, phi, p['max_rho_rate'], p['max_phi_rate'],
                smoothing_m=p['path_smoothing_m'] if kind == 'smooth_path' else 0.0)
        if kind == 'reference':   # a reference is smooth: the exact variant
            return make_virtual_robot('exact', rho, phi, max_rho_rate=p['max_rho_rate'],
                                      max_phi_rate=p['max_phi_rate'])
        return make_virtual_robot(
            p['variant'], rho, phi,
            **({'max_rho_rate': p['max_rho_rate'], 'max_phi_rate': p['max_phi_rate']}
               if p['variant'] == 'exact' else {}))

    # -- formation parameters ------------------------------------------------------
    def _check_formation(self, values) -> Optional[str]:
        leader = values['leader']
        if leader == self.robot:
            return f'leader: {self.robot} cannot follow itself'
        if leader not in values['robots']:
            return (f"leader: unknown robot {leader!r}; the formation has "
                    f"{', '.join(values['robots'])}")
        cycle = find_leader_cycle(self.robot, leader, self._known_leaders)
        if cycle:
            return f"leader: {leader!r} would make a leader cycle {' -> '.join(cycle)}"
        return None

    def _apply_formation(self, changes) -> None:
        p = self.params
        if 'rho' in changes or 'phi' in changes:
            self.virtual.set_formation(p['rho'], wrap_angle(p['phi']))
        if 'leader' in changes and changes['leader'] != self._following:
            # A new leader's state is unrelated to the old one's: drop the rate history
            # (this also completes a running rho/phi transition at once).
            if self.chain_kind(p['leader']) == self._chain_kind:
                self.virtual.reset()
            self._subscribe_leader(p['leader'])
        self.get_logger().info(
            f"formation changed: {self.robot} follows {p['leader']} at rho={p['rho']:.3f} m, "
            f"phi={math.degrees(wrap_angle(p['phi'])):.1f} deg")

    def _on_peer_leader(self, robot: str, msg: String) -> None:
        problem = robot_name_problem(msg.data, self.params['robots'], robot)
        if problem:   # refused: the known leaders (for the cycle check) unchanged
            self.refusals.refuse(f'/{robot}/formation_leader', problem)
            return
        self._known_leaders[robot] = msg.data
        if (not self.params['followers'] and robot == self._following
                and self.chain_kind(robot) != self._chain_kind):
            self._subscribe_leader(robot)     # learned that the leader is a follower

    def _subscribe_leader(self, leader: str) -> None:
        self._following = leader
        kind = self.chain_kind(leader)
        if kind != self._chain_kind or self.virtual is None:
            self.virtual = self._make_virtual(kind)
        self._chain_kind = kind
        for sub in self._leader_subs.values():
            self.destroy_subscription(sub)
        # The leader's odometry is always read (the node graph's link); in a chain whose
        # option feeds the leader's reference forward, the reference answers the step.
        self._leader_subs = {'odom': self.create_subscription(
            Odometry, f'/{leader}/odom', self._on_leader_odom, STATE_QOS)}
        if READS_LEADER_REFERENCE[kind]:
            self._leader_subs['reference'] = self.create_subscription(
                Odometry, f'/{leader}/virtual_odom', self._on_leader_reference, STATE_QOS)
        self.leader_pub.publish(String(data=leader))

    # -- the step --------------------------------------------------------------------
    def _on_leader_odom(self, msg: Odometry) -> None:
        if READS_LEADER_REFERENCE[self._chain_kind]:
            return    # the leader's reference answers the step
        self._step(msg, f'/{self._following}/odom', base_frame(self._following))

    def _on_leader_reference(self, msg: Odometry) -> None:
        if not READS_LEADER_REFERENCE[self._chain_kind]:
            return
        self._step(msg, f'/{self._following}/virtual_odom', virtual_frame(self._following))

    def _step(self, msg: Odometry, topic: str, child_frame: str) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        problem = (odometry_problem(msg, WORLD_FRAME, child_frame)
                   or stamp_problem(stamp_ns, self.get_clock().now().nanoseconds,
                                    self._last_stamp_ns))
        if problem:   # refused: not answered, the virtual robot's state unchanged
            self.refusals.refuse(topic, problem)
            return
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            self._answer.resend(stamp_ns)   # one output per stamp, the same one if repeated
            return
        self._last_stamp_ns = stamp_ns
        leader = planar_state_from_odometry(msg)
        state = self.virtual.update(leader, stamp_ns * 1e-9)
        self._answer.publish(stamp_ns, (self.pub, odometry_from_planar_state(
            state, msg.header.stamp, WORLD_FRAME, virtual_frame(self.robot))))
        self._check_feasibility(state, leader, stamp_ns * 1e-9, msg.header.stamp)

    def _check_feasibility(self, state, leader, t: float, stamp) -> None:
        rho, phi = self.virtual.rho, self.virtual.phi
        result = virtual_robot_feasibility(state, leader, self.limits, rho, phi)
        now = (result.feasible, result.codes)
        if now != self._feasible_state:
            self._feasible_state = now
            status = feasibility_status(self.robot, t, result.feasible, result.codes,
                                        result.reason, self._following, rho, phi)
            self.feasibility_pub.publish(DiagnosticArray(header=Header(
                stamp=stamp, frame_id=''), status=[status]))
            if result.feasible and self._warned_at:
                self.get_logger().info(f'{self.robot} at t = {t:.2f} s: the formation is '
                                       'feasible again')
        for code, reason in zip(result.codes, result.reasons):
            last = self._warned_at.get(code)
            if last is None or t - last >= FEASIBILITY_WARN_PERIOD_S or t < last:
                self._warned_at[code] = t
                self.get_logger().warn(
                    f'{self.robot} at t = {t:.2f} s: formation infeasible ({code}): '
                    f'following {self._following} at rho = {rho:.2f} m, phi = '
                    f'{math.degrees(phi):.1f} deg: {reason}')


def main(args=None):
    sys.exit(run_node(VirtualRobotNode, args))


if __name__ == '__main__':
    main()
