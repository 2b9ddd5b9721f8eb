"""Waypoint routes a car can follow: clothoid-arc-clothoid corners and a speed profile.

Each corner of the polyline is replaced by a symmetric blend: a clothoid (curvature
linear in arc length from 0 to kappa), a circular arc (kappa), a clothoid back to 0. The
path curvature is therefore continuous and bounded by the car's max curvature times a
margin, so the steering angle atan(l kappa) never jumps. The speed profile slows down
for corners (v^2 |kappa| <= max lateral accel), respects accel/decel limits, starts
from rest and ends at rest on the last waypoint.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from formation_base.parameters import ConfigError
from formation_base.planar import wrap_angle

from leader_planner.trajectories import (
    DEFAULT_MAX_ACCEL, DEFAULT_MAX_DECEL, MAX_SPEED, CarLimits, GridProfile,
    TimeWarp, Trajectory, check_number, check_vector)

DEFAULT_CORNER_RADIUS_M = 6.0
DEFAULT_TRANSITION_LENGTH_M = 3.0
DEFAULT_MAX_LATERAL_ACCEL = 0.5   # [m/s^2]
MAX_TURN_RAD = math.radians(170.0)
PROFILE_STEP_M = 0.1              # grid spacing of the speed profile [m]
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


class Piece(NamedTuple):
    """A path piece with curvature linear in arc length, from kappa0 to kappa1."""

    s0: float
    length: float
    x0: float
    y0: float
    theta0: float
    kappa0: float
    kappa1: float


def _heading_along(piece: Piece, ds):
    """Heading theta(ds) [rad]: integral of the linear curvature."""
    rate = (piece.kappa1 - piece.kappa0) / piece.length if piece.length > 0 else 0.0
    return piece.theta0 + piece.kappa0 * ds + 0.5 * rate * ds * ds


def pose_along_piece(piece: Piece, ds: float):
    """(x, y, theta) at distance ds into a piece: closed form for lines and arcs, else
    16-point Gauss-Legendre quadrature of (cos theta, sin theta) per <= 2 m."""
    theta = _heading_along(piece, ds)
    if ds <= 0.0:
        return piece.x0, piece.y0, piece.theta0
    if piece.kappa0 == piece.kappa1:
        k = piece.kappa0
        if abs(k) < 1e-12:
            return (piece.x0 + ds * math.cos(piece.theta0),
                    piece.y0 + ds * math.sin(piece.theta0), theta)
        return (piece.x0 + (math.sin(theta) - math.sin(piece.theta0)) / k,
                piece.y0 - (math.cos(theta) - math.cos(piece.theta0)) / k, theta)
    n_sub = max(1, math.ceil(ds / 2.0))
    edges = np.linspace(0.0, ds, n_sub + 1)
    half = 0.5 * np.diff(edges)
    mids = 0.5 * (edges[:-1] + edges[1:])
    nodes = (mids[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    weights = (half[:, None] * _GL_W[None, :]).ravel()
    th = _heading_along(piece, nodes)
    return (piece.x0 + float(weights @ np.cos(th)), piece.y0 + float(weights @ np.sin(th)),
            theta)


def corner_shape(turn_rad: float, radius_m: float, transition_m: float):
    """Symmetric clothoid-arc-clothoid blend turning by |turn_rad|.

    Returns (kappa [1/m], clothoid length [m], arc length [m], tangent length [m]): the
    tangent length is the distance from the corner vertex back to where the blend leaves
    the incoming straight (and on to where it joins the outgoing one).
    """
    turn = abs(turn_rad)
    kappa = 1.0 / radius_m
    if kappa * transition_m >= turn:          # clothoids alone turn far enough
        kappa = turn / transition_m
        arc = 0.0
    else:
        arc = (turn - kappa * transition_m) / kappa
    clothoid = Piece(0.0, transition_m, 0.0, 0.0, 0.0, 0.0, kappa)
    x, y, th = pose_along_piece(clothoid, transition_m)
    half_arc = Piece(0.0, 0.5 * arc, x, y, th, kappa, kappa)
    xm, ym, _ = pose_along_piece(half_arc, 0.5 * arc)
    tangent = xm + ym * math.tan(0.5 * turn)
    return kappa, transition_m, arc, tangent


class RoutePath:
    """Polyline through ``waypoints`` with blended corners; arc length s in [0, length]."""

    def __init__(self, waypoints, corner_radius_m: float, transition_m: float,
                 limits: CarLimits):
        pts = np.asarray(waypoints, dtype=float)
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        headings = np.arctan2(seg[:, 1], seg[:, 0])
        n_seg = len(seg_len)
        turns = [wrap_angle(headings[i + 1] - headings[i]) for i in range(n_seg - 1)]
        shapes, tangents = [], []
        for i, turn in enumerate(turns):
            if abs(turn) > MAX_TURN_RAD:
                raise ConfigError('waypoints', f'turn at waypoint {i + 1} is '
                                  f'{math.degrees(turn):.1f} deg; at most 170 deg is allowed')
            if abs(turn) < 1e-9:
                shapes.append(None)
                tangents.append(0.0)
                continue
            shape = corner_shape(turn, corner_radius_m, transition_m)
            # Each corner may use half of an interior segment, or all of an end segment.
            room_in = seg_len[i] * (1.0 if i == 0 else 0.5)
            room_out = seg_len[i + 1] * (1.0 if i + 1 == n_seg - 1 else 0.5)
            scale = min(1.0, room_in / shape[3], room_out / shape[3])
            kappa = shape[0] / scale
            if kappa > limits.max_curvature * (1 + 1e-9):
                raise ConfigError('waypoints', f'corner at waypoint {i + 1} '
                                  f'({pts[i + 1, 0]:g}, {pts[i + 1, 1]:g}) needs '
                                  f'{shape[3]:.2f} m of straight on each side for a '
                                  f'{1 / kappa:.2f} m min radius >= {limits.min_radius_m:.2f} m;'
                                  ' move the waypoints apart')
            shapes.append((math.copysign(kappa, turn), shape[1] * scale, shape[2] * scale))
            tangents.append(shape[3] * scale)
        self.waypoints = pts
        self.pieces = []
        self.segment_ends = []   # arc length where each segment's speed stops applying
        x, y = pts[0]
        theta = float(headings[0])
        s = 0.0
        for i in range(n_seg):
            t_in = tangents[i - 1] if i > 0 else 0.0
            t_out = tangents[i] if i < n_seg - 1 else 0.0
            x, y, theta, s = self._add(s, max(seg_len[i] - t_in - t_out, 0.0),
                                       x, y, theta, 0.0, 0.0)
            if i < n_seg - 1 and shapes[i] is not None:
                kappa, clothoid, arc = shapes[i]
                x, y, theta, s = self._add(s, clothoid, x, y, theta, 0.0, kappa)
                x, y, theta, s = self._add(s, 0.5 * arc, x, y, theta, kappa, kappa)
                self.segment_ends.append(s)
                x, y, theta, s = self._add(s, 0.5 * arc, x, y, theta, kappa, kappa)
                x, y, theta, s = self._add(s, clothoid, x, y, theta, kappa, 0.0)
            else:
                self.segment_ends.append(s)
        self.length = s
        self._starts = np.array([p.s0 for p in self.pieces])

    def _add(self, s, length, x, y, theta, kappa0, kappa1):
        if length <= 0.0:
            return x, y, theta, s
        piece = Piece(s, float(length), float(x), float(y), float(theta), kappa0, kappa1)
        self.pieces.append(piece)
        x, y, theta = pose_along_piece(piece, piece.length)
        return x, y, theta, s + piece.length

    def _piece(self, s_m: float) -> Piece:
        i = int(np.searchsorted(self._starts, s_m, side='right')) - 1
        return self.pieces[min(max(i, 0), len(self.pieces) - 1)]

    def pose(self, s_m: float):
        s_m = min(max(s_m, 0.0), self.length)
        piece = self._piece(s_m)
        x, y, theta = pose_along_piece(piece, min(s_m - piece.s0, piece.length))
        return x, y, wrap_angle(theta)

    def curvature(self, s_m: float) -> float:
        if s_m < 0.0 or s_m > self.length:
            return 0.0
        piece = self._piece(s_m)
        frac = min(max((s_m - piece.s0) / piece.length, 0.0), 1.0)
        return piece.kappa0 + (piece.kappa1 - piece.kappa0) * frac

    def profile_grid(self, s_start: float = 0.0):
        """Arc-length nodes from s_start to the end: every PROFILE_STEP_M plus piece ends."""
        n = max(2, math.ceil((self.length - s_start) / PROFILE_STEP_M) + 1)
        nodes = np.concatenate((np.linspace(s_start, self.length, n),
                                [p.s0 for p in self.pieces if p.s0 > s_start]))
        return np.unique(nodes)


def route_speed_limits(path: RoutePath, s_nodes, segment_speeds, max_lateral_accel: float):
    """Per-node speed limit [m/s]: segment speed, and v^2 |kappa| <= max lateral accel
    over both neighbouring intervals (curvature is linear between nodes, so the limit
    then holds everywhere on the path, not only at the nodes)."""
    kappa = np.abs([path.curvature(s) for s in s_nodes])
    kappa_near = np.maximum(kappa, np.maximum(np.r_[kappa[1:], 0.0], np.r_[0.0, kappa[:-1]]))
    with np.errstate(divide='ignore'):
        lateral = np.sqrt(max_lateral_accel / kappa_near)
    seg_index = np.searchsorted(np.asarray(path.segment_ends), s_nodes, side='left')
    seg_index = np.minimum(seg_index, len(segment_speeds) - 1)
    return np.minimum(np.asarray(segment_speeds)[seg_index], lateral)


def check_waypoints(waypoints) -> np.ndarray:
    """At least two (x, y) points, consecutive points distinct."""
    if isinstance(waypoints, (str, bytes)) or not hasattr(waypoints, '__len__'):
        raise ConfigError('waypoints', f'must be a list of (x, y) points, got {waypoints!r}')
    pts = np.array([check_vector(f'waypoints[{i}]', p, 2) for i, p in enumerate(waypoints)])
    if len(pts) < 2:
        raise ConfigError('waypoints', f'needs at least 2 points, got {len(pts)}')
    for i in range(len(pts) - 1):
        if math.hypot(*(pts[i + 1] - pts[i])) < 1e-6:
            raise ConfigError('waypoints', f'points {i} and {i + 1} coincide at '
                              f'({pts[i, 0]:g}, {pts[i, 1]:g}); consecutive points must differ')
    return pts


class WaypointRoute(Trajectory):
    """Drive the route from rest at the first waypoint to rest at the last one, and stay.

    ``segment_speeds`` (optional, one per segment) cap the cruise speed segment by
    segment; the cap of a segment applies from the middle of the corner before it to the
    middle of the corner after it.
    """

    def __init__(self, waypoints, cruise_speed: float, *, max_accel: float = DEFAULT_MAX_ACCEL,
                 max_decel: float = DEFAULT_MAX_DECEL,
                 max_lateral_accel: float = DEFAULT_MAX_LATERAL_ACCEL,
                 segment_speeds: Sequence[float] = (),
                 corner_radius: float = DEFAULT_CORNER_RADIUS_M,
                 transition_length: float = DEFAULT_TRANSITION_LENGTH_M,
                 start_time: float = 0.0, pauses=(), limits: CarLimits = CarLimits()):
        pts = check_waypoints(waypoints)
        decel = self._set_speeds(cruise_speed, max_accel, max_decel, max_lateral_accel,
                                 segment_speeds, len(pts) - 1)
        corner_radius = check_number('corner_radius', corner_radius, 0.0, 1e4, low_open=True)
        if corner_radius < limits.min_radius_m:
            raise ConfigError('corner_radius', f'must be >= {limits.min_radius_m:.3f} m (min '
                              f'turning radius over margin {limits.margin:g}), '
                              f'got {corner_radius:g}')
        transition = check_number('transition_length', transition_length, 0.0, 1e3, low_open=True)
        path = RoutePath(pts, corner_radius, transition, limits)
        profile = self._profile(path, 0.0, 0.0, 0.0, decel, None)
        base = Trajectory(path, profile, TimeWarp(), decel).with_warp(start_time, pauses)
        super().__init__(path, profile, base.warp, decel)

    def _set_speeds(self, cruise_speed, max_accel, max_decel, max_lateral_accel,
                    segment_speeds, n_seg) -> float:
        """Check and keep the speed settings; returns max_decel [m/s^2]."""
        self.cruise_speed = check_number('cruise_speed', cruise_speed, 0.0, MAX_SPEED,
                                         low_open=True)
        self.max_accel = check_number('max_accel', max_accel, 0.0, 50.0, low_open=True)
        decel = check_number('max_decel', max_decel, 0.0, 50.0, low_open=True)
        self.max_lateral_accel = check_number('max_lateral_accel', max_lateral_accel, 0.0,
                                              50.0, low_open=True)
        speeds = tuple(segment_speeds)
        if speeds and len(speeds) != n_seg:
            raise ConfigError('segment_speeds', f'needs one speed per segment ({n_seg}), '
                              f'got {len(speeds)}')
        speeds = tuple(check_number(f'segment_speeds[{i}]', v, 0.0, MAX_SPEED, low_open=True)
                       for i, v in enumerate(speeds))
        self.segment_speeds = tuple(min(v, self.cruise_speed) for v in speeds) or \
            (self.cruise_speed,) * n_seg
        return decel

    def _profile(self, path, s_start, u_start, tau0, decel, previous):
        nodes = path.profile_grid(s_start)
        limits = route_speed_limits(path, nodes, self.segment_speeds, self.max_lateral_accel)
        return GridProfile(nodes, limits, self.max_accel, decel, u0=u_start, tau0=tau0,
                           previous=previous)

    def continue_with(self, t_now: float, cruise_speed: float, max_accel: float,
                      max_decel: float, max_lateral_accel: float,
                      segment_speeds: Sequence[float] = ()) -> 'WaypointRoute':
        """Same path and past; from t_now a new speed profile from the current point and
        base speed (braking at max_decel if the new limits are lower)."""
        new = object.__new__(WaypointRoute)
        decel = new._set_speeds(cruise_speed, max_accel, max_decel, max_lateral_accel,
                                segment_speeds, len(self.path.waypoints) - 1)
        tau, _ = self.warp.tau_and_rate(t_now)
        s, u, _ = self.profile.state(tau)
        if s >= self.path.length - 1e-9:
            profile = self.profile
        else:
            profile = new._profile(self.path, s, u, tau, decel, self.profile)
        Trajectory.__init__(new, self.path, profile, self.warp, decel)
        return new


class CanyonRoute(NamedTuple):
    """Waypoints through a canyon and the arc lengths [m] of its entrance and exit."""

    waypoints: list
    entry_s: float
    exit_s: float


def canyon_route(canyon_center: Sequence[float], canyon_heading: float, canyon_length: float,
                 approach: float = 30.0, exit: float = 30.0) -> CanyonRoute:
    """Paper's simulation 2: straight along the canyon axis, ``approach`` [m] before the
    entrance to ``exit`` [m] past it (matches the plant's world.canyon.center/heading/
    length). Use ``Trajectory.time_at_arc_length(entry_s)`` to time formation switches."""
    cx, cy = check_vector('canyon_center', canyon_center, 2)
    heading = check_number('canyon_heading', canyon_heading)
    length = check_number('canyon_length', canyon_length, 0.0, 1e4, low_open=True)
    approach = check_number('approach', approach, 0.0, 1e4, low_open=True)
    exit = check_number('exit', exit, 0.0, 1e4, low_open=True)
    ux, uy = math.cos(heading), math.sin(heading)
    along = [-(0.5 * length + approach), -0.5 * length, 0.5 * length, 0.5 * length + exit]
    points = [[cx + a * ux, cy + a * uy] for a in along]
    return CanyonRoute(points, approach, approach + length)
