"""Kinematic closed-loop simulation: a car-like follower (eq. 2) under eq. 5.

Pure numpy, for tests, scenario predictions and plots without ROS or physics. The
follower is sampled every control period (as the lockstep plant does): the virtual
robot is updated from the leader at t_k, eq. 3 and eq. 5 give (v, omega), steering.py
turns omega into a (limited) steering angle, and eq. 2 is integrated with RK4 over the
period with (v, phi) held.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence, Tuple

import numpy as np

from formation_base.checks import finite_float, positive_float
from formation_kinematics.controller import KinematicGains, formation_error, kinematic_control
from formation_base.planar import PlanarState
from formation_kinematics.steering import steering_angle_from_yaw_rate

LeaderTrajectory = Callable[[float], PlanarState]


def car_kinematics(pose, v: float, steering_angle: float, wheelbase: float) -> np.ndarray:
    """d/dt [x, y, theta] = [v cos(theta), v sin(theta), v tan(phi)/l], eq. 2."""
    theta = pose[2]
    return np.array([v * math.cos(theta), v * math.sin(theta),
                     v * math.tan(steering_angle) / wheelbase])


def rk4_step(derivative: Callable[[float, np.ndarray], np.ndarray], t: float,
             y: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of y' = derivative(t, y) from t to t + h."""
    k1 = derivative(t, y)
    k2 = derivative(t + h / 2, y + h / 2 * k1)
    k3 = derivative(t + h / 2, y + h / 2 * k2)
    k4 = derivative(t + h, y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def straight_leader(speed: float, start: Tuple[float, float, float] = (0.0, 0.0, 0.0)
                    ) -> LeaderTrajectory:
    """Leader on a straight line at constant speed [m/s] from pose ``start``."""
    speed = finite_float('speed', speed)
    x0, y0, th0 = start

    def state(t: float) -> PlanarState:
        return PlanarState(x0 + speed * t * math.cos(th0), y0 + speed * t * math.sin(th0),
                           th0, speed, 0.0)
    return state


def circle_leader(radius: float, speed: float) -> LeaderTrajectory:
    """Leader on a circle from the origin, heading +x; radius [m] > 0 turns left."""
    radius = finite_float('radius', radius)
    if radius == 0.0:
        raise ValueError('radius must be a finite non-zero number, got 0.0')
    speed = finite_float('speed', speed)
    omega = speed / radius

    def state(t: float) -> PlanarState:
        th = omega * t
        return PlanarState(radius * math.sin(th), radius * (1.0 - math.cos(th)), th,
                           speed, omega)
    return state


@dataclass(frozen=True)
class ClosedLoopResult:
    """Samples at the control instants t_k: arrays of shape (N,) or (N, 3)."""

    t: np.ndarray          # [s]
    follower: np.ndarray   # [x, y, theta] of the follower
    virtual: np.ndarray    # [x, y, theta] of the virtual robot
    virtual_twist: np.ndarray  # [v_v [m/s], omega_v [rad/s]] (N, 2)
    error: np.ndarray      # [x_e, y_e, theta_e] (eq. 3)
    command: np.ndarray    # [v [m/s], omega [rad/s], phi [rad]] applied (N, 3)


def simulate_formation(leader: LeaderTrajectory, virtual_robot, follower_start: PlanarState,
                       gains: KinematicGains, duration: float, control_period: float = 0.025,
                       substeps: int = 4, wheelbase: float = 1.9,
                       max_steering_angle: float = 0.6, min_speed: float = 0.3,
                       switches: Sequence[Tuple[float, float, float]] = ()) -> ClosedLoopResult:
    """Follower tracking ``virtual_robot`` (paper or exact) of ``leader`` for ``duration`` [s].

    ``switches``: (t [s], rho [m], phi [rad]) formation changes, applied through
    ``set_formation`` before the first control instant at or after t.
    """
    duration = positive_float('duration', duration)
    period = positive_float('control_period', control_period)
    if not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f'substeps must be an integer >= 1, got {substeps!r}')
    pending = sorted(switches)
    steps = int(round(duration / period)) + 1
    pose = follower_start.pose.copy()
    h = period / substeps
    rows = {k: [] for k in ('t', 'follower', 'virtual', 'twist', 'error', 'command')}
    for k in range(steps):
        t = k * period
        while pending and pending[0][0] <= t + 1e-12:
            _, rho, phi = pending.pop(0)
            virtual_robot.set_formation(rho, phi)
        ref = virtual_robot.update(leader(t), t)
        error = formation_error(pose, ref)
        v, omega = kinematic_control(error, ref.v, ref.omega, gains)
        steer = steering_angle_from_yaw_rate(v, omega, wheelbase, max_steering_angle,
                                             min_speed)
        for name, value in (('t', t), ('follower', pose.copy()), ('virtual', ref.pose),
                            ('twist', (ref.v, ref.omega)), ('error', error),
                            ('command', (v, omega, steer))):
            rows[name].append(value)
        for _ in range(substeps):
            pose = rk4_step(lambda _t, y: car_kinematics(y, v, steer, wheelbase), t, pose, h)
    return ClosedLoopResult(np.array(rows['t']), np.array(rows['follower']),
                            np.array(rows['virtual']), np.array(rows['twist']),
                            np.array(rows['error']), np.array(rows['command']))
