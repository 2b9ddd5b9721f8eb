"""The virtual robot a follower tracks, placed by the formation (rho [m], phi [rad]).

Two variants with the same interface:

* ``PaperVirtualRobot``: eq. 1 as printed; the virtual robot copies the leader's speed,
  heading and yaw rate. On a curve the offset point does not
  move like that, so a steady formation error remains (see steady_state.py). A formation
  switch is a step, as in the paper.
* ``ExactVirtualRobot``: same position (eq. 1), but speed, heading and yaw rate are those
  of the offset point itself, from its analytic derivative, so it is the trajectory of a
  car-like robot and the follower's error goes to zero. A formation switch is a smooth,
  rate-limited transition so these derivatives stay bounded.

phi convention: 0 puts the follower behind the leader, -pi/2 to its left, +pi/2 to its
right.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Deque, Optional, Tuple, Union

import numpy as np

from formation_base.checks import finite_float, positive_float
from formation_base.planar import PlanarState, wrap_angle
from formation_kinematics.steady_state import paper_virtual_robot_steady_error  # noqa: F401
from formation_kinematics.transition import FormationTransition

VARIANTS = ('paper', 'exact')


def _check_formation(rho, phi):
    return positive_float('rho', rho), wrap_angle(finite_float('phi', phi))


def _check_leader(leader) -> PlanarState:
    if not isinstance(leader, PlanarState):
        raise TypeError(f'leader must be a PlanarState, got {type(leader).__name__}')
    return leader


def virtual_position(leader: PlanarState, rho: float, phi: float):
    """(x_v, y_v) [m] = p_L - rho (cos(theta_L + phi), sin(theta_L + phi)), eq. 1."""
    bearing = leader.theta + phi
    return leader.x - rho * math.cos(bearing), leader.y - rho * math.sin(bearing)


def paper_virtual_robot(leader: PlanarState, rho: float, phi: float) -> PlanarState:
    """Virtual robot of eq. 1: offset position, leader's speed, heading and yaw rate.

    omega_v = omega_L is eq. 1's phi_v = phi_L (same speed, same steering).
    """
    leader = _check_leader(leader)
    rho, phi = _check_formation(rho, phi)
    x_v, y_v = virtual_position(leader, rho, phi)
    return PlanarState(x_v, y_v, leader.theta, leader.v, leader.omega)


def exact_virtual_robot(leader: PlanarState, rho: float, phi: float,
                        rho_rate: float = 0.0, phi_rate: float = 0.0,
                        rho_accel: float = 0.0, phi_accel: float = 0.0,
                        leader_accel: float = 0.0, leader_yaw_accel: float = 0.0,
                        min_point_speed: float = 1e-3,
                        previous_heading: Optional[float] = None,
                        rest_speed: float = 1e-2,
                        previous_moving: bool = True) -> PlanarState:
    """The offset point of eq. 1 with the speed, heading and yaw rate it really has.

    In the leader's frame the point's velocity is (a, b) with alpha' = omega_L + phi'
        a = v_L - rho' cos(phi) + rho alpha' sin(phi)
        b =     - rho' sin(phi) - rho alpha' cos(phi)
    v_v = +-|(a, b)| (negative when a < 0: the point moves backwards relative to the
    leader's heading, and the virtual robot reverses), theta_v = theta_L + delta with
    delta the direction of (a, b) (or of -(a, b) when reversing), and
    omega_v = omega_L + delta' with delta' = (a b' - b a') / (a^2 + b^2); the
    denominator is kept >= min_point_speed^2 [m^2/s^2] so omega_v stays bounded where the
    point is (nearly) at rest. Rates: rho' [m/s], phi' [rad/s], rho'' [m/s^2],
    phi'' [rad/s^2], leader v_L' [m/s^2] and omega_L' [rad/s^2].

    ``previous_heading`` [rad] (the last theta_v) keeps theta_v continuous: of the two
    headings along the point's path (forward or reversing) the one nearer to it is taken.
    Without it the sign rule above decides; with it, a point whose velocity swings through
    sideways keeps its heading continuous instead of flipping by pi (and v_v its sign).
    ``previous_moving`` False says the previous heading was kept at rest, not taken from
    motion: the sign rule picks the branch again (a point that stopped and moves off does
    so along the leader's side, not along whatever heading noise left it at rest).

    A point slower than ``rest_speed`` [m/s] is (nearly) at rest and its direction of
    motion is noise (the direction of (a, b) when both are ~0, e.g. behind a leader
    standing still): it keeps ``previous_heading`` (the leader's heading when there is
    none) and turns with the leader, omega_v = omega_L; v_v is the speed, signed by the
    velocity's side of that heading.
    """
    leader = _check_leader(leader)
    rho, phi = _check_formation(rho, phi)
    rho_rate, phi_rate = finite_float('rho_rate', rho_rate), finite_float('phi_rate', phi_rate)
    rho_accel = finite_float('rho_accel', rho_accel)
    phi_accel = finite_float('phi_accel', phi_accel)
    leader_accel = finite_float('leader_accel', leader_accel)
    leader_yaw_accel = finite_float('leader_yaw_accel', leader_yaw_accel)
    min_point_speed = positive_float('min_point_speed', min_point_speed)

    c, s = math.cos(phi), math.sin(phi)
    alpha_rate = leader.omega + phi_rate
    alpha_accel = leader_yaw_accel + phi_accel
    a = leader.v - rho_rate * c + rho * alpha_rate * s
    b = -rho_rate * s - rho * alpha_rate * c
    a_rate = (leader_accel - rho_accel * c + rho_rate * phi_rate * s + rho_rate * alpha_rate * s
              + rho * alpha_accel * s + rho * alpha_rate * phi_rate * c)
    b_rate = (-rho_accel * s - rho_rate * phi_rate * c - rho_rate * alpha_rate * c
              - rho * alpha_accel * c + rho * alpha_rate * phi_rate * s)

    speed = math.hypot(a, b)
    rest_speed = finite_float('rest_speed', rest_speed)
    x_v, y_v = virtual_position(leader, rho, phi)
    if speed < rest_speed:
        theta_v = (leader.theta if previous_heading is None
                   else finite_float('previous_heading', previous_heading))
        along = a * math.cos(theta_v - leader.theta) + b * math.sin(theta_v - leader.theta)
        return PlanarState(x_v, y_v, theta_v, speed if along >= 0.0 else -speed,
                           leader.omega)
    direction = 1.0 if a >= 0.0 else -1.0
    delta = math.atan2(direction * b, direction * a) if speed > 0.0 else 0.0
    if previous_heading is not None:
        previous_heading = finite_float('previous_heading', previous_heading)
        if previous_moving and \
                abs(wrap_angle(leader.theta + delta - previous_heading)) > math.pi / 2:
            direction, delta = -direction, wrap_angle(delta + math.pi)
    theta_v = leader.theta + delta
    if previous_heading is not None:
        theta_v = previous_heading + wrap_angle(theta_v - previous_heading)
    delta_rate = (a * b_rate - b * a_rate) / max(speed ** 2, min_point_speed ** 2)
    return PlanarState(x_v, y_v, theta_v, direction * speed,
                       leader.omega + delta_rate)


class _VirtualRobotBase:
    """Shared validation of the update interface."""

    def _check_time(self, t) -> float:
        t = finite_float('t', t)
        if self._last_t is not None and t < self._last_t:
            raise ValueError(f't must not decrease: got t={t!r} after t={self._last_t!r} '
                             '(call reset() after a time jump)')
        return t


class PaperVirtualRobot(_VirtualRobotBase):
    """Eq. 1 as printed; ``set_formation`` takes effect at once (a step)."""

    def __init__(self, rho: float, phi: float):
        self._rho, self._phi = _check_formation(rho, phi)
        self._last_t: Optional[float] = None

    @property
    def rho(self) -> float:
        """Current distance to the leader [m]."""
        return self._rho

    @property
    def phi(self) -> float:
        """Current bearing from the leader [rad], in (-pi, pi]."""
        return self._phi

    @property
    def target_rho(self) -> float:
        return self._rho

    @property
    def target_phi(self) -> float:
        return self._phi

    @property
    def in_transition(self) -> bool:
        """Always False: the paper's switch is a step."""
        return False

    def set_formation(self, rho: float, phi: float) -> None:
        """New formation, applied as a step from the next update on."""
        self._rho, self._phi = _check_formation(rho, phi)

    def reset(self) -> None:
        """Forget the time history (e.g. after a simulation restart)."""
        self._last_t = None

    def update(self, leader: PlanarState, t: float) -> PlanarState:
        """Virtual robot for the leader state at time t [s] (t must not decrease)."""
        leader = _check_leader(leader)
        t = self._check_time(t)
        self._last_t = t
        return paper_virtual_robot(leader, self._rho, self._phi)


class ExactVirtualRobot(_VirtualRobotBase):
    """Offset point differentiated exactly; formation switches are smooth transitions.

    The leader's acceleration v_L' and yaw acceleration omega_L' enter omega_v; pass them
    to ``update`` if known. Otherwise (``estimate_leader_rates``) they are the slopes of a
    least-squares line through the leader's v and omega over the last ``rate_window_s``
    [s] (robust to odometry noise, lag about half the window), clipped to
    +-max_leader_accel [m/s^2] and +-max_leader_yaw_accel [rad/s^2]; or 0 if not
    estimating. A switch moves rho and phi along quintics with
    |rho'| <= max_rho_rate [m/s] and |phi'| <= max_phi_rate [rad/s], phi the short way
    round, starting at the first update after ``set_formation``.

    The point is at rest (see ``exact_virtual_robot``) below ``rest_speed`` [m/s] or below
    ``rest_noise_factor`` times the noise of its velocity, whichever is larger: the noise
    is the scatter of the leader's v and omega about that same line (sigma_v, sigma_omega),
    sqrt(sigma_v^2 + (rho sigma_omega)^2). Measured odometry of a leader standing still
    is then rest, not motion in a random direction.
    """

    def __init__(self, rho: float, phi: float, max_rho_rate: float = 1.0,
                 max_phi_rate: float = 0.2, estimate_leader_rates: bool = True,
                 rate_window_s: float = 0.5, max_leader_accel: float = 5.0,
                 max_leader_yaw_accel: float = 2.0, min_point_speed: float = 1e-3,
                 rest_speed: float = 1e-2, rest_noise_factor: float = 4.0):
        rho, phi = _check_formation(rho, phi)
        self._rest_speed = positive_float('rest_speed', rest_speed)
        self._rest_noise_factor = positive_float('rest_noise_factor', rest_noise_factor)
        self._formation = FormationTransition(rho, phi, max_rho_rate, max_phi_rate)
        if not isinstance(estimate_leader_rates, bool):
            raise TypeError('estimate_leader_rates must be a bool, got '
                            f'{type(estimate_leader_rates).__name__}')
        self._estimating = estimate_leader_rates
        self._window = positive_float('rate_window_s', rate_window_s)
        self._max_accel = positive_float('max_leader_accel', max_leader_accel)
        self._max_yaw_accel = positive_float('max_leader_yaw_accel', max_leader_yaw_accel)
        self._min_point_speed = positive_float('min_point_speed', min_point_speed)
        self._clear_history()

    # -- formation ---------------------------------------------------------------------
    @property
    def rho(self) -> float:
        """Distance to the leader [m] in effect at the last update."""
        return self._formation.rho(self._now())

    @property
    def phi(self) -> float:
        """Bearing from the leader [rad] in effect at the last update, in (-pi, pi]."""
        return self._formation.phi(self._now())

    @property
    def target_rho(self) -> float:
        return self._formation.target[0]

    @property
    def target_phi(self) -> float:
        return self._formation.target[1]

    @property
    def in_transition(self) -> bool:
        """True while a formation switch is pending or under way."""
        return self._formation.in_transition(self._now())

    @property
    def leader_rate_estimates(self):
        """Current (v_L' [m/s^2], omega_L' [rad/s^2]) estimates."""
        return self._accel_estimate, self._yaw_accel_estimate

    def set_formation(self, rho: float, phi: float) -> None:
        """Move to a new formation smoothly, starting at the next update."""
        self._formation.switch_to(*_check_formation(rho, phi))

    def reset(self) -> None:
        """Forget the time history; a pending or running switch completes at once."""
        self._formation.complete()
        self._clear_history()

    def _clear_history(self) -> None:
        self._last_t: Optional[float] = None
        self._leader_history: Deque[Tuple[float, float, float]] = deque()
        self._last_output: Optional[PlanarState] = None
        self._accel_estimate = 0.0
        self._yaw_accel_estimate = 0.0
        self._leader_noise = (0.0, 0.0)   # (sigma_v [m/s], sigma_omega [rad/s])
        self._moving = False              # the last output's heading came from motion

    def _now(self) -> float:
        return self._last_t if self._last_t is not None else -math.inf

    # -- the step -------------------------------------------------------------------------
    def update(self, leader: PlanarState, t: float, leader_accel: Optional[float] = None,
               leader_yaw_accel: Optional[float] = None) -> PlanarState:
        """Virtual robot for the leader state at time t [s] (t must not decrease).

        A repeated t returns the previous output unchanged.
        """
        leader = _check_leader(leader)
        t = self._check_time(t)
        if leader_accel is not None:
            leader_accel = finite_float('leader_accel', leader_accel)
        if leader_yaw_accel is not None:
            leader_yaw_accel = finite_float('leader_yaw_accel', leader_yaw_accel)
        if self._last_t is not None and t == self._last_t and self._last_output is not None:
            return self._last_output

        self._estimate_leader_rates(leader, t)
        self._formation.start(t, first=self._last_t is None)
        (rho, rho_rate, rho_accel), (phi, phi_rate, phi_accel) = self._formation.state(t)
        rest_speed = self.rest_speed_now(rho)
        out = exact_virtual_robot(
            leader, rho, phi, rho_rate, phi_rate, rho_accel, phi_accel,
            self._accel_estimate if leader_accel is None else leader_accel,
            self._yaw_accel_estimate if leader_yaw_accel is None else leader_yaw_accel,
            self._min_point_speed,
            None if self._last_output is None else self._last_output.theta,
            rest_speed, self._moving)
        self._moving = abs(out.v) >= rest_speed   # |v_v| is the point's speed either way
        self._last_t, self._last_output = t, out
        return out

    def rest_speed_now(self, rho: float) -> float:
        """Speed [m/s] below which the point at distance rho [m] counts as at rest."""
        sigma_v, sigma_omega = self._leader_noise
        return max(self._rest_speed,
                   self._rest_noise_factor * math.hypot(sigma_v, rho * sigma_omega))

    def _estimate_leader_rates(self, leader: PlanarState, t: float) -> None:
        """The line through the leader's recent (v, omega): its slopes (the rates, if
        estimating) and the scatter about it (the noise)."""
        history = self._leader_history
        history.append((t, leader.v, leader.omega))
        while history and history[0][0] < t - self._window - 1e-9:
            history.popleft()
        if len(history) < 2:
            return
        samples = np.array(history)
        dt = samples[:, 0] - samples[:, 0].mean()
        centred = samples[:, 1:] - samples[:, 1:].mean(axis=0)
        slopes = dt @ centred / (dt @ dt)
        if len(history) > 2:
            residuals = centred - np.outer(dt, slopes)
            sigma = np.sqrt((residuals ** 2).sum(axis=0) / (len(history) - 2))
            self._leader_noise = (float(sigma[0]), float(sigma[1]))
        if not self._estimating:
            return
        self._accel_estimate = float(np.clip(slopes[0], -self._max_accel, self._max_accel))
        self._yaw_accel_estimate = float(np.clip(slopes[1], -self._max_yaw_accel,
                                                 self._max_yaw_accel))


VirtualRobot = Union[PaperVirtualRobot, ExactVirtualRobot]


def make_virtual_robot(variant: str, rho: float, phi: float, **kw) -> VirtualRobot:
    """A virtual robot by name: 'paper' (eq. 1 as printed) or 'exact'."""
    classes = {'paper': PaperVirtualRobot, 'exact': ExactVirtualRobot}
    if variant not in classes:
        raise ValueError(f"variant must be one of {', '.join(repr(v) for v in VARIANTS)}, "
                         f"got {variant!r}")
    return classes[variant](rho, phi, **kw)
