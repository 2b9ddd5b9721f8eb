"""Conversions between nav_msgs/Odometry and the planar state the math works on."""
from __future__ import annotations

import math

from nav_msgs.msg import Odometry

from formation_kinematics.geometry import PlanarState


def yaw_from_quaternion(q) -> float:
    """Yaw [rad] of a quaternion (REP 103: about z), valid also when rolled or pitched."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def planar_state_from_odometry(msg: Odometry) -> PlanarState:
    """Pose (x, y, yaw) and twist (forward speed, yaw rate) of an odometry message."""
    pose = msg.pose.pose
    twist = msg.twist.twist
    return PlanarState(x=pose.position.x, y=pose.position.y,
                       theta=yaw_from_quaternion(pose.orientation),
                       v=twist.linear.x, omega=twist.angular.z)


def odometry_is_finite(msg: Odometry) -> bool:
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return all(math.isfinite(v) for v in (p.x, p.y, p.z, q.x, q.y, q.z, q.w,
                                          t.linear.x, t.angular.z))


def odometry_from_planar_state(state: PlanarState, stamp, frame_id: str = 'world',
                               child_frame_id: str = '') -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(state.x)
    msg.pose.pose.position.y = float(state.y)
    msg.pose.pose.orientation.z = math.sin(state.theta / 2.0)
    msg.pose.pose.orientation.w = math.cos(state.theta / 2.0)
    msg.twist.twist.linear.x = float(state.v)
    msg.twist.twist.angular.z = float(state.omega)
    return msg
