"""Chains (convoys): a follower whose leader is itself a follower (pure).

What the virtual robot of such a follower is built from is the ``chain_reference``
option of the virtual_robot node (docs/method.md, "Chains"):

* ``odom``: the leader's measured odometry, placed by eq. 1 (as for a head leader).
  The leader's tracking error enters the follower's reference, so errors can grow
  robot by robot down the chain.
* ``reference``: the leader's own virtual robot (its reference, ``virtual_odom``), placed
  by eq. 1 (exact variant): the leader's tracking error is not passed on.
* ``path``: the leader's reference, followed along its path at an arc-length delay of
  rho cos(phi) (and rho sin(phi) to the side): every robot of a column drives the same
  path, so a turn is not cut shorter robot by robot.
* ``odom_path``: the leader's measured path at an arc-length delay.
* ``smooth_path``: as ``path``, on the leader's reference path averaged over a window of
  arc length (``smoothed_path_point``): each robot of a column drives a slightly
  smoother path than the one ahead, so its tracking error is smaller, not the same.

``PathFollowingVirtualRobot`` is the path-following virtual robot
(``path_following_virtual_robot`` the equation), with the update interface of
``ExactVirtualRobot``.
"""
from __future__ import annotations

import bisect
import math
from typing import List, Optional

from formation_base.checks import finite_float, positive_float
from formation_base.planar import PlanarState, wrap_angle
from formation_kinematics.transition import FormationTransition

CHAIN_REFERENCES = ('odom', 'reference', 'path', 'odom_path', 'smooth_path')
# What each option reads from the leader: its odometry or its reference (virtual_odom).
READS_LEADER_REFERENCE = {'odom': False, 'reference': True, 'path': True, 'odom_path': False,
                          'smooth_path': True}
FOLLOWS_PATH = {'odom': False, 'reference': False, 'path': True, 'odom_path': True,
                'smooth_path': True}
# The arc-length window [m] of smooth_path (0 for the other options: the raw path).
DEFAULT_SMOOTHING_M = 4.0


class LeaderPath:
    """The leader's path as driven: samples (s, x, y, theta, kappa) by arc length s [m].

    theta is kept continuous (unwrapped), kappa = omega / v [1/m] of the sample (0 below
    ``min_speed`` [m/s], where the heading of the previous sample is kept too). Samples
    closer than ``min_step`` [m] to the last one are not added (the leader at rest). Samples more than ``history_m`` [m] behind the newest are
    dropped.
    """

    def __init__(self, history_m: float = 250.0, min_step: float = 1e-4,
                 min_speed: float = 0.05):
        self._history = positive_float('history_m', history_m)
        self._min_step = positive_float('min_step', min_step)
        self._min_speed = positive_float('min_speed', min_speed)
        self.clear()

    def clear(self) -> None:
        self.s: List[float] = []
        self._x: List[float] = []
        self._y: List[float] = []
        self._theta: List[float] = []
        self._kappa: List[float] = []

    def __len__(self) -> int:
        return len(self.s)

    @property
    def length(self) -> float:
        """Arc length [m] of the newest sample (0 when empty)."""
        return self.s[-1] if self.s else 0.0

    def add(self, state: PlanarState) -> None:
        moving = abs(state.v) > self._min_speed
        kappa = state.omega / state.v if moving else 0.0
        if not self.s:
            self.s.append(0.0)
        else:
            step = math.hypot(state.x - self._x[-1], state.y - self._y[-1])
            if step < self._min_step:
                return       # at rest: the path is unchanged
            self.s.append(self.s[-1] + step)
        # Below min_speed the heading of a reference is not reliable (the exact virtual
        # robot's direction of a point nearly at rest): the path keeps the previous one.
        if not self._theta:
            theta = state.theta
        elif moving:
            theta = self._theta[-1] + wrap_angle(state.theta - self._theta[-1])
        else:
            theta = self._theta[-1]
        self._x.append(state.x)
        self._y.append(state.y)
        self._theta.append(theta)
        self._kappa.append(kappa)
        if self.s[-1] - self.s[0] > 2.0 * self._history:
            cut = bisect.bisect_left(self.s, self.s[-1] - self._history)
            for column in (self.s, self._x, self._y, self._theta, self._kappa):
                del column[:cut]

    def at(self, s: float):
        """(x, y, theta, kappa) at arc length s [m], linear between samples; before the
        first sample, the straight line behind it (kappa 0); after the newest, the
        newest sample's tangent line ahead of it."""
        if not self.s:
            raise ValueError('the leader path is empty')
        s = finite_float('s', s)
        if s <= self.s[0] or len(self.s) == 1:
            i, j = 0, 0
        elif s >= self.s[-1]:
            i, j = len(self.s) - 1, len(self.s) - 1
        else:
            j = bisect.bisect_right(self.s, s)
            i = j - 1
        if i == j:
            extra = s - self.s[i]
            th = self._theta[i]
            return (self._x[i] + extra * math.cos(th), self._y[i] + extra * math.sin(th), th,
                    0.0 if extra != 0.0 else self._kappa[i])
        w = (s - self.s[i]) / (self.s[j] - self.s[i])
        return (self._x[i] + w * (self._x[j] - self._x[i]),
                self._y[i] + w * (self._y[j] - self._y[i]),
                self._theta[i] + w * (self._theta[j] - self._theta[i]),
                self._kappa[i] + w * (self._kappa[j] - self._kappa[i]))


def smoothed_path_point(path: LeaderPath, s: float, window_m: float = 0.0,
                        step_m: float = 0.05):
    """The leader's path averaged over arc length: (x, y, theta, kappa, g) at s [m].

    With a window W = ``window_m`` [m] > 0, the point is the mean of the path over
    [s - W/2, s + W/2] (x, y and the continuous theta, by the trapezoidal rule at about
    ``step_m`` [m]), and the derivatives along s are those of the mean path:
        g = |p(s + W/2) - p(s - W/2)| / W          (its speed per unit of s, <= 1)
        kappa = (theta(s + W/2) - theta(s - W/2)) / (W g)
    On a circle of radius R the mean lies W^2 / (24 R) inside it (to second order) with
    the circle's curvature; a clothoid's curvature ramp of length L becomes a smooth one
    of length L + W. Beyond the path's ends ``LeaderPath.at``'s straight lines are
    averaged. W = 0: ``path.at(s)`` and g = 1 (the raw path).
    """
    window_m = finite_float('window_m', window_m)
    if window_m < 0.0:
        raise ValueError(f'window_m must be >= 0, got {window_m!r}')
    if window_m == 0.0:
        return path.at(s) + (1.0,)
    s = finite_float('s', s)
    n = max(2, int(math.ceil(window_m / positive_float('step_m', step_m))))
    lo, hi = s - 0.5 * window_m, s + 0.5 * window_m
    sx = sy = sth = 0.0
    for k in range(n + 1):
        x, y, th, _ = path.at(lo + window_m * k / n)
        w = 0.5 if k in (0, n) else 1.0
        sx, sy, sth = sx + w * x, sy + w * y, sth + w * th
    x0, y0, th0, _ = path.at(lo)
    x1, y1, th1, _ = path.at(hi)
    g = math.hypot(x1 - x0, y1 - y0) / window_m
    kappa = (th1 - th0) / (window_m * g) if g > 0.0 else 0.0
    return sx / n, sy / n, sth / n, kappa, g


def path_following_virtual_robot(path: LeaderPath, leader_speed: float, rho: float,
                                 phi: float, rho_rate: float = 0.0, phi_rate: float = 0.0,
                                 previous_delta: Optional[float] = None, dt: float = 0.0,
                                 window_m: float = 0.0):
    """The virtual robot on the leader's path, (state, delta).

    The point lies on the path at arc length s* = s_L - rho cos(phi) (s_L the leader's
    newest sample) and d = -rho sin(phi) [m] to its left (the same offsets as eq. 1 on a
    straight). Moving with the path point, s*' = v_L - (rho cos(phi))' and
    d' = -(rho sin(phi))', its velocity along and across the path tangent is
    (a, b) = (s*' (1 - kappa(s*) d), d'), so
        v_v = +-|(a, b)|,  theta_v = theta(s*) + delta,  delta = atan2(b, a),
        omega_v = s*' kappa(s*) + delta'
    with delta' the difference of delta against ``previous_delta`` over ``dt`` [s] (0 when
    not given; delta is 0 when rho and phi are constant). a <= 0 (1 - kappa d <= 0: an
    inner robot whose offset reaches the turn's radius) means reversing.
    With ``window_m`` > 0 the path is the leader's averaged over that arc length
    (``smoothed_path_point``: x, y, theta, kappa of the mean path and its speed g per
    unit of s, so s*' becomes s*' g); 0 is the raw path.
    """
    rho, phi = positive_float('rho', rho), wrap_angle(finite_float('phi', phi))
    leader_speed = finite_float('leader_speed', leader_speed)
    c, s_ = math.cos(phi), math.sin(phi)
    s_star = path.length - rho * c
    x, y, theta, kappa, g = smoothed_path_point(path, s_star, window_m)
    d = -rho * s_
    s_rate = (leader_speed - (rho_rate * c - rho * s_ * phi_rate)) * g
    d_rate = -(rho_rate * s_ + rho * c * phi_rate)
    a = s_rate * (1.0 - kappa * d)
    b = d_rate
    direction = 1.0 if a >= 0.0 else -1.0
    delta = math.atan2(direction * b, direction * a) if (a or b) else 0.0
    delta_rate = 0.0
    if previous_delta is not None and dt > 0.0:
        delta_rate = wrap_angle(delta - previous_delta) / dt
    x_v, y_v = x - d * math.sin(theta), y + d * math.cos(theta)
    state = PlanarState(x_v, y_v, theta + delta, direction * math.hypot(a, b),
                        s_rate * kappa + delta_rate)
    return state, delta


class PathFollowingVirtualRobot:
    """A virtual robot that follows the leader's path at an arc-length delay.

    Same interface as ``ExactVirtualRobot``: ``update(leader, t)`` with the leader's
    state (its reference for ``chain_reference: path``, its odometry for ``odom_path``);
    formation switches are quintic transitions with |rho'| <= max_rho_rate [m/s],
    |phi'| <= max_phi_rate [rad/s]. Until the leader has driven rho cos(phi), the point
    lies on the straight line behind the leader's first pose. ``smoothing_m`` [m]: the
    arc-length window of ``smoothed_path_point`` (0: the raw path, option ``path``).
    """

    def __init__(self, rho: float, phi: float, max_rho_rate: float = 1.0,
                 max_phi_rate: float = 0.2, history_m: float = 250.0,
                 smoothing_m: float = 0.0):
        rho = positive_float('rho', rho)
        self._smoothing = finite_float('smoothing_m', smoothing_m)
        if self._smoothing < 0.0:
            raise ValueError(f'smoothing_m must be >= 0, got {smoothing_m!r}')
        phi = wrap_angle(finite_float('phi', phi))
        self._formation = FormationTransition(rho, phi, max_rho_rate, max_phi_rate)
        self._path = LeaderPath(history_m)
        self._last_t: Optional[float] = None
        self._last_output: Optional[PlanarState] = None
        self._delta: Optional[float] = None

    def _now(self) -> float:
        return self._last_t if self._last_t is not None else -math.inf

    @property
    def rho(self) -> float:
        return self._formation.rho(self._now())

    @property
    def phi(self) -> float:
        return self._formation.phi(self._now())

    @property
    def target_rho(self) -> float:
        return self._formation.target[0]

    @property
    def target_phi(self) -> float:
        return self._formation.target[1]

    @property
    def in_transition(self) -> bool:
        return self._formation.in_transition(self._now())

    def set_formation(self, rho: float, phi: float) -> None:
        self._formation.switch_to(positive_float('rho', rho), wrap_angle(finite_float('phi', phi)))

    def reset(self) -> None:
        """Forget the path and the time history; a switch completes at once."""
        self._formation.complete()
        self._path.clear()
        self._last_t, self._last_output, self._delta = None, None, None

    def update(self, leader: PlanarState, t: float) -> PlanarState:
        if not isinstance(leader, PlanarState):
            raise TypeError(f'leader must be a PlanarState, got {type(leader).__name__}')
        t = finite_float('t', t)
        if self._last_t is not None:
            if t < self._last_t:
                raise ValueError(f't must not decrease: got t={t!r} after t={self._last_t!r}')
            if t == self._last_t and self._last_output is not None:
                return self._last_output
        self._formation.start(t, first=self._last_t is None)
        self._path.add(leader)
        (rho, rho_rate, _), (phi, phi_rate, _) = self._formation.state(t)
        dt = t - self._last_t if self._last_t is not None else 0.0
        out, self._delta = path_following_virtual_robot(
            self._path, leader.v, rho, phi, rho_rate, phi_rate, self._delta, dt,
            self._smoothing)
        self._last_t, self._last_output = t, out
        return out
