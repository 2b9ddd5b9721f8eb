"""The pure part of a bag's animation: frame times, poses at those times, car outlines,
the formation label (numpy and the robot model only; no rclpy, no matplotlib).

Kept apart from the drawing (``animate``) so that the geometry and the timing, which
decide whether the video is right, are unit-tested with numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from formation_base.robot import RobotParams
from sim_bridge.physics.robot_model import ackermann_wheel_angles

DEFAULT_SPEED = 4.0    # simulated seconds per second of video
DEFAULT_FPS = 15       # frames per second of video


def frame_count(duration_s: float, speed: float, fps: float) -> int:
    """Frames of a video of ``duration_s`` simulated seconds at ``speed`` simulated
    seconds per video second and ``fps``: one per step of speed / fps [s] from the start,
    plus the last one at the end (so the final state is always shown)."""
    if not (speed > 0 and fps > 0 and math.isfinite(speed) and math.isfinite(fps)):
        raise ValueError(f'speed and fps must be finite and > 0, got {speed!r}, {fps!r}')
    if not (duration_s >= 0 and math.isfinite(duration_s)):
        raise ValueError(f'duration must be finite and >= 0, got {duration_s!r}')
    step = speed / fps
    return int(math.ceil(duration_s / step - 1e-9)) + 1


def frame_times(t_start: float, t_end: float, speed: float, fps: float) -> np.ndarray:
    """Simulation times [s] of the frames: t_start, t_start + speed / fps, ..., t_end."""
    n = frame_count(t_end - t_start, speed, fps)
    return np.minimum(t_start + np.arange(n) * (speed / fps), t_end)


def interpolate(t: np.ndarray, values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """``values`` sampled at ``t`` [s], linearly interpolated at ``times``; NaN before the
    first sample (not there yet), the last value after the last one (stopped)."""
    t, values, times = (np.asarray(a, dtype=float) for a in (t, values, times))
    if len(t) == 0:
        return np.full(times.shape, math.nan)
    out = np.interp(times, t, values)
    out[times < t[0]] = math.nan
    return out


def interpolate_poses(t, x, y, theta, times) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x [m], y [m], theta [rad]) at ``times``; theta is unwrapped before interpolating
    (so a heading crossing +-pi does not spin the car) and wrapped to (-pi, pi] after."""
    theta_at = interpolate(t, np.unwrap(np.asarray(theta, dtype=float)), times)
    return (interpolate(t, x, times), interpolate(t, y, times), wrap_angle(theta_at))


def wrap_angle(angle):
    """Angle(s) [rad] wrapped to (-pi, pi]."""
    return -((-np.asarray(angle, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi)


def box_corners(cx: float, cy: float, yaw: float, length: float, width: float) -> np.ndarray:
    """The 4 corners [m] (4 x 2, counter-clockwise from rear right) of a ``length`` x
    ``width`` [m] rectangle centred at (cx, cy) with its length along ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-0.5 * length, -0.5 * width], [0.5 * length, -0.5 * width],
                      [0.5 * length, 0.5 * width], [-0.5 * length, 0.5 * width]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([cx, cy])


@dataclass(frozen=True)
class CarOutline:
    """A car drawn from above [m]: the chassis box, four wheels, a heading segment."""

    body: np.ndarray                 # 4 x 2 corners, counter-clockwise from rear right
    wheels: Dict[str, np.ndarray]    # rear_left, rear_right, front_left, front_right: 4 x 2
    heading: np.ndarray              # 2 x 2: rear-axle centre -> front of the body


def car_outline(x: float, y: float, theta: float, steering_rad: float = 0.0,
                params: RobotParams = RobotParams()) -> CarOutline:
    """Outline of a robot whose rear-axle centre is at (x, y) [m] with heading theta [rad]
    (the odom pose, interfaces.md) and bicycle-equivalent steering angle [rad]: the chassis
    box centred half a wheelbase ahead of the rear axle (as the plant places it), the
    wheels on the axles at +-track/2, the front ones turned by their Ackermann angles."""
    c, s = math.cos(theta), math.sin(theta)

    def world(forward: float, left: float) -> Tuple[float, float]:
        return x + forward * c - left * s, y + forward * s + left * c

    p = params
    body = box_corners(*world(0.5 * p.wheelbase_m, 0.0), theta, p.chassis_length_m,
                       p.chassis_width_m)
    steer = 0.0 if not math.isfinite(steering_rad) else steering_rad
    left_angle, right_angle = ackermann_wheel_angles(steer, p.wheelbase_m, p.track_m)
    tyre = (2.0 * p.wheel_radius_m, p.wheel_width_m)   # wheel seen from above [m]
    half = 0.5 * p.track_m
    wheels = {
        'rear_left': box_corners(*world(0.0, half), theta, *tyre),
        'rear_right': box_corners(*world(0.0, -half), theta, *tyre),
        'front_left': box_corners(*world(p.wheelbase_m, half), theta + left_angle, *tyre),
        'front_right': box_corners(*world(p.wheelbase_m, -half), theta + right_angle, *tyre),
    }
    front = 0.5 * p.wheelbase_m + 0.5 * p.chassis_length_m
    heading = np.array([world(0.0, 0.0), world(front, 0.0)])
    return CarOutline(body=body, wheels=wheels, heading=heading)


def formation_geometry(leader_xy_theta, virtual_xy) -> Tuple[float, float]:
    """(rho [m], phi [rad]) of eq. 1 (x_v = x_L - rho cos(theta_L + phi), ...) recovered
    from the leader's pose and its follower's virtual robot position."""
    x_l, y_l, theta_l = leader_xy_theta
    dx, dy = x_l - virtual_xy[0], y_l - virtual_xy[1]
    return math.hypot(dx, dy), float(wrap_angle(math.atan2(dy, dx) - theta_l))


def latest(times: Sequence[float], values: Sequence, t: float, default=None):
    """The value of the last event at or before t [s] (the first one before any: a
    latched value is known from the start), ``default`` when there is none."""
    if not len(times):
        return default
    index = int(np.searchsorted(np.asarray(times, dtype=float), t, side='right')) - 1
    return values[max(index, 0)]


def formation_index(t: float, switch_times: Sequence[float]) -> int:
    """1 + the number of formation switches at or before t [s]."""
    return 1 + int(np.searchsorted(np.asarray(sorted(switch_times), dtype=float), t,
                                   side='right'))


def formation_label(t: float, switch_times: Sequence[float],
                    followers: Dict[str, Optional[Tuple[str, float, float]]]) -> str:
    """'formation k' and one line per follower: 'r2 -> r1: rho 5.0 m, phi -90 deg' (the
    leader, rho [m], phi [rad]); a follower whose geometry is unknown gets '?'."""
    lines = [f'formation {formation_index(t, switch_times)}']
    for robot, geometry in sorted(followers.items()):
        if geometry is None:
            lines.append(f'{robot} -> ?')
            continue
        leader, rho, phi = geometry
        if math.isfinite(rho) and math.isfinite(phi):
            phi_deg = round(math.degrees(phi)) + 0   # + 0: no '-0'
            lines.append(f'{robot} -> {leader}: rho {rho:.1f} m, phi {phi_deg:+d} deg')
        else:
            lines.append(f'{robot} -> {leader}')
    return '\n'.join(lines)


def view_limits(points: Sequence[np.ndarray], margin_m: float,
                aspect: float) -> Tuple[Tuple[float, float], Tuple[float, float]]:
    """((xmin, xmax), (ymin, ymax)) [m] holding every finite point (arrays of N x 2) with
    ``margin_m`` around, widened to the axes' width / height ``aspect`` (equal scales)."""
    finite = [p[np.isfinite(p).all(axis=1)] for p in points if len(p)]
    finite = [p for p in finite if len(p)]
    if not finite:
        raise ValueError('no finite position to show')
    both = np.vstack(finite)
    (x0, y0), (x1, y1) = both.min(axis=0) - margin_m, both.max(axis=0) + margin_m
    width, height = x1 - x0, y1 - y0
    if width / height < aspect:
        grow = 0.5 * (aspect * height - width)
        x0, x1 = x0 - grow, x1 + grow
    else:
        grow = 0.5 * (width / aspect - height)
        y0, y1 = y0 - grow, y1 + grow
    return (x0, x1), (y0, y1)


def progress_line(done: int, total: int, elapsed_s: float) -> str:
    """'frame 12/90 (13%), 3.2 s elapsed' for the progress report."""
    percent = 100.0 * done / total if total else 100.0
    return f'frame {done}/{total} ({percent:.0f}%), {elapsed_s:.1f} s elapsed'


def parse_size(text: str) -> Tuple[int, int]:
    """'800x600' -> (800, 600) [px]; ValueError unless both are integers in 64..4096."""
    parts = text.lower().split('x')
    try:
        width, height = (int(v) for v in parts)
    except ValueError:
        raise ValueError(f'size must be WxH in pixels, e.g. 800x600, got {text!r}') from None
    if not (64 <= width <= 4096 and 64 <= height <= 4096):
        raise ValueError(f'size must be 64..4096 pixels each way, got {text!r}')
    return width, height

