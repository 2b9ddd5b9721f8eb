"""Reference trajectories of the formation leader (plain numpy, no ROS).

A trajectory is three independent parts, so that each can change without breaking the
others:

* a *path*: pose and curvature as functions of arc length s [m];
* a *speed profile*: arc length s as a function of motion time tau [s], with the base
  speed u = ds/dtau [m/s] (starts from rest, obeys accel/decel limits);
* a *time warp* tau(t): zero before ``start_time``, slowed to a smooth stop and resumed
  during ``pauses``. The warp only rescales time, so the arc-length parameterisation is
  the same with or without pauses; the reference speed is v = u * dtau/dt.

The reference heading is the path tangent and the yaw rate is omega = v * kappa, so every
trajectory satisfies the car's kinematics (eq. 2 of the paper) with steering
phi = atan(l * kappa), and kappa is kept below the car's max curvature tan(phi_max)/l
times a margin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import numpy as np

from formation_base.parameters import ConfigError
from formation_base.planar import wrap_angle

DEFAULT_WHEELBASE_M = 1.9
DEFAULT_MAX_STEERING_RAD = 0.6
DEFAULT_CURVATURE_MARGIN = 0.8
DEFAULT_MAX_ACCEL = 0.5      # [m/s^2]
DEFAULT_MAX_DECEL = 0.5      # [m/s^2]
MAX_SPEED = 20.0             # [m/s] sanity bound for every speed field
MIN_PAUSE_RAMP_S = 0.1       # [s] shortest slow-down/resume ramp of a pause


class ReferenceState(NamedTuple):
    """Leader reference at one instant: x, y [m], theta [rad], v [m/s], omega [rad/s]."""

    x: float
    y: float
    theta: float
    v: float
    omega: float


# --------------------------------------------------------------------------- checks

def check_number(name: str, value, low: float = -math.inf, high: float = math.inf,
                 low_open: bool = False) -> float:
    """A finite real number in [low, high] (or (low, high]); ConfigError otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(name, f'must be a number, got {value!r} ({type(value).__name__})')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(name, f'must be finite, got {value!r}')
    if value < low or (low_open and value == low) or value > high:
        lo = '(' if low_open else '['
        raise ConfigError(name, f'must be in {lo}{low:g}, {high:g}], got {value:g}')
    return value


def check_vector(name: str, value, length: int) -> tuple:
    """A sequence of ``length`` finite numbers."""
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise ConfigError(name, f'must be a list of {length} numbers, got {value!r}')
    if len(value) != length:
        raise ConfigError(name, f'must have {length} numbers, got {len(value)}')
    return tuple(check_number(f'{name}[{i}]', v) for i, v in enumerate(value))


def check_direction(direction) -> int:
    """+1 (counter-clockwise) or -1 (clockwise); 1.0 and -1.0 are accepted."""
    if isinstance(direction, bool) or not isinstance(direction, (int, float)) \
            or direction not in (1, -1):
        raise ConfigError('direction', f'must be +1 (counter-clockwise) or -1, got {direction!r}')
    return int(direction)


@dataclass(frozen=True)
class CarLimits:
    """What the car can steer: wheelbase l [m], steering limit [rad], safety margin."""

    wheelbase_m: float = DEFAULT_WHEELBASE_M
    max_steering_rad: float = DEFAULT_MAX_STEERING_RAD
    margin: float = DEFAULT_CURVATURE_MARGIN

    def __post_init__(self):
        check_number('wheelbase', self.wheelbase_m, 0.0, 100.0, low_open=True)
        check_number('max_steering_angle', self.max_steering_rad, 0.0, 1.5, low_open=True)
        check_number('curvature_margin', self.margin, 0.0, 1.0, low_open=True)

    @property
    def max_curvature(self) -> float:
        """Largest path curvature a reference may use [1/m]: margin * tan(phi_max) / l."""
        return self.margin * math.tan(self.max_steering_rad) / self.wheelbase_m

    @property
    def min_radius_m(self) -> float:
        return 1.0 / self.max_curvature


# --------------------------------------------------------------------------- paths

class CirclePath:
    """Circle of ``radius`` [m] about ``center``; direction +1 counter-clockwise, -1 not."""

    length = math.inf

    def __init__(self, center, radius_m: float, direction: int, start_angle_rad: float):
        self.center = center
        self.radius = radius_m
        self.direction = direction
        self.start_angle = start_angle_rad

    def pose(self, s_m: float):
        polar = self.start_angle + self.direction * s_m / self.radius
        x = self.center[0] + self.radius * math.cos(polar)
        y = self.center[1] + self.radius * math.sin(polar)
        return x, y, wrap_angle(polar + self.direction * math.pi / 2)

    def curvature(self, s_m: float) -> float:
        return self.direction / self.radius


class LinePath:
    """Unbounded straight line from ``start`` along ``heading`` [rad]."""

    length = math.inf

    def __init__(self, start, heading_rad: float):
        self.start = start
        self.heading = wrap_angle(heading_rad)

    def pose(self, s_m: float):
        return (self.start[0] + s_m * math.cos(self.heading),
                self.start[1] + s_m * math.sin(self.heading), self.heading)

    def curvature(self, s_m: float) -> float:
        return 0.0


# --------------------------------------------------------------------------- profiles

class RampToCruiseProfile:
    """From base speed u0 at (tau0, s0), constant accel (or decel) to ``speed``, then cruise.

    Times before tau0 are answered by ``previous`` (the profile this one continues), so a
    speed change leaves the past of the trajectory untouched.
    """

    def __init__(self, speed: float, accel: float, decel: float, u0: float = 0.0,
                 tau0: float = 0.0, s0: float = 0.0, previous=None):
        self.speed, self.u0, self.tau0, self.s0, self.previous = speed, u0, tau0, s0, previous
        self.accel = accel if speed >= u0 else -decel
        self.ramp_s = (speed - u0) / self.accel if speed != u0 else 0.0
        self.duration = math.inf
        self.peak_speed = max(speed, u0, previous.peak_speed if previous else 0.0)

    def state(self, tau: float):
        """(s [m], u [m/s], du/dtau [m/s^2]) at motion time tau."""
        if tau < self.tau0 and self.previous is not None:
            return self.previous.state(tau)
        dt = max(tau - self.tau0, 0.0)
        if dt < self.ramp_s:
            return (self.s0 + self.u0 * dt + 0.5 * self.accel * dt * dt,
                    self.u0 + self.accel * dt, self.accel)
        s_ramp = self.s0 + 0.5 * (self.u0 + self.speed) * self.ramp_s
        return s_ramp + self.speed * (dt - self.ramp_s), self.speed, 0.0


class GridProfile:
    """Speed profile on an arc-length grid: constant acceleration between nodes.

    Built by the usual forward/backward pass: from speed limits v_lim(s_i) (cruise,
    per-segment and lateral-acceleration limits) and the accel/decel limits, starting at
    ``u0`` and ending at rest at the last node. Between nodes v^2 is linear in s, i.e.
    the acceleration is constant, so s(tau) is exact piecewise-quadratic.
    """

    def __init__(self, s_nodes, v_limits, accel: float, decel: float, u0: float = 0.0,
                 tau0: float = 0.0, previous=None):
        s = np.asarray(s_nodes, dtype=float)
        lim = np.asarray(v_limits, dtype=float)
        ds = np.diff(s)
        # A continuation may start faster than the new limits allow: let it brake at
        # max decel instead of jumping (the speed must stay continuous).
        lim = np.maximum(lim, np.sqrt(np.maximum(u0 ** 2 - 2 * decel * (s - s[0]), 0.0)))
        v = lim.copy()
        v[0] = u0
        v[-1] = 0.0
        for i in range(len(ds)):
            v[i + 1] = min(v[i + 1], math.sqrt(v[i] ** 2 + 2 * accel * ds[i]))
        for i in range(len(ds) - 1, -1, -1):
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * decel * ds[i]))
        v[0] = u0
        dt = 2 * ds / np.maximum(v[:-1] + v[1:], 1e-12)
        self.s_nodes, self.v_nodes = s, v
        self.t_nodes = tau0 + np.concatenate(([0.0], np.cumsum(dt)))
        self.a_nodes = np.diff(v) / np.maximum(dt, 1e-12)
        self.tau0, self.previous = tau0, previous
        self.duration = self.t_nodes[-1]
        self.peak_speed = max(float(v.max()), previous.peak_speed if previous else 0.0)

    def state(self, tau: float):
        """(s [m], u [m/s], du/dtau [m/s^2]) at motion time tau; at rest after the end."""
        if tau < self.tau0 and self.previous is not None:
            return self.previous.state(tau)
        if tau >= self.t_nodes[-1]:
            return float(self.s_nodes[-1]), 0.0, 0.0
        i = int(np.searchsorted(self.t_nodes, max(tau, self.tau0), side='right')) - 1
        i = min(max(i, 0), len(self.a_nodes) - 1)
        dt = max(tau, self.tau0) - self.t_nodes[i]
        a = float(self.a_nodes[i])
        return (float(self.s_nodes[i] + self.v_nodes[i] * dt + 0.5 * a * dt * dt),
                float(self.v_nodes[i] + a * dt), a)


# --------------------------------------------------------------------------- time warp

def _smoothstep(u: float) -> float:
    return u * u * (3.0 - 2.0 * u)


def _smoothstep_integral(u: float) -> float:
    return u ** 3 - 0.5 * u ** 4


@dataclass(frozen=True)
class Pause:
    """Slow down from t_start [s] over ``ramp_s``, stand still ``duration_s``, resume."""

    t_start: float
    duration_s: float
    ramp_s: float

    @property
    def t_end(self) -> float:
        return self.t_start + 2 * self.ramp_s + self.duration_s

    def rate_and_lost(self, t: float):
        """(rate factor in [0, 1], motion time lost so far [s]) at time t."""
        r, d = self.ramp_s, self.duration_s
        dt = t - self.t_start
        if dt <= 0.0:
            return 1.0, 0.0
        if dt < r:
            u = dt / r
            return 1.0 - _smoothstep(u), r * _smoothstep_integral(u)
        if dt < r + d:
            return 0.0, 0.5 * r + (dt - r)
        if dt < 2 * r + d:
            u = (dt - r - d) / r
            return _smoothstep(u), 0.5 * r + d + r * (u - _smoothstep_integral(u))
        return 1.0, r + d


@dataclass(frozen=True)
class TimeWarp:
    """Motion time tau(t): 0 until ``start_time``, then t - start_time minus the pauses."""

    start_time: float = 0.0
    pauses: tuple = field(default_factory=tuple)

    def tau_and_rate(self, t: float):
        """(tau [s], dtau/dt) at time t [s]."""
        if t <= self.start_time:
            return 0.0, 0.0
        tau, rate = t - self.start_time, 1.0
        for pause in self.pauses:
            r, lost = pause.rate_and_lost(t)
            tau -= lost
            rate *= r
        return max(tau, 0.0), rate

    def time_at_tau(self, tau: float) -> float:
        """Earliest t with tau(t) = tau (bisection: tau is non-decreasing)."""
        lo = self.start_time
        hi = self.start_time + tau + sum(p.ramp_s + p.duration_s for p in self.pauses) + 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self.tau_and_rate(mid)[0] < tau:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-9:
                break
        return hi


def pause_ramp_s(peak_speed: float, max_decel: float) -> float:
    """Ramp length that keeps a pause's deceleration within max_decel at peak speed.

    The smoothstep rate factor has slope at most 1.5/ramp, so the braking is at most
    1.5 * v / ramp.
    """
    return max(MIN_PAUSE_RAMP_S, 1.5 * peak_speed / max_decel)


def check_pauses(pauses, start_time: float, ramp_s: float) -> tuple:
    """Validate [(t_start, duration), ...]: ordered, after start_time, not overlapping."""
    if isinstance(pauses, (str, bytes)) or not hasattr(pauses, '__iter__'):
        raise ConfigError('pauses', f'must be a list of (t_start, duration) pairs, got {pauses!r}')
    result = []
    previous_end = start_time
    for i, item in enumerate(pauses):
        if isinstance(item, Pause):
            result.append(item)
            previous_end = item.t_end
            continue
        t0, dur = check_vector(f'pauses[{i}]', item, 2)
        if dur <= 0.0:
            raise ConfigError('pauses', f'pause {i} duration must be > 0 s, got {dur:g}')
        if t0 < previous_end:
            raise ConfigError('pauses', f'pause {i} starts at {t0:g} s, before start_time or '
                              f'the end of the previous pause ({previous_end:g} s incl. '
                              f'{ramp_s:g} s ramps); pauses must be ordered and apart')
        pause = Pause(t0, dur, ramp_s)
        result.append(pause)
        previous_end = pause.t_end
    return tuple(result)


# --------------------------------------------------------------------------- trajectories

class Trajectory:
    """Path + speed profile + time warp; ``state(t)`` is the reference at time t [s]."""

    def __init__(self, path, profile, warp: TimeWarp, max_decel: float):
        self.path, self.profile, self.warp, self.max_decel = path, profile, warp, max_decel

    def arc_length(self, t: float) -> float:
        """Distance travelled along the path by time t [m]."""
        return self.profile.state(self.warp.tau_and_rate(t)[0])[0]

    def state(self, t: float) -> ReferenceState:
        t = check_number('t', t)
        tau, rate = self.warp.tau_and_rate(t)
        s, u, _ = self.profile.state(tau)
        x, y, theta = self.path.pose(s)
        v = u * rate
        return ReferenceState(x, y, theta, v, v * self.path.curvature(s))

    def time_at_arc_length(self, s_m: float) -> float:
        """Earliest time [s] at which the reference reaches arc length s (e.g. a canyon)."""
        s_m = check_number('s', s_m, 0.0)
        lo, hi = 0.0, 1.0
        while self.profile.state(hi)[0] < s_m:
            hi *= 2.0
            if hi > 1e7:
                raise ConfigError('s', f'{s_m:g} m is never reached by this trajectory')
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self.profile.state(mid)[0] < s_m:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-9:
                break
        return self.warp.time_at_tau(hi)

    @property
    def duration(self) -> float:
        """Time [s] at which the reference comes to rest for good (inf if never)."""
        if math.isinf(self.profile.duration):
            return math.inf
        return self.warp.time_at_tau(self.profile.duration)

    def with_warp(self, start_time: float, pauses) -> 'Trajectory':
        """Same path and profile, new start time / pauses (validated)."""
        start_time = check_number('start_time', start_time, 0.0)
        ramp = pause_ramp_s(self.profile.peak_speed, self.max_decel)
        warp = TimeWarp(start_time, check_pauses(pauses, start_time, ramp))
        return Trajectory(self.path, self.profile, warp, self.max_decel)


def _common_kinematics(speed, max_accel, max_decel):
    speed = check_number('speed', speed, 0.0, MAX_SPEED, low_open=True)
    max_accel = check_number('max_accel', max_accel, 0.0, 50.0, low_open=True)
    max_decel = check_number('max_decel', max_decel, 0.0, 50.0, low_open=True)
    return speed, max_accel, max_decel


class CircleTrajectory(Trajectory):
    """Constant-speed circle, started from rest at ``max_accel``.

    ``start_angle`` [rad] is the polar angle of the start point seen from the centre; the
    heading there is start_angle + direction * pi/2.
    """

    def __init__(self, center: Sequence[float], radius: float, speed: float,
                 direction: int = 1, start_angle: float = -math.pi / 2, *,
                 start_time: float = 0.0, pauses=(), max_accel: float = DEFAULT_MAX_ACCEL,
                 max_decel: float = DEFAULT_MAX_DECEL, limits: CarLimits = CarLimits()):
        center = check_vector('center', center, 2)
        radius = check_number('radius', radius, 0.0, 1e5, low_open=True)
        if radius < limits.min_radius_m:
            raise ConfigError('radius', f'must be >= {limits.min_radius_m:.3f} m (the car\'s min '
                              f'turning radius l/tan(phi_max) over margin {limits.margin:g}), '
                              f'got {radius:g}')
        direction = check_direction(direction)
        start_angle = check_number('start_angle', start_angle)
        speed, max_accel, max_decel = _common_kinematics(speed, max_accel, max_decel)
        path = CirclePath(center, radius, direction, start_angle)
        profile = RampToCruiseProfile(speed, max_accel, max_decel)
        base = Trajectory(path, profile, TimeWarp(), max_decel).with_warp(start_time, pauses)
        super().__init__(path, profile, base.warp, max_decel)

    @classmethod
    def from_start_pose(cls, start_pose: Sequence[float], radius: float, speed: float,
                        direction: int = 1, **kwargs) -> 'CircleTrajectory':
        """The circle that starts at pose (x, y, theta) turning towards ``direction``."""
        x, y, theta = check_vector('start_pose', start_pose, 3)
        radius = check_number('radius', radius, 0.0, 1e5, low_open=True)
        direction = check_direction(direction)
        center = (x - direction * radius * math.sin(theta),
                  y + direction * radius * math.cos(theta))
        start_angle = theta - direction * math.pi / 2
        return cls(center, radius, speed, direction, start_angle, **kwargs)


class StraightTrajectory(Trajectory):
    """Straight line from ``start`` along ``heading`` [rad], started from rest."""

    def __init__(self, start: Sequence[float], heading: float, speed: float, *,
                 start_time: float = 0.0, pauses=(), max_accel: float = DEFAULT_MAX_ACCEL,
                 max_decel: float = DEFAULT_MAX_DECEL, limits: CarLimits = CarLimits()):
        start = check_vector('start', start, 2)
        heading = check_number('heading', heading)
        speed, max_accel, max_decel = _common_kinematics(speed, max_accel, max_decel)
        path = LinePath(start, heading)
        profile = RampToCruiseProfile(speed, max_accel, max_decel)
        base = Trajectory(path, profile, TimeWarp(), max_decel).with_warp(start_time, pauses)
        super().__init__(path, profile, base.warp, max_decel)


def continue_at_speed(trajectory: Trajectory, t_now: float, speed: float,
                      max_accel: float, max_decel: float) -> Trajectory:
    """Same path and past; from t_now ramp from the current base speed to ``speed``."""
    speed, max_accel, max_decel = _common_kinematics(speed, max_accel, max_decel)
    tau, _ = trajectory.warp.tau_and_rate(t_now)
    s, u, _ = trajectory.profile.state(tau)
    profile = RampToCruiseProfile(speed, max_accel, max_decel, u0=u, tau0=tau, s0=s,
                                  previous=trajectory.profile)
    return Trajectory(trajectory.path, profile, trajectory.warp, max_decel)
