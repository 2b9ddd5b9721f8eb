"""What a car-like robot can do: is a formation's virtual robot drivable? (pure)

A follower can track its virtual robot only if the virtual robot moves like a car that
the follower could be: forwards (the kinematic law's reverse speed is small and the
inner loop has no reversing manoeuvres), no tighter than the steering allows, no faster
than the speed limit. docs/method.md ("The feasible region") derives the conditions.

* ``steady_turn_feasibility``: the formation (rho, phi) behind a leader on a circle of
  signed radius R (positive: turning left) at speed v. The offset point runs on a circle
  of radius R_v = sqrt(R^2 + 2 R rho sin(phi) + rho^2) about the same centre, at speed
  |omega| R_v, forwards when 1 + rho sin(phi) / R > 0.
* ``virtual_robot_feasibility``: the same three rules on one virtual robot state, as the
  node checks it at every step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

from formation_base.checks import finite_float, positive_float
from formation_base.planar import PlanarState

REVERSING = 'reversing'
STEERING = 'steering'
SPEED = 'speed'
REASON_CODES = (REVERSING, STEERING, SPEED)


@dataclass(frozen=True)
class CarLimits:
    """Limits of the follower: wheelbase l [m], steering limit [rad], top speed [m/s]."""

    wheelbase: float = 1.9
    max_steering_angle: float = 0.6
    max_speed: float = 6.0

    def __post_init__(self):
        positive_float('wheelbase', self.wheelbase)
        steer = positive_float('max_steering_angle', self.max_steering_angle)
        if steer >= math.pi / 2:
            raise ValueError(f'max_steering_angle must be < pi/2, got {steer!r}')
        positive_float('max_speed', self.max_speed)

    @property
    def max_curvature(self) -> float:
        """tan(phi_max) / l [1/m] (eq. 2)."""
        return math.tan(self.max_steering_angle) / self.wheelbase

    @property
    def min_turn_radius(self) -> float:
        """l / tan(phi_max) [m]."""
        return 1.0 / self.max_curvature


@dataclass(frozen=True)
class Feasibility:
    """``feasible`` and, when not, a code (REASON_CODES) and a sentence per reason."""

    feasible: bool
    codes: Tuple[str, ...] = ()
    reasons: Tuple[str, ...] = ()

    @property
    def reason(self) -> str:
        return '; '.join(self.reasons) if self.reasons else 'feasible'


def _result(found) -> Feasibility:
    return Feasibility(not found, tuple(c for c, _ in found), tuple(r for _, r in found))


def offset_turn_radius(turn_radius: float, rho: float, phi: float) -> float:
    """R_v = sqrt(R^2 + 2 R rho sin(phi) + rho^2) [m]: radius of the circle the offset
    point of eq. 1 runs on when the leader drives a circle of signed radius R (positive:
    left turn); inf on a straight."""
    if isinstance(turn_radius, (int, float)) and math.isinf(turn_radius):
        return math.inf
    turn_radius = finite_float('turn_radius', turn_radius)
    rho = positive_float('rho', rho)
    phi = finite_float('phi', phi)
    return math.sqrt(max(turn_radius ** 2 + 2.0 * turn_radius * rho * math.sin(phi)
                         + rho ** 2, 0.0))


def steady_turn_feasibility(turn_radius: float, speed: float, rho: float, phi: float,
                            limits: CarLimits = CarLimits()) -> Feasibility:
    """Can a follower hold (rho [m], phi [rad]) behind a leader driving forwards at
    ``speed`` [m/s] on a circle of signed radius ``turn_radius`` [m] (positive: left
    turn; +-inf: straight)?

    * reversing: the point moves backwards when 1 + rho sin(phi) / R <= 0, i.e. an inner
      robot (phi on the turn's side) whose lateral offset |rho sin(phi)| reaches R;
    * steering: R_v < l / tan(phi_max);
    * speed: |omega| R_v = speed R_v / |R| > max_speed.
    """
    speed = finite_float('speed', speed)
    if speed < 0.0:
        raise ValueError(f'speed must be >= 0 (a leader driving forwards), got {speed!r}')
    rho, phi = positive_float('rho', rho), finite_float('phi', phi)
    if math.isnan(turn_radius) or turn_radius == 0.0:
        raise ValueError(f'turn_radius must be non-zero (inf: straight), got {turn_radius!r}')
    if math.isinf(turn_radius):
        return Feasibility(True)
    found = []
    lateral = rho * math.sin(phi)
    if 1.0 + lateral / turn_radius <= 0.0:
        found.append((REVERSING, f'inner robot: the leader turns with radius '
                      f'{abs(turn_radius):.2f} m, tighter than the lateral offset '
                      f'{abs(lateral):.2f} m, so the point would need reversing'))
    r_v = offset_turn_radius(turn_radius, rho, phi)
    if r_v < limits.min_turn_radius:
        found.append((STEERING, f'turn radius {r_v:.2f} m < the car\'s minimum '
                      f'{limits.min_turn_radius:.2f} m (steering limit '
                      f'{math.degrees(limits.max_steering_angle):.1f} deg, wheelbase '
                      f'{limits.wheelbase:g} m)'))
    v_v = speed * r_v / abs(turn_radius)
    if v_v > limits.max_speed:
        found.append((SPEED, f'speed {v_v:.2f} m/s > max_speed {limits.max_speed:g} m/s '
                      f'(outer robot: radius {r_v:.2f} m against the leader\'s '
                      f'{abs(turn_radius):.2f} m)'))
    return _result(found)


def virtual_robot_feasibility(virtual: PlanarState, leader: PlanarState,
                              limits: CarLimits = CarLimits(), rho: float = math.nan,
                              phi: float = math.nan,
                              min_speed: float = 0.05) -> Feasibility:
    """The rules of ``steady_turn_feasibility`` on one virtual robot state: reversing
    (v_v < 0 while the leader drives forwards faster than ``min_speed`` [m/s]), steering
    (|omega_v| > max_curvature |v_v|, checked when |v_v| > min_speed), speed
    (|v_v| > max_speed). rho, phi [m, rad] (optional) only make the sentence say whether
    an inner robot's offset is the cause.
    """
    min_speed = positive_float('min_speed', min_speed)
    found = []
    if virtual.v < 0.0 and leader.v > min_speed:
        why = f'the virtual robot would need reversing (v_v = {virtual.v:.2f} m/s)'
        if abs(leader.omega) > 1e-9 and math.isfinite(rho) and math.isfinite(phi):
            radius = leader.v / leader.omega
            lateral = rho * math.sin(phi)
            if 1.0 + lateral / radius <= 0.0:
                why += (f': inner robot, the leader turns with radius {abs(radius):.2f} m, '
                        f'tighter than the lateral offset {abs(lateral):.2f} m')
        found.append((REVERSING, why))
    if abs(virtual.v) > min_speed:
        curvature = abs(virtual.omega / virtual.v)
        if curvature > limits.max_curvature * (1.0 + 1e-9):
            found.append((STEERING, f'turn radius {1.0 / curvature:.2f} m < the car\'s '
                          f'minimum {limits.min_turn_radius:.2f} m (steering limit '
                          f'{math.degrees(limits.max_steering_angle):.1f} deg)'))
    if abs(virtual.v) > limits.max_speed:
        found.append((SPEED, f'speed {abs(virtual.v):.2f} m/s > max_speed '
                      f'{limits.max_speed:g} m/s'))
    return _result(found)
