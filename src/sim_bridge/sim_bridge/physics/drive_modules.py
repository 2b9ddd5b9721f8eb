"""The robot's own (factory) drive modules: a PI speed controller and a PD steering servo.

They stand for the controllers the paper says cannot be changed (figure 3): fixed gains,
tuned once for the nominal load, then left alone whatever the robot carries. PlantSim runs
them every physics sub-step (1/240 s by default), as an embedded controller would run
much faster than the 40 Hz command rate. Both outputs are saturated at the actuator limits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from formation_base.robot import tuned_drive_gains


@dataclass(frozen=True)
class DriveGains:
    """Fixed gains of the drive modules."""

    speed_kp: float       # [N m per m/s] of rear-wheel speed error
    speed_ki: float       # [N m per m] (integral of speed error)
    steer_kp: float       # [N m / rad]
    steer_kd: float       # [N m s / rad]

    def validate(self) -> None:
        """Raise ValueError naming the first gain that is not finite and >= 0."""
        for name in ('speed_kp', 'speed_ki', 'steer_kp', 'steer_kd'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f'drive_gains.{name} must be finite and >= 0, got {value!r}')


def tuned_gains(effective_mass_kg: float, wheel_radius_m: float, steering_inertia_kg_m2: float,
                steering_damping_nms_per_rad: float, speed_bandwidth_rad_s: float = 2.0,
                steering_bandwidth_rad_s: float = 12.0) -> DriveGains:
    """DriveGains by the factory's tuning rule (formation_base.robot.tuned_drive_gains)."""
    return DriveGains(**tuned_drive_gains(effective_mass_kg, wheel_radius_m,
                                          steering_inertia_kg_m2, steering_damping_nms_per_rad,
                                          speed_bandwidth_rad_s, steering_bandwidth_rad_s))


def saturate(value: float, limit: float) -> float:
    """``value`` clipped to [-limit, limit]."""
    return min(max(value, -limit), limit)


class SpeedController:
    """PI rear-wheel speed controller -> total drive torque [N m], with anti-windup
    (the integrator stops while the output is saturated in the direction of the error)."""

    def __init__(self, kp: float, ki: float, max_torque_nm: float):
        self.kp, self.ki, self.max_torque_nm = float(kp), float(ki), float(max_torque_nm)
        self.integral_m = 0.0

    def reset(self) -> None:
        self.integral_m = 0.0

    def update(self, speed_ref_m_s: float, speed_m_s: float, dt_s: float) -> float:
        """Drive torque [N m] for the speed error over the next ``dt_s`` [s]."""
        error = speed_ref_m_s - speed_m_s
        candidate = self.integral_m + error * dt_s
        raw = self.kp * error + self.ki * candidate
        torque = saturate(raw, self.max_torque_nm)
        if raw == torque or (raw > 0.0) != (error > 0.0):
            self.integral_m = candidate
        return torque


class SteeringServo:
    """PD steering servo: steering angle setpoint [rad] -> steering torque [N m]."""

    def __init__(self, kp: float, kd: float, max_torque_nm: float, max_angle_rad: float):
        self.kp, self.kd = float(kp), float(kd)
        self.max_torque_nm, self.max_angle_rad = float(max_torque_nm), float(max_angle_rad)

    def update(self, angle_ref_rad: float, angle_rad: float, rate_rad_s: float) -> float:
        """Steering torque [N m]; the setpoint is first clipped to the steering limit."""
        ref = saturate(angle_ref_rad, self.max_angle_rad)
        return saturate(self.kp * (ref - angle_rad) - self.kd * rate_rad_s, self.max_torque_nm)

