"""inner_loop: the dynamics loop of one robot (paper figs. 2 and 3), two SISO axes.

Runs in the robot's namespace. Once ``cmd_vel`` (desired v, yaw rate), ``joint_states``
(rear-wheel speed, steering angle) and, with ``speed_measurement: odom`` (the default),
``odom`` (forward speed) stamped t_k are in, it turns the yaw
rate into a steering angle (the one place this happens), runs the speed and steering
axes and publishes, stamped t_k:

| mode              | paper       | output                                          |
|-------------------|-------------|-------------------------------------------------|
| ``cm_dynamics``   | fig. 2      | ``cmd_effort``: drive and steering torques      |
| ``pid``           | sim. 1 base | ``cmd_effort``: same, from PID loops            |
| ``cm_compensation``| fig. 3     | ``cmd_drive``: command + characteristic-model correction |
| ``passthrough``   | sim. 2 base | ``cmd_drive``: the command as is                |

and ``cm_state`` (reference, measurement, e, s, u and the identified f1, f2, g0 of each
axis) for bags and plots. Every axis parameter of cm_dynamics' defaults can be overridden
as ``speed.<name>`` / ``steering.<name>``.
"""
from __future__ import annotations

import sys
from typing import Dict, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from formation_base.in_process import FormationNode, after_chains
from sensor_msgs.msg import JointState

from cm_dynamics.axis_controller import default_axis_config, make_axis_controller
from cm_dynamics.defaults import DEFAULT_PERIOD, ROBOT
from formation_base.input_checks import (RefusalLog, joint_state_problem, odometry_problem,
                                         stamp_problem, twist_stamped_problem)
from formation_base.interfaces import (ACTUATOR_FOR_MODE, AXES, CM_LAWS, CM_STATE_KEYS,
                                       INNER_LOOP_MODES, JOINT_NAMES,
                                       PASSTHROUGH_STATE_KEYS, WORLD_FRAME, base_frame)
from formation_base.node_main import run_node
from formation_base.parameters import ConfigError, ParameterSpec
from formation_base.lazy_output import LazyOutput
from formation_base.qos import OUTPUT_DEPTH, OUTPUT_QOS, STATE_QOS
from formation_base.ros_parameters import DeclaredParameters
from formation_base.stamps import LastAnswer, StampPairer, period_to_ns, stamp_to_ns
from formation_kinematics.steering import steering_angle_from_yaw_rate

# mode -> (controller kind per axis or None for pass-through, axis config family); the
# output (cmd_effort or cmd_drive) is the mode's plant actuator (formation_base.interfaces)
STRUCTURES = {
    'cm_dynamics': ('cm', 'torque'),
    'pid': ('pid', 'torque'),
    'cm_compensation': ('cm', 'compensation'),
    'passthrough': (None, 'compensation'),
}
SPEED_MEASUREMENTS = ('odom', 'wheel')


class InnerLoopNode(FormationNode):

    def __init__(self, **node_kwargs):
        super().__init__('inner_loop', **node_kwargs)
        self.robot = self.get_namespace().strip('/')
        self.params = DeclaredParameters(self, [
            ParameterSpec('mode', 'cm_dynamics', 'inner-loop structure',
                          choices=INNER_LOOP_MODES,
                          read_only=True),
            ParameterSpec('law', 'practical', 'characteristic-model law: "practical" inverts '
                          'the identified model in increments (no bias term needed), '
                          '"practical-bias" adds the reference and an identified bias to the '
                          'equivalent control, "paper" is eqs. 16-18 as printed',
                          choices=CM_LAWS, read_only=True),
            ParameterSpec('control_period', DEFAULT_PERIOD, 'control period T of the plant [s]; '
                          'the launcher sets it to the plant\'s, and inputs whose stamps are '
                          'not whole periods apart are refused', range=(1e-4, 1.0),
                          read_only=True)])
        mode = self.params['mode']
        self.kind, family = STRUCTURES[mode]
        self.output = ACTUATOR_FOR_MODE[mode]
        specs = [
            ParameterSpec('wheelbase', ROBOT.wheelbase_m, 'wheelbase l [m]', range=(0.1, 20.0),
                          read_only=True),
            ParameterSpec('wheel_radius', ROBOT.wheel_radius_m, 'rear-wheel radius [m]',
                          range=(0.01, 5.0), read_only=True),
            ParameterSpec('max_steering_angle', ROBOT.max_steering_angle_rad,
                          'steering limit [rad]', range=(0.01, 1.5),
                          read_only=True),
            ParameterSpec('speed_measurement', 'odom', 'what the speed axis tracks: "odom" = '
                          'the robot\'s forward speed (odom twist), "wheel" = rear-wheel '
                          'speed x wheel_radius (joint_states); wheel speed runs ahead of the '
                          'ground under torque (tyre slip), so its identified g0 is that of '
                          'the wheel, not of the vehicle', choices=SPEED_MEASUREMENTS,
                          read_only=True),
            ParameterSpec('min_steering_speed', 0.3, 'below this speed [m/s] the yaw rate is '
                          'turned into a steering angle as if at this speed',
                          range=(0.01, 10.0), read_only=True),
        ]
        defaults = {}
        if self.kind is not None:
            for axis in AXES:
                defaults[axis] = self._axis_defaults(family, axis)
                specs += [ParameterSpec(f'{axis}.{key}', value,
                                        f'{axis} axis ({self.kind}, {family}): {key}',
                                        read_only=True)
                          for key, value in defaults[axis].items()]
        self.params.extend(specs)
        self.axes = {}
        for axis, keys in defaults.items():
            config = {k: self.params[f'{axis}.{k}'] for k in keys}
            config.update(mode=family, period=self.params['control_period'])
            if self.kind == 'cm':
                config['law'] = self.params['law']
            try:
                self.axes[axis] = make_axis_controller(self.kind, axis, config)
            except ValueError as exc:
                raise ConfigError(axis, f'{axis} axis: {exc}') from exc
        self._period_ns = period_to_ns(self.params['control_period'])
        self._use_odom = self.params['speed_measurement'] == 'odom'
        inputs = ('cmd_vel', 'joint_states') + (('odom',) if self._use_odom else ())
        self.pairer = StampPairer(inputs)
        self._answer = LastAnswer()
        self._base_frame = base_frame(self.robot)
        self._topics = {name: self.resolve_topic_name(name) for name in inputs}
        self.refusals = RefusalLog(self.get_logger().warn)
        if self.output == 'effort':
            self.cmd_pub = self.create_publisher(JointState, 'cmd_effort', OUTPUT_QOS)
        else:
            self.cmd_pub = self.create_publisher(TwistStamped, 'cmd_drive', OUTPUT_QOS)
        self.state_pub = self.create_publisher(DiagnosticArray, 'cm_state', OUTPUT_QOS)
        # built only once someone listens (a bag, a tool): formation_base.lazy_output
        self.state_out = LazyOutput(self.state_pub, self._diagnostics, OUTPUT_DEPTH)
        self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_vel, STATE_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, STATE_QOS)
        if self._use_odom:
            self.create_subscription(Odometry, 'odom', self._on_odom, STATE_QOS)
        self.get_logger().info(f'{self.robot}: inner loop in {mode} mode, publishing '
                               f'cmd_{self.output}')

    def _axis_defaults(self, family: str, axis: str) -> Dict[str, object]:
        """The axis settings a user may override, as parameter values.

        mode, law and period come from the node's own parameters; settings whose default
        is None (e.g. no boundary layer under the paper law) are not exposed.
        """
        config = default_axis_config(family, axis, kind=self.kind, law=self.params['law'],
                                     period=self.params['control_period'])
        exposed = {}
        for key, value in config.items():
            if key in ('mode', 'law', 'period') or value is None:
                continue
            exposed[key] = [float(v) for v in value] if isinstance(value, tuple) else value
        return exposed

    # -- inputs ----------------------------------------------------------------------
    def _on_cmd_vel(self, msg: TwistStamped) -> None:
        if self._accepts('cmd_vel', msg, twist_stamped_problem(msg, self._base_frame)):
            self._offer('cmd_vel', msg.header.stamp, msg)

    def _on_joint_states(self, msg: JointState) -> None:
        if self._accepts('joint_states', msg,
                         joint_state_problem(msg, required=('position', 'velocity'))):
            self._offer('joint_states', msg.header.stamp, self._measure(msg))

    def _on_odom(self, msg: Odometry) -> None:
        if self._accepts('odom', msg, odometry_problem(msg, WORLD_FRAME, self._base_frame)):
            self._offer('odom', msg.header.stamp, msg.twist.twist.linear.x)

    def _accepts(self, name, msg, problem) -> bool:
        """False (and the refusal logged) for a bad message or a stamp that is older than
        the last answered one or far ahead of this node's clock: nothing pairs with it."""
        problem = problem or stamp_problem(stamp_to_ns(msg.header.stamp),
                                           self.get_clock().now().nanoseconds,
                                           self.pairer.last_completed_ns)
        if problem:
            self.refusals.refuse(self._topics[name], problem)
            return False
        return True

    def _offer(self, name, stamp, payload) -> None:
        stamp_ns = stamp_to_ns(stamp)
        if self._answer.resend(stamp_ns):   # a repeated input: the same answer again
            return
        previous_ns = self.pairer.last_completed_ns
        ready = self.pairer.add(name, stamp_ns, payload)
        if ready is not None:
            if not self._period_matches(previous_ns, stamp_ns):
                return
            stamp, wheel_speed, angle = ready['joint_states']
            speed = ready['odom'] if self._use_odom else wheel_speed
            self._step(ready['cmd_vel'], stamp, stamp_ns, speed, angle)

    def _period_matches(self, previous_ns: Optional[int], stamp_ns: int) -> bool:
        """Stamps must step by whole control periods: the identifier and the sliding law
        run at T, and a plant stepping at another period would make them silently wrong.
        A step off the grid is refused (not answered) with an error saying what to set."""
        if previous_ns is None or (stamp_ns - previous_ns) % self._period_ns == 0:
            return True
        self.get_logger().error(
            f'inputs stamped {(stamp_ns - previous_ns) * 1e-9:.6f} s apart, not a multiple '
            f'of control_period = {self.params["control_period"]} s: refusing to step. Set '
            f'this node\'s control_period to the plant\'s (scripts/launch_formation.sh '
            f'does so from the scenario)', throttle_duration_sec=5.0)
        return False

    def _measure(self, msg: JointState) -> tuple:
        """(stamp, rear-wheel speed [m/s], steering angle [rad]) of a checked message."""
        names = list(msg.name)
        speed = msg.velocity[names.index(JOINT_NAMES[0])] * self.params['wheel_radius']
        return msg.header.stamp, speed, msg.position[names.index(JOINT_NAMES[1])]

    # -- the step --------------------------------------------------------------------
    def _step(self, cmd: TwistStamped, stamp, stamp_ns: int, speed: float,
              angle: float) -> None:
        """One period: speed [m/s] and steering angle [rad] measured at ``stamp``
        (``stamp_ns`` [ns], the same time as an integer)."""
        p = self.params
        v_ref = cmd.twist.linear.x
        phi_ref = steering_angle_from_yaw_rate(v_ref, cmd.twist.angular.z, p['wheelbase'],
                                               p['max_steering_angle'],
                                               p['min_steering_speed'])
        references = {'speed': v_ref, 'steering': phi_ref}
        measurements = {'speed': speed, 'steering': angle}
        u = {axis: (self.axes[axis].update(references[axis], measurements[axis])
                    if axis in self.axes else 0.0) for axis in AXES}
        if self.output == 'effort':
            out = JointState()
            out.header.stamp = stamp
            out.name = list(JOINT_NAMES)
            out.effort = [float(u['speed']), float(u['steering'])]
        else:
            out = TwistStamped()
            out.header.stamp = stamp
            out.twist.linear.x = float(v_ref + u['speed'])
            limit = p['max_steering_angle']
            out.twist.angular.z = float(min(max(phi_ref + u['steering'], -limit), limit))
        self._answer.publish(stamp_ns, (self.cmd_pub, out))    # the command first
        # cm_state is for bags and tools: in real time, built once the chains are through;
        # built at all only when someone listens (the axes' states are immutable)
        snapshot = (stamp, references, measurements,
                    {axis: controller.state for axis, controller in self.axes.items()}, u)
        after_chains(lambda: self._answer.publish_also(self.state_out, snapshot, stamp_ns))

    def _diagnostics(self, snapshot) -> DiagnosticArray:
        """cm_state from one period's (stamp, references, measurements, axis states, u)."""
        stamp, references, measurements, states, u = snapshot
        array = DiagnosticArray()
        array.header.stamp = stamp
        for axis in AXES:
            status = DiagnosticStatus(name=f'{self.robot}/{axis}', hardware_id=self.robot)
            # The keys and their order are formation_base.interfaces' (docs/interfaces.md).
            if axis in states:
                s = states[axis]
                fields = {k: getattr(s, k) for k in CM_STATE_KEYS}
            else:
                passthrough = {'mode': 'passthrough', 'reference': references[axis],
                               'measured': measurements[axis], 'u': 0.0,
                               'e': measurements[axis] - references[axis]}
                fields = {k: passthrough[k] for k in PASSTHROUGH_STATE_KEYS}
            status.values = [KeyValue(key=k, value=v if isinstance(v, str) else repr(float(v)))
                             for k, v in fields.items()]
            array.status.append(status)
        return array


def main(args=None):
    sys.exit(run_node(InnerLoopNode, args))


if __name__ == '__main__':
    main()
