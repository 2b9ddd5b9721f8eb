"""leader_planner: the leader's reference, answered per odometry stamp (lockstep).

Runs in the leader's namespace (``/r1``). For each ``odom`` message stamped t_k it
publishes ``virtual_odom`` stamped t_k: the reference pose at t_k in frame ``map``,
``twist.linear.x`` = v, ``twist.angular.z`` = omega. One output per stamp; older stamps
are ignored, a repeat of the last one gets the same output again. Parameters (``trajectory.*``, ``start_time``, ``pauses``)
are validated on every change; an accepted change continues the reference without a
jump (see ``leader_planner.config.rebuild_trajectory``).
"""
from __future__ import annotations

import sys
from typing import Optional

from nav_msgs.msg import Odometry
from formation_base.in_process import FormationNode

from formation_base.input_checks import RefusalLog, odometry_problem, stamp_problem
from formation_base.interfaces import (ODOM, VIRTUAL_ODOM, WORLD_FRAME, base_frame,
                                       virtual_frame)
from formation_base.messages import odometry_from_planar_state
from formation_base.node_main import run_node
from formation_base.parameters import ConfigError, ParameterSpec
from formation_base.qos import OUTPUT_QOS, STATE_QOS
from formation_base.ros_parameters import DeclaredParameters
from formation_base.stamps import LastAnswer, stamp_to_ns
from leader_planner.config import TYPE_FIELDS, TYPES, make_trajectory, rebuild_trajectory

NOT_PREFIXED = ('start_time', 'pauses', 'wheelbase', 'max_steering_angle')

# name: (default, description, (low, high) or None)
PARAMETERS = {
    'trajectory.type': ('circle', f'reference kind: {" | ".join(TYPES)}', None),
    'trajectory.center': ([0.0, 0.0], 'circle: centre [x, y] [m]', None),
    'trajectory.radius': (20.0, 'circle: radius [m] (>= min turning radius / margin)',
                          (0.0, 1e5)),
    'trajectory.speed': (2.0, 'circle, straight: cruise speed [m/s]', (0.0, 20.0)),
    'trajectory.direction': (1, 'circle: +1 counter-clockwise, -1 clockwise', (-1, 1)),
    'trajectory.start_angle': (0.0, 'circle: polar angle of the start point seen from the '
                               'centre [rad]; heading there = start_angle + direction*pi/2',
                               (-10.0, 10.0)),
    'trajectory.start': ([0.0, 0.0], 'straight: start point [x, y] [m]', None),
    'trajectory.heading': (0.0, 'straight: heading [rad]', (-10.0, 10.0)),
    'trajectory.waypoints': ([0.0, 0.0, 50.0, 0.0], 'route: flat list [x0, y0, x1, y1, ...] [m]',
                             None),
    'trajectory.cruise_speed': (2.0, 'route: cruise speed [m/s]', (0.0, 20.0)),
    'trajectory.max_lateral_accel': (0.5, 'route: corner speed limit v^2 kappa [m/s^2]',
                                     (0.0, 50.0)),
    'trajectory.segment_speeds': ([], 'route: optional speed cap per segment [m/s] '
                                  '(empty = cruise speed everywhere)', None),
    'trajectory.corner_radius': (6.0, 'route: radius of the corner arcs [m]', (0.0, 1e4)),
    'trajectory.transition_length': (3.0, 'route: clothoid length into/out of a corner [m]',
                                     (0.0, 1e3)),
    'trajectory.max_accel': (0.5, 'all: acceleration limit [m/s^2] (start, speed changes)',
                             (0.0, 50.0)),
    'trajectory.max_decel': (0.5, 'all: deceleration limit [m/s^2] (pauses, route end)',
                             (0.0, 50.0)),
    'start_time': (0.0, 'the reference stands at its start pose until this time [s]',
                   (0.0, 1e6)),
    'pauses': ([], 'flat list [t0, d0, t1, d1, ...]: at t_i slow down, stand d_i s, resume',
               None),
    'wheelbase': (1.9, 'car wheelbase l [m] (sets the max curvature)', (0.0, 100.0)),
    'max_steering_angle': (0.6, 'steering limit [rad] (sets the max curvature)', (0.0, 1.5)),
}


def parameter_name(field: str) -> str:
    """Parameter that a config field (possibly indexed, 'center[1]') comes from."""
    base = field.split('[', 1)[0]
    return field if base in NOT_PREFIXED or '.' in base else f'trajectory.{field}'


def config_from_parameters(values: dict) -> dict:
    """The trajectory config of the selected type from parameter values."""
    kind = values['trajectory.type']
    config = {'type': kind}
    if kind in TYPE_FIELDS:
        for key in TYPE_FIELDS[kind]:
            if f'trajectory.{key}' in values:
                config[key] = values[f'trajectory.{key}']
    for key in ('max_accel', 'max_decel'):
        config[key] = values[f'trajectory.{key}']
    for key in NOT_PREFIXED:
        config[key] = values[key]
    for key, value in config.items():
        if hasattr(value, 'tolist'):
            config[key] = value.tolist()
        elif isinstance(value, (list, tuple)):
            config[key] = list(value)
    return config


def parameter_specs():
    """The planner's parameters. Dynamically typed (a circle's direction is an integer,
    a radius may be typed as one): make_trajectory checks types and values together."""
    return [ParameterSpec(name, default, text, range=bounds, kind='any')
            for name, (default, text, bounds) in PARAMETERS.items()]


class LeaderPlannerNode(FormationNode):
    """Publishes the leader's reference for each odometry stamp."""

    def __init__(self, **node_kwargs):
        super().__init__('leader_planner', **node_kwargs)
        self.robot = self.get_namespace().strip('/') or 'r1'
        self.trajectory = None
        self._config = None
        self._candidate = None
        self._values = {}
        self._last_stamp_ns: Optional[int] = None
        self._answer = LastAnswer()
        self.refusals = RefusalLog(self.get_logger().warn)
        self._odom_topic = self.resolve_topic_name(ODOM)
        self.params = DeclaredParameters(self, parameter_specs(), on_change=self._check,
                                         on_applied=self._apply)
        self._apply({})
        self.pub = self.create_publisher(Odometry, VIRTUAL_ODOM, OUTPUT_QOS)
        self.create_subscription(Odometry, ODOM, self._on_odom, STATE_QOS)
        self.get_logger().info(f'{self.robot}: {self._config["type"]} reference ready')

    def _check(self, values: dict) -> Optional[str]:
        """Build the trajectory the new values describe; the reason if they cannot."""
        try:
            # Fields of the other trajectory types are checked too, so a bad value is
            # refused now rather than when that type is selected later.
            for kind in TYPES:
                if self._values and kind != values['trajectory.type']:
                    fields = {f'trajectory.{f}' for f in TYPE_FIELDS[kind]}
                    if any(values[name] != self._values[name] for name in fields):
                        make_trajectory(config_from_parameters(
                            {**values, 'trajectory.type': kind}))
            config = config_from_parameters(values)
            t_now = None if self._last_stamp_ns is None else self._last_stamp_ns * 1e-9
            trajectory = rebuild_trajectory(self.trajectory, self._config or config, config,
                                            t_now)
        except ConfigError as error:
            return f'{parameter_name(error.param)}: {error.rule}'
        self._candidate = (config, trajectory, dict(values))
        return None

    def _apply(self, changes: dict) -> None:
        self._config, self.trajectory, self._values = self._candidate
        if changes:
            self.get_logger().info(f'trajectory updated: {", ".join(changes)}')

    def _on_odom(self, msg: Odometry) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        # Only the stamp is used, but a message that is not the robot's odometry is not
        # answered either (and a stamp far ahead would stall the run).
        problem = (odometry_problem(msg, WORLD_FRAME, base_frame(self.robot))
                   or stamp_problem(stamp_ns, self.get_clock().now().nanoseconds,
                                    self._last_stamp_ns))
        if problem:
            self.refusals.refuse(self._odom_topic, problem)
            return
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            # One output per stamp: a repeat of the last one gets the same answer again
            # (formation_base.stamps.LastAnswer), older stamps none.
            self._answer.resend(stamp_ns)
            return
        self._last_stamp_ns = stamp_ns
        ref = self.trajectory.state(stamp_ns * 1e-9)
        self._answer.publish(stamp_ns, (self.pub, odometry_from_planar_state(
            ref, msg.header.stamp, WORLD_FRAME, virtual_frame(self.robot))))


def main(args=None) -> int:
    sys.exit(run_node(LeaderPlannerNode, args))


if __name__ == '__main__':
    main()
