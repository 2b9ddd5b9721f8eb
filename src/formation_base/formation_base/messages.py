"""Conversions between ROS messages and the planar state the math works on.

Frames follow REP 103/105: poses in the fixed frame ``map`` (``interfaces.WORLD_FRAME``), yaw about z.
"""
from __future__ import annotations

import math

from nav_msgs.msg import Odometry

from formation_base.interfaces import WORLD_FRAME
from formation_base.planar import PlanarState


def yaw_from_quaternion(q) -> float:
    """Yaw [rad] of a quaternion (REP 103: about z), valid also when rolled or pitched."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> tuple:
    """(x, y, z, w) of the rotation R = Rz(yaw) Ry(pitch) Rx(roll) [rad] (REP 103)."""
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def planar_state_from_odometry(msg: Odometry) -> PlanarState:
    """Pose (x, y, yaw) and twist (forward speed, yaw rate) of an odometry message."""
    pose = msg.pose.pose
    twist = msg.twist.twist
    return PlanarState(x=pose.position.x, y=pose.position.y,
                       theta=yaw_from_quaternion(pose.orientation),
                       v=twist.linear.x, omega=twist.angular.z)


def odometry_from_planar_state(state: PlanarState, stamp, frame_id: str = WORLD_FRAME,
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
