"""leader_planner: the leader's reference, answered per odometry stamp (lockstep).

Runs in the leader's namespace (``/r1``). For each ``odom`` message stamped t_k it
publishes ``virtual_odom`` stamped t_k: the reference pose at t_k in frame ``world``,
``twist.linear.x`` = v, ``twist.angular.z`` = omega. One output per stamp; older or
repeated stamps are ignored. Parameters (``trajectory.*``, ``start_time``, ``pauses``)
are validated on every change; an accepted change continues the reference without a
jump (see ``leader_planner.config.rebuild_trajectory``).
"""
from __future__ import annotations

import sys
from typing import Optional

import rclpy
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from formation_kinematics.messages import odometry_from_planar_state
from formation_kinematics.node_support import OUTPUT_QOS, STATE_QOS
from leader_planner.config import TYPE_FIELDS, TYPES, make_trajectory, rebuild_trajectory
from leader_planner.trajectories import ConfigError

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


class LeaderPlannerNode(Node):
    """Publishes the leader's reference for each odometry stamp."""

    def __init__(self):
        super().__init__('leader_planner')
        self.robot = self.get_namespace().strip('/') or 'r1'
        for name, (default, text, bounds) in PARAMETERS.items():
            descriptor = ParameterDescriptor(description=text, dynamic_typing=True)
            if isinstance(bounds, tuple) and isinstance(default, int):
                descriptor.integer_range = [IntegerRange(from_value=bounds[0], to_value=bounds[1],
                                                         step=1)]
            elif isinstance(bounds, tuple):
                descriptor.floating_point_range = [FloatingPointRange(from_value=bounds[0],
                                                                      to_value=bounds[1])]
            self.declare_parameter(name, default, descriptor)
        self._values = {name: self.get_parameter(name).value for name in PARAMETERS}
        self._config = config_from_parameters(self._values)
        self.trajectory = rebuild_trajectory(None, self._config, self._config, None)
        self._last_stamp_ns: Optional[int] = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub = self.create_publisher(Odometry, 'virtual_odom', OUTPUT_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, STATE_QOS)
        self.get_logger().info(f'{self.robot}: {self._config["type"]} reference ready')

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = dict(self._values)
        for p in params:
            if p.name in values:
                values[p.name] = p.value
        try:
            # Fields of the other trajectory types are checked too, so a bad value is
            # refused now rather than when that type is selected later.
            changed = {p.name for p in params}
            for kind in TYPES:
                if kind != values['trajectory.type'] and \
                        changed & {f'trajectory.{f}' for f in TYPE_FIELDS[kind]}:
                    make_trajectory(config_from_parameters({**values, 'trajectory.type': kind}))
            config = config_from_parameters(values)
            t_now = None if self._last_stamp_ns is None else self._last_stamp_ns * 1e-9
            trajectory = rebuild_trajectory(self.trajectory, self._config, config, t_now)
        except ConfigError as error:
            reason = f'{parameter_name(error.field)}: {error.rule}'
            self.get_logger().warn(f'rejected parameter change: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        self._values, self._config, self.trajectory = values, config, trajectory
        self.get_logger().info(f'trajectory updated: {", ".join(p.name for p in params)}')
        return SetParametersResult(successful=True)

    def _on_odom(self, msg: Odometry) -> None:
        stamp_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            return  # one output per stamp; late or repeated stamps are not answered
        self._last_stamp_ns = stamp_ns
        ref = self.trajectory.state(stamp_ns * 1e-9)
        self.pub.publish(odometry_from_planar_state(ref, msg.header.stamp, 'world',
                                                    f'{self.robot}/virtual'))


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        # The executor exists before the node: a SIGTERM/SIGINT during start-up shuts the
        # context down, and spin() then simply returns.
        executor = SingleThreadedExecutor()
        node = LeaderPlannerNode()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as error:
        print(f'leader_planner: invalid parameter {parameter_name(error.field)}: {error.rule}',
              file=sys.stderr)
        code = 2
    except Exception:
        if rclpy.ok():
            raise
        # start-up interrupted by a signal: the context is gone, which is a clean stop
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
