"""Seeded uncertainty for studies: measurement noise, an uncertain load, perturbed starts.

Off by default (every sigma 0): the paper scenarios stay exactly as they are. A study
turns them on with the plant's ``noise.*`` parameters:

- measurement noise, Gaussian, independent per channel, robot and step, on what the
  plant publishes (odometry and joint states; the physics itself is untouched):
  position [m], yaw [rad], forward speed [m/s], yaw rate [rad/s], rear-wheel speed
  [rad/s], steering angle [rad];
- load uncertainty u: each robot's true load is its scheduled load times a factor drawn
  uniformly from [1 - u, 1 + u] (the nominal the controllers are tuned for stays the
  scenario's); the factor is fixed for the run;
- initial-pose perturbation: Gaussian offsets of the start position [m] and yaw [rad].

Every draw is a function of (seed, robot index, purpose, step) alone, not of a stream
consumed in order: a state published again for a late reader carries the same noise, and
the same seed gives a bit-identical run. Pure numpy.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

import numpy as np

from formation_base.planar import wrap_angle

# purposes: separate, independent streams per robot
_LOAD, _POSE, _MEASUREMENT = 0, 1, 2
SIGMA_FIELDS = ('odom_position_sigma_m', 'odom_yaw_sigma_rad', 'odom_speed_sigma_m_s',
                'odom_yaw_rate_sigma_rad_s', 'wheel_speed_sigma_rad_s', 'steering_sigma_rad',
                'initial_position_sigma_m', 'initial_yaw_sigma_rad')
MAX_LOAD_UNCERTAINTY = 0.9


@dataclass(frozen=True)
class UncertaintyConfig:
    """The plant's noise.* parameters (see the module docstring); all off by default."""

    seed: int = 0
    odom_position_sigma_m: float = 0.0
    odom_yaw_sigma_rad: float = 0.0
    odom_speed_sigma_m_s: float = 0.0
    odom_yaw_rate_sigma_rad_s: float = 0.0
    wheel_speed_sigma_rad_s: float = 0.0
    steering_sigma_rad: float = 0.0
    load_uncertainty: float = 0.0
    initial_position_sigma_m: float = 0.0
    initial_yaw_sigma_rad: float = 0.0

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field that breaks its rule."""
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) \
                or self.seed < 0:
            raise ValueError(f'noise.seed must be an integer >= 0, got {self.seed!r}')
        for name in SIGMA_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not math.isfinite(value) or value < 0.0:
                raise ValueError(f'noise.{name} must be finite and >= 0, got {value!r}')
        u = self.load_uncertainty
        if isinstance(u, bool) or not isinstance(u, numbers.Real) or not math.isfinite(u) \
                or not 0.0 <= u <= MAX_LOAD_UNCERTAINTY:
            raise ValueError(f'noise.load_uncertainty must be in [0, {MAX_LOAD_UNCERTAINTY}] '
                             f'(a fraction of the load), got {u!r}')

    @property
    def measures_with_noise(self) -> bool:
        return any(getattr(self, n) > 0.0 for n in SIGMA_FIELDS[:6])


def _generator(config: UncertaintyConfig, robot_index: int, purpose: int, step: int = 0):
    return np.random.Generator(np.random.PCG64(
        np.random.SeedSequence([int(config.seed), int(robot_index), purpose, int(step)])))


def load_factor(config: UncertaintyConfig, robot_index: int) -> float:
    """True load / scheduled load of one robot for the whole run: U[1 - u, 1 + u]."""
    u = float(config.load_uncertainty)
    if u == 0.0:
        return 1.0
    return float(_generator(config, robot_index, _LOAD).uniform(1.0 - u, 1.0 + u))


def perturbed_pose(config: UncertaintyConfig, robot_index: int, pose) -> tuple:
    """(x [m], y [m], yaw [rad]) of the start, with the seeded offsets added."""
    x, y, yaw = (float(v) for v in pose)
    if config.initial_position_sigma_m == 0.0 and config.initial_yaw_sigma_rad == 0.0:
        return (x, y, yaw)
    dx, dy, dyaw = _generator(config, robot_index, _POSE).standard_normal(3)
    s = config.initial_position_sigma_m
    return (x + s * float(dx), y + s * float(dy),
            yaw + config.initial_yaw_sigma_rad * float(dyaw))


def measured_state(config: UncertaintyConfig, robot_index: int, step: int, state):
    """The robot's state as its sensors report it at ``step``: a copy of ``state`` (a
    physics RobotState) with the seeded measurement noise added; ``state`` itself when
    every measurement sigma is 0."""
    if not config.measures_with_noise:
        return state
    n = _generator(config, robot_index, _MEASUREMENT, step).standard_normal(7)
    c = config
    return dataclasses.replace(
        state,
        x=state.x + c.odom_position_sigma_m * float(n[0]),
        y=state.y + c.odom_position_sigma_m * float(n[1]),
        yaw=wrap_angle(state.yaw + c.odom_yaw_sigma_rad * float(n[2])),
        v=state.v + c.odom_speed_sigma_m_s * float(n[3]),
        yaw_rate=state.yaw_rate + c.odom_yaw_rate_sigma_rad_s * float(n[4]),
        wheel_speed=state.wheel_speed + c.wheel_speed_sigma_rad_s * float(n[5]),
        steering_angle=state.steering_angle + c.steering_sigma_rad * float(n[6]))
