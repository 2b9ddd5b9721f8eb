"""virtual_robot: a follower's reference, placed by the formation parameters (eq. 1).

Runs in the follower's namespace (``/r2``). For each odometry message of its leader
(``/<leader>/odom``, stamped t_k) it publishes ``virtual_odom`` stamped t_k.

The formation is this node's parameters ``leader``, ``rho`` [m] and ``phi`` [rad], changed
through the standard parameter services (``set_parameters`` or, for several at once,
``set_parameters_atomically``). A change that would break the formation is refused with a
reason and changes nothing: non-finite or non-positive rho, an unknown leader, the robot
itself as leader, or a leader cycle. Cycles are detectable because every virtual_robot
publishes its current leader, latched, on ``/<robot>/formation_leader``.
"""
from __future__ import annotations

import math
import sys
from typing import Dict, Optional

from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import String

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
from formation_kinematics.virtual_robot import make_virtual_robot

VARIANTS = ('paper', 'exact')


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


class VirtualRobotNode(Node):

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
        ], on_change=self._check_formation, on_applied=self._apply_formation)
        p = self.params
        self.virtual = make_virtual_robot(
            p['variant'], p['rho'], wrap_angle(p['phi']),
            **({'max_rho_rate': p['max_rho_rate'], 'max_phi_rate': p['max_phi_rate']}
               if p['variant'] == 'exact' else {}))
        self._last_stamp_ns: Optional[int] = None
        self._answer = LastAnswer()
        self.refusals = RefusalLog(self.get_logger().warn)
        self.pub = self.create_publisher(Odometry, 'virtual_odom', OUTPUT_QOS)
        self.leader_pub = self.create_publisher(String, 'formation_leader', LATCHED_QOS)
        for other in p['robots']:
            if other != self.robot:
                self.create_subscription(String, f'/{other}/formation_leader',
                                         lambda msg, r=other: self._on_peer_leader(r, msg),
                                         LATCHED_QOS)
        self._subscribe_leader(p['leader'])
        self.get_logger().info(
            f"{self.robot} follows {p['leader']} at rho={p['rho']:.3f} m, "
            f"phi={math.degrees(wrap_angle(p['phi'])):.1f} deg ({p['variant']} virtual robot)")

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

    def _subscribe_leader(self, leader: str) -> None:
        self._following = leader
        for sub in self._leader_subs.values():
            self.destroy_subscription(sub)
        self._leader_subs = {leader: self.create_subscription(
            Odometry, f'/{leader}/odom', self._on_leader_odom, STATE_QOS)}
        self.leader_pub.publish(String(data=leader))

    # -- the step --------------------------------------------------------------------
    def _on_leader_odom(self, msg: Odometry) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        problem = (odometry_problem(msg, WORLD_FRAME, base_frame(self._following))
                   or stamp_problem(stamp_ns, self.get_clock().now().nanoseconds,
                                    self._last_stamp_ns))
        if problem:   # refused: not answered, the virtual robot's state unchanged
            self.refusals.refuse(f'/{self._following}/odom', problem)
            return
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            self._answer.resend(stamp_ns)   # one output per stamp, the same one if repeated
            return
        self._last_stamp_ns = stamp_ns
        state = self.virtual.update(planar_state_from_odometry(msg), stamp_ns * 1e-9)
        self._answer.publish(stamp_ns, (self.pub, odometry_from_planar_state(
            state, msg.header.stamp, WORLD_FRAME, virtual_frame(self.robot))))


def main(args=None):
    sys.exit(run_node(VirtualRobotNode, args))


if __name__ == '__main__':
    main()
