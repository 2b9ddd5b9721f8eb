"""kinematic_controller: the Lyapunov outer loop (eqs. 3 and 5) of one robot.

Runs in the robot's namespace. Once both ``odom`` and ``virtual_odom`` stamped t_k are
in, it publishes ``cmd_vel`` (desired v and yaw rate, stamped t_k) and
``formation_error`` (x_e, y_e, theta_e of eq. 3 in a Vector3Stamped, stamped t_k).
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from formation_base.in_process import FormationNode

from formation_kinematics.controller import KinematicGains, formation_error, kinematic_control
from formation_base.input_checks import RefusalLog, odometry_problem, stamp_problem
from formation_base.interfaces import WORLD_FRAME, base_frame, virtual_frame
from formation_base.messages import planar_state_from_odometry
from formation_base.node_main import run_node
from formation_base.parameters import ParameterSpec
from formation_base.qos import OUTPUT_QOS, STATE_QOS
from formation_base.ros_parameters import DeclaredParameters
from formation_base.stamps import LastAnswer, StampPairer, stamp_to_ns


class KinematicControllerNode(FormationNode):

    def __init__(self, **node_kwargs):
        super().__init__('kinematic_controller', **node_kwargs)
        self.params = DeclaredParameters(self, [
            ParameterSpec('k1', 1.0, 'gain on the longitudinal error x_e [1/s] (eq. 5)',
                          range=(1e-6, 100.0)),
            ParameterSpec('k2', 0.5, 'gain on the lateral error y_e [1/m^2] (eq. 5)',
                          range=(1e-6, 100.0)),
            ParameterSpec('k3', 1.0, 'gain on the heading error theta_e [1/s] (eq. 5)',
                          range=(1e-6, 100.0)),
            ParameterSpec('max_speed', 6.0, 'forward speed command limit [m/s]; while it '
                          'clips, eq. 8 no longer holds exactly', range=(0.1, 50.0)),
            ParameterSpec('max_reverse_speed', 1.0, 'reverse speed command limit [m/s]',
                          range=(0.0, 50.0)),
        ], on_change=self._check_gains, on_applied=self._apply_gains)
        self.gains = self._gains_from(self.params.values)
        self.pairer = StampPairer(('odom', 'virtual_odom'))
        robot = self.get_namespace().strip('/')
        self._frames = {'odom': base_frame(robot), 'virtual_odom': virtual_frame(robot)}
        self._topics = {name: self.resolve_topic_name(name) for name in self._frames}
        self.refusals = RefusalLog(self.get_logger().warn)
        self._answer = LastAnswer()
        self.cmd_pub = self.create_publisher(TwistStamped, 'cmd_vel', OUTPUT_QOS)
        self.error_pub = self.create_publisher(Vector3Stamped, 'formation_error',
                                               OUTPUT_QOS)
        self.create_subscription(Odometry, 'odom', lambda m: self._on_input('odom', m),
                                 STATE_QOS)
        self.create_subscription(Odometry, 'virtual_odom',
                                 lambda m: self._on_input('virtual_odom', m), STATE_QOS)

    @staticmethod
    def _gains_from(values) -> KinematicGains:
        return KinematicGains(values['k1'], values['k2'], values['k3'])

    def _check_gains(self, values):
        try:
            self._gains_from(values)
        except ValueError as exc:
            return str(exc)
        return None

    def _apply_gains(self, _changes) -> None:
        self.gains = self._gains_from(self.params.values)
        self.get_logger().info(f'gains now k1={self.gains.k1:g}, k2={self.gains.k2:g}, '
                               f'k3={self.gains.k3:g}')

    def _on_input(self, name: str, msg: Odometry) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        problem = (odometry_problem(msg, WORLD_FRAME, self._frames[name])
                   or stamp_problem(stamp_ns, self.get_clock().now().nanoseconds,
                                    self.pairer.last_completed_ns))
        if problem:   # refused: nothing paired, nothing answered, nothing changes
            self.refusals.refuse(self._topics[name], problem)
            return
        if self._answer.resend(stamp_ns):   # a repeated input: the same answer again
            return
        ready = self.pairer.add(name, stamp_ns, msg)
        if ready is not None:
            self._step(stamp_ns, ready['odom'], ready['virtual_odom'])

    def _step(self, stamp_ns: int, odom: Odometry, virtual_odom: Odometry) -> None:
        robot = planar_state_from_odometry(odom)
        virtual = planar_state_from_odometry(virtual_odom)
        error = formation_error(robot, virtual)
        v, omega = kinematic_control(error, virtual.v, virtual.omega, self.gains)
        v = min(max(v, -self.params['max_reverse_speed']), self.params['max_speed'])
        cmd = TwistStamped()
        cmd.header.stamp = odom.header.stamp
        cmd.header.frame_id = odom.child_frame_id
        cmd.twist.linear.x = float(v)
        cmd.twist.angular.z = float(omega)
        err = Vector3Stamped()
        err.header.stamp = odom.header.stamp
        err.header.frame_id = odom.child_frame_id
        err.vector.x, err.vector.y, err.vector.z = (float(e) for e in error)
        self._answer.publish(stamp_ns, (self.cmd_pub, cmd),
                             (self.error_pub, err))


def main(args=None):
    sys.exit(run_node(KinematicControllerNode, args))


if __name__ == '__main__':
    main()
