"""The planar state of a car-like robot, as every package exchanges it (pure)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation_base.checks import finite_array, finite_float


def wrap_angle(angle):
    """Angle [rad] wrapped to (-pi, pi]; scalars give a float, arrays an array.

    Eq. 3's heading error must be wrapped, or a follower a full turn away looks wrong.
    """
    if np.ndim(angle) == 0:
        a = finite_float('angle', angle)
        return float(math.pi - (math.pi - a) % (2.0 * math.pi))
    a = finite_array('angle', angle)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


@dataclass(frozen=True)
class PlanarState:
    """Pose and twist of a car-like robot: rear-axle centre, heading, speed, yaw rate.

    x, y [m] in the world frame; theta [rad] heading (stored as given, not wrapped);
    v [m/s] forward speed (negative when reversing); omega [rad/s] yaw rate.
    """

    x: float
    y: float
    theta: float
    v: float = 0.0
    omega: float = 0.0

    def __post_init__(self):
        for name in ('x', 'y', 'theta', 'v', 'omega'):
            object.__setattr__(self, name, finite_float(name, getattr(self, name)))

    @property
    def pose(self) -> np.ndarray:
        """[x [m], y [m], theta [rad]]."""
        return np.array([self.x, self.y, self.theta])
