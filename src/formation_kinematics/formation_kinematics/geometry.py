"""Planar geometry of the virtual robot and the kinematic controller.

The planar state and angle wrapping live in formation_base.planar (every package
exchanges them); this module adds what only the kinematics needs.
"""
from __future__ import annotations

import numpy as np

from formation_base.checks import finite_array, finite_float


def sin_over_x(x):
    """sin(x)/x, equal to 1 at x = 0 (the factor sin(theta_e)/theta_e of eq. 5).

    ``np.sinc`` is the normalised sinc sin(pi x)/(pi x), hence the scaling.
    """
    if np.ndim(x) == 0:
        return float(np.sinc(finite_float('x', x) / np.pi))
    return np.sinc(finite_array('x', x) / np.pi)
