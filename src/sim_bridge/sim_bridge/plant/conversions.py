"""Message conversion for the plant node: RobotState -> Odometry / JointState, commands
-> checked tuples, stamps <-> integer nanoseconds (exact; float seconds only for display).

Field layouts are those of docs/interfaces.md.
"""
from dataclasses import dataclass
import math

from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from formation_base.input_checks import (MAX_RATE_RAD_S, MAX_SPEED_M_S, joint_state_problem,
                                         values_problem)
from formation_base.interfaces import JOINT_NAMES, WORLD_FRAME, base_frame
from formation_base.messages import quaternion_from_rpy
from formation_base.stamps import ns_to_stamp, stamp_to_ns


def ns_to_time(stamp_ns):
    """Integer nanoseconds -> builtin_interfaces/Time, exactly (non-negative ints only)."""
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int) or stamp_ns < 0:
        raise ValueError(f'stamp must be a non-negative int [ns], got {stamp_ns!r}')
    return ns_to_stamp(stamp_ns)


time_to_ns = stamp_to_ns   # builtin_interfaces/Time -> integer nanoseconds, exactly


def odometry_from_state(robot, state, stamp_ns):
    """RobotState -> nav_msgs/Odometry: rear-axle pose in `map` (WORLD_FRAME), body-frame twist."""
    msg = Odometry()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = base_frame(robot)
    pose = msg.pose.pose
    pose.position.x = float(state.x)
    pose.position.y = float(state.y)
    pose.position.z = float(state.z)
    qx, qy, qz, qw = quaternion_from_rpy(float(state.roll), float(state.pitch), float(state.yaw))
    pose.orientation.x, pose.orientation.y = qx, qy
    pose.orientation.z, pose.orientation.w = qz, qw
    twist = msg.twist.twist
    twist.linear.x = float(state.v)
    twist.linear.y = float(state.lateral_speed)
    twist.angular.z = float(state.yaw_rate)
    return msg


def joint_state_from_state(state, stamp_ns):
    """RobotState -> sensor_msgs/JointState [rear_wheel, steering] (interfaces.md)."""
    msg = JointState()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.name = list(JOINT_NAMES)
    msg.position = [float(state.wheel_angle), float(state.steering_angle)]
    msg.velocity = [float(state.wheel_speed), float(state.steering_rate)]
    msg.effort = [float(state.drive_torque), float(state.steering_torque)]
    return msg


@dataclass(frozen=True)
class EffortCommand:
    drive_torque: float      # [N m], total of both rear wheels
    steering_torque: float   # [N m]


@dataclass(frozen=True)
class DriveCommand:
    speed: float             # [m/s], rear-wheel speed setpoint
    steering_angle: float    # [rad], bicycle-equivalent front angle setpoint


class CommandError(ValueError):
    """A refused command; ``key`` = (robot, field, rule) identifies the kind of fault
    (the node throttles its warnings per key, so different faults are all reported)."""

    def __init__(self, robot, field_name, rule, message):
        super().__init__(message)
        self.key = (robot, field_name, rule)


def _checked(robot, field_name, value, bound):
    if not math.isfinite(value):
        raise CommandError(robot, field_name, 'finite',
                           f'{robot}: {field_name} = {value!r} is not finite')
    if abs(value) > bound:
        raise CommandError(robot, field_name, 'range',
                           f'{robot}: {field_name} = {value!r} is outside [-{bound}, {bound}]')
    return value


def effort_command_from_joint_state(robot, msg, bounds):
    """/ri/cmd_effort -> (stamp_ns, EffortCommand); ValueError naming the rule broken.

    bounds: plant_config.CommandBounds (plausibility limits, not actuator limits).

    name must hold both joints (any order); effort has one entry per name; position and
    velocity (not read) are empty or have one entry per name, as JointState requires.
    """
    names = list(msg.name)
    efforts = [float(e) for e in msg.effort]
    if sorted(names) != sorted(JOINT_NAMES):
        raise CommandError(robot, 'name', 'names',
                           f'{robot}: cmd_effort name must be {list(JOINT_NAMES)}, got {names}')
    if len(efforts) != len(names):
        raise CommandError(robot, 'effort', 'length',
                           f'{robot}: cmd_effort effort must have {len(names)} entries, '
                           f'got {len(efforts)}')
    by_name = dict(zip(names, efforts))
    drive = _checked(robot, 'drive torque', by_name['rear_wheel'], bounds.max_drive_torque)
    steer = _checked(robot, 'steering torque', by_name['steering'], bounds.max_steering_torque)
    problem = joint_state_problem(msg, required=('effort',))   # position, velocity too
    if problem:
        raise CommandError(robot, 'cmd_effort', problem.rule, f'{robot}: cmd_effort '
                                                              f'{problem.detail}')
    return time_to_ns(msg.header.stamp), EffortCommand(drive, steer)


def drive_command_from_twist(robot, msg, bounds):
    """/ri/cmd_drive -> (stamp_ns, DriveCommand): linear.x speed, angular.z steering angle.

    header.frame_id is the robot's body frame or empty (the inner loop leaves it empty);
    any other frame is refused.
    """
    frame = msg.header.frame_id
    if frame not in ('', base_frame(robot)):
        raise CommandError(robot, 'frame_id', 'frame',
                           f'{robot}: cmd_drive header.frame_id must be empty or '
                           f'{base_frame(robot)!r}, got {frame!r}')
    lin, ang = msg.twist.linear, msg.twist.angular   # the components not read, too
    problem = (values_problem((('twist.linear.y', lin.y), ('twist.linear.z', lin.z)),
                              MAX_SPEED_M_S, 'm/s')
               or values_problem((('twist.angular.x', ang.x), ('twist.angular.y', ang.y)),
                                 MAX_RATE_RAD_S, 'rad/s'))
    if problem:
        raise CommandError(robot, 'cmd_drive', problem.rule,
                           f'{robot}: cmd_drive {problem.detail}')
    speed = _checked(robot, 'speed', float(msg.twist.linear.x), bounds.max_speed)
    angle = _checked(robot, 'steering angle', float(msg.twist.angular.z),
                     bounds.max_steering_angle)
    return time_to_ns(msg.header.stamp), DriveCommand(speed, angle)
