"""The robot, stated once: physical parameters of the heavy car-like robot (pure).

The plant builds its PyBullet model from these; the inner loop derives its priors (mass
range, nominal g0, torque limits, the factory drive modules' gains) from the same values,
so the controller's idea of the robot cannot drift from the simulated one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from formation_base.checks import finite_float


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of one robot (defaults: the heavy robot of the project)."""

    wheelbase_m: float = 1.9
    track_m: float = 1.6
    wheel_radius_m: float = 0.4
    wheel_width_m: float = 0.3
    chassis_mass_kg: float = 800.0           # without load
    chassis_length_m: float = 3.0
    chassis_width_m: float = 1.8
    chassis_height_m: float = 0.8
    chassis_above_axle_m: float = 0.3        # box centre above the axle line
    wheel_mass_kg: float = 30.0              # each of four
    knuckle_mass_kg: float = 5.0             # each of two front steering knuckles
    front_axle_mass_kg: float = 20.0         # the pivoting front axle beam
    front_axle_roll_limit_rad: float = 0.3   # its roll travel either way
    max_steering_angle_rad: float = 0.6      # bicycle-equivalent angle phi
    # total, split over the two rear wheels; 2500 N m (6.25 kN at the rear contacts) leaves
    # the tyres margin for cornering: at 4000 N m the rear wheels spun up in turns
    max_drive_torque_nm: float = 2500.0
    max_brake_torque_nm: float = 8000.0      # total friction-brake torque, all four wheels
    steering_inertia_kg_m2: float = 4.0      # rack J
    steering_damping_nms_per_rad: float = 40.0  # rack b
    max_steering_torque_nm: float = 400.0
    rolling_resistance_coeff: float = 0.015
    rolling_resistance_speed_m_s: float = 0.05  # tanh smoothing scale near v = 0
    tyre_friction: float = 0.9
    chassis_friction: float = 0.5
    knuckle_max_force_nm: float = 50000.0    # POSITION_CONTROL force on each knuckle
    nominal_load_kg: float = 2000.0          # load the drive modules are tuned for

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field that breaks its rule."""
        for f in fields(self):
            finite_float(f'params.{f.name}', getattr(self, f.name))
        non_negative = {'rolling_resistance_coeff', 'steering_damping_nms_per_rad', 'nominal_load_kg'}
        for f in fields(self):
            value = float(getattr(self, f.name))
            if f.name in non_negative:
                if value < 0.0:
                    raise ValueError(f'params.{f.name} must be >= 0, got {value!r}')
            elif value <= 0.0:
                raise ValueError(f'params.{f.name} must be > 0, got {value!r}')
        if self.max_steering_angle_rad >= 1.2:
            raise ValueError('params.max_steering_angle_rad must be < 1.2 rad, got '
                             f'{self.max_steering_angle_rad!r}')
        if 0.5 * self.track_m * math.tan(self.max_steering_angle_rad) >= self.wheelbase_m:
            raise ValueError('params.max_steering_angle_rad too large for the Ackermann split: '
                             '(track/2) tan(max) must be < wheelbase')
        if self.wheel_width_m >= self.track_m:
            raise ValueError(f'params.wheel_width_m must be < params.track_m ({self.track_m!r} m), '
                             f'got {self.wheel_width_m!r}')
        if self.chassis_above_axle_m - 0.5 * self.chassis_height_m <= -self.wheel_radius_m:
            raise ValueError('params.chassis_above_axle_m too small: the chassis box would reach '
                             'the ground (box bottom must stay above the wheels\' contact points)')

    def wheel_spin_inertia_kg_m2(self) -> float:
        """Moment of inertia [kg m^2] of one wheel (solid cylinder) about its axle."""
        return 0.5 * self.wheel_mass_kg * self.wheel_radius_m ** 2

    def unloaded_mass_kg(self) -> float:
        """Mass [kg] of the robot without load: chassis, four wheels, two knuckles and
        the front axle beam."""
        return (self.chassis_mass_kg + 4.0 * self.wheel_mass_kg + 2.0 * self.knuckle_mass_kg
                + self.front_axle_mass_kg)

    def total_mass_kg(self, load_kg: float) -> float:
        """Mass [kg] of the whole robot carrying ``load_kg``."""
        return self.unloaded_mass_kg() + load_kg

    def effective_translational_mass_kg(self, load_kg: float) -> float:
        """Mass [kg] seen by a longitudinal force: total mass plus the four wheels'
        spin inertia reflected through the radius (I / r^2 each)."""
        return self.total_mass_kg(load_kg) + 4.0 * self.wheel_spin_inertia_kg_m2() / self.wheel_radius_m ** 2

    def rear_axle_in_chassis(self) -> tuple:
        """Rear-axle centre [m] in the chassis (box-centre) frame."""
        return (-0.5 * self.wheelbase_m, 0.0, -self.chassis_above_axle_m)

    def chassis_centre_height_m(self) -> float:
        """Height [m] of the chassis box centre above flat ground when resting."""
        return self.wheel_radius_m + self.chassis_above_axle_m


def tuned_drive_gains(effective_mass_kg: float, wheel_radius_m: float,
                      steering_inertia_kg_m2: float, steering_damping_nms_per_rad: float,
                      speed_bandwidth_rad_s: float = 2.0,
                      steering_bandwidth_rad_s: float = 12.0) -> dict:
    """Gains of the robot's own drive modules: both loops at a critically damped double pole.

    Speed loop: r M v' = tau, tau = kp e + ki int(e) gives s^2 + (kp / rM) s + ki / rM, so
    kp = 2 w rM, ki = w^2 rM. Steering: J phi'' + (b + kd) phi' + kp phi = kp phi_ref, so
    kp = J w^2, kd = 2 J w - b (not below 0). Returns speed_kp, speed_ki, steer_kp, steer_kd.
    """
    rm = wheel_radius_m * effective_mass_kg
    w, ws = speed_bandwidth_rad_s, steering_bandwidth_rad_s
    return dict(speed_kp=2.0 * w * rm, speed_ki=w * w * rm,
                steer_kp=steering_inertia_kg_m2 * ws * ws,
                steer_kd=max(0.0, 2.0 * steering_inertia_kg_m2 * ws
                             - steering_damping_nms_per_rad))


def factory_drive_gains(params: RobotParams) -> dict:
    """The drive modules' gains as the factory tuned them: for the nominal load."""
    return tuned_drive_gains(params.effective_translational_mass_kg(params.nominal_load_kg),
                             params.wheel_radius_m, params.steering_inertia_kg_m2,
                             params.steering_damping_nms_per_rad)
