"""A top-view animation of a bag (GIF, MP4 or one PNG frame), drawn with matplotlib (Agg).

The robots' paths grow; each robot is its car outline (chassis, wheels, the front ones
turned by the steering angle of ``joint_states``) with its name; the virtual robots
(``virtual_odom``) are small markers; the terrain boxes of ``/plant/markers`` (canyon
walls, friction patches) are drawn under them; a clock shows the simulation time and a
label the current formation. The geometry and timing are ``animation``'s (pure, tested).
"""
from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (backend first)
import numpy as np  # noqa: E402
from matplotlib import animation as mpl_animation  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

from formation_base.robot import RobotParams  # noqa: E402
from sim_bridge.analysis import animation as anim  # noqa: E402

DPI = 100
DEFAULT_SIZE = (800, 600)      # [px]
LINE_PX = 15                   # height of a 9 pt text line at DPI [px]
FORMATS = ('.gif', '.mp4', '.png')


class AnimationError(Exception):
    """A bag or an output that cannot be animated; the message says why (no traceback)."""


@dataclass
class RobotFrames:
    """One robot's poses at the frame times (NaN before it appears) and its path."""

    name: str
    color: str
    path_t: np.ndarray          # odom sample times [s]
    path_xy: np.ndarray         # N x 2 [m]
    pose: np.ndarray            # frames x 3: x [m], y [m], theta [rad]
    steering: np.ndarray        # frames [rad] (0 without joint_states)
    virtual: Optional[np.ndarray] = None   # frames x 3, or None


def output_problem(out: Path, force: bool) -> Optional[str]:
    """Why ``out`` cannot be written (unknown format, exists without force, no ffmpeg
    for .mp4), else None: checked before the bag is read."""
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        return f'{out}: unknown animation format {suffix or "(none)"!r}; use .gif, .mp4 or .png'
    if out.exists() and not force:
        return f'{out} exists; pass --force to overwrite it'
    if out.exists() and out.is_dir():
        return f'{out} is a directory'
    if suffix == '.mp4' and not (mpl_animation.FFMpegWriter.isAvailable()
                                 and shutil.which(matplotlib.rcParams['animation.ffmpeg_path'])):
        return (f'{out}: writing .mp4 needs ffmpeg, and there is none on PATH; install it '
                f'or write a GIF instead (--animate {out.with_suffix(".gif")})')
    return None


def robot_frames(series, times: np.ndarray) -> List[RobotFrames]:
    """RobotFrames of every robot with odom in the BagSeries, in name order."""
    out = []
    for i, name in enumerate(sorted(series.robots)):
        if not series.has(name, 'odom'):
            continue
        data = series.robots[name]
        o = data['odom']
        pose = np.column_stack(anim.interpolate_poses(o['t'], o['x'], o['y'], o['theta'], times))
        steering = np.zeros(len(times))
        if series.has(name, 'joint_states'):
            j = data['joint_states']
            ok = np.isfinite(j['steering'])
            if ok.any():
                steering = np.nan_to_num(anim.interpolate(j['t'][ok], j['steering'][ok], times))
        virtual = None
        if series.has(name, 'virtual_odom'):
            v = data['virtual_odom']
            virtual = np.column_stack(anim.interpolate_poses(v['t'], v['x'], v['y'], v['theta'],
                                                             times))
        out.append(RobotFrames(name, f'C{i}', o['t'], np.column_stack([o['x'], o['y']]), pose,
                               steering, virtual))
    return out


def formation_texts(series, robots: Sequence[RobotFrames], times: np.ndarray) -> List[str]:
    """The formation label of every frame: 'formation k' (k counts the switches) and,
    per follower with /formation_leader, its leader and the rho [m], phi [rad] its
    virtual robot shows relative to that leader (eq. 1)."""
    by_name = {r.name: r for r in robots}
    texts = []
    for k, t in enumerate(times):
        followers: Dict[str, Optional[tuple]] = {}
        for follower, events in series.leaders.items():
            leader = anim.latest([e[0] for e in events], [e[1] for e in events], t)
            f, lead = by_name.get(follower), by_name.get(leader)
            if f is None or lead is None or f.virtual is None:
                followers[follower] = (leader, math.nan, math.nan)
                continue
            rho, phi = anim.formation_geometry(lead.pose[k], f.virtual[k, :2])
            followers[follower] = (leader, rho, phi)
        texts.append(anim.formation_label(t, series.switch_times, followers))
    return texts


class AnimationFigure:
    """The figure and its artists; ``draw(k)`` shows frame k."""

    def __init__(self, series, terrain, times: np.ndarray, size=DEFAULT_SIZE,
                 params: RobotParams = RobotParams(), title: str = ''):
        self.times = times
        self.robots = robot_frames(series, times)
        if not self.robots:
            raise AnimationError(f'{series.path}: no /<robot>/odom messages in the bag: '
                                 'nothing to animate')
        self.params = params
        self.formations = formation_texts(series, self.robots, times)
        width, height = size
        self.fig = plt.figure(figsize=(width / DPI, height / DPI), dpi=DPI)
        # a band above the axes for the clock and the formation, so they hide no robot
        lines = 1 + max(text.count('\n') + 1 for text in self.formations)
        top = 1.0 - (LINE_PX * lines + 12) / height
        ax = self.fig.add_axes((0.09, 0.08, 0.88, top - 0.08))
        self.ax = ax
        shapes = [anim.box_corners(b.x, b.y, b.yaw, b.length, b.width) for b in terrain]
        for corners, box in zip(shapes, terrain):
            ax.add_patch(Polygon(corners, closed=True, facecolor=box.rgba[:3],
                                 alpha=max(0.3, min(1.0, box.rgba[3])), edgecolor='none',
                                 zorder=1))
        points = [r.path_xy for r in self.robots] + [r.virtual[:, :2] for r in self.robots
                                                      if r.virtual is not None]
        box_w, box_h = 0.88 * width, (top - 0.08) * height
        # the view holds the paths; terrain beyond is clipped (a canyon outlasts a run)
        (x0, x1), (y0, y1) = anim.view_limits(points, params.chassis_length_m * 1.5,
                                              box_w / box_h)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect('equal', adjustable='box')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.grid(True, alpha=0.3)
        if title:
            self.fig.text(0.99, 1.0 - 6 / height, f'{title}\nx: virtual robot (reference)',
                          va='top', ha='right', fontsize=8, color='0.3', linespacing=1.3)
        self.artists = []
        for r in self.robots:
            path, = ax.plot([], [], '-', color=r.color, linewidth=1.2, zorder=2)
            virtual = None
            if r.virtual is not None:
                virtual, = ax.plot([], [], 'x', color=r.color, markersize=7, mew=1.5,
                                   zorder=5)
            body = ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, facecolor=r.color,
                                        alpha=0.35, edgecolor=r.color, linewidth=1.2,
                                        zorder=3))
            wheels = [ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, facecolor='0.1',
                                           edgecolor='none', zorder=4)) for _ in range(4)]
            heading, = ax.plot([], [], '-', color='k', linewidth=1.0, zorder=4)
            label = ax.text(0, 0, r.name, fontsize=9, color=r.color, fontweight='bold',
                            zorder=6)
            self.artists.append((path, virtual, body, wheels, heading, label))
        self.clock = self.fig.text(0.01, 1.0 - 6 / height, '', va='top', ha='left',
                                   fontsize=9, family='monospace', linespacing=1.15)

    def draw(self, k: int) -> None:
        """Show frame k: paths up to its time, cars, virtual robots, clock, formation."""
        t = self.times[k]
        label_offset = 0.5 * self.params.chassis_width_m + 0.6     # [m] beside the car
        for r, (path, virtual, body, wheels, heading, label) in zip(self.robots, self.artists):
            n = int(np.searchsorted(r.path_t, t, side='right'))
            x, y, theta = r.pose[k]
            visible = bool(np.isfinite([x, y, theta]).all())
            tail = r.path_xy[:n]
            if visible:
                tail = np.vstack([tail, [[x, y]]])
            path.set_data(tail[:, 0], tail[:, 1])
            for artist in [body, heading, label, *wheels]:
                artist.set_visible(visible)
            if visible:
                car = anim.car_outline(x, y, theta, float(r.steering[k]), self.params)
                body.set_xy(car.body)
                for patch, name in zip(wheels, ('rear_left', 'rear_right', 'front_left',
                                                'front_right')):
                    patch.set_xy(car.wheels[name])
                heading.set_data(car.heading[:, 0], car.heading[:, 1])
                label.set_position((x + label_offset, y + label_offset))
            if virtual is not None:
                vx, vy = r.virtual[k, 0], r.virtual[k, 1]
                virtual.set_data([vx] if math.isfinite(vx) else [],
                                 [vy] if math.isfinite(vy) else [])
        self.clock.set_text(f't = {t:7.2f} s\n{self.formations[k]}')

    def close(self) -> None:
        plt.close(self.fig)


class _PaletteGifWriter(mpl_animation.PillowWriter):
    """PillowWriter keeping each frame as a 256-colour image (1 byte per pixel, as the GIF
    stores it) instead of RGB, so a long run's frames fit in memory."""

    def grab_frame(self, **savefig_kwargs):
        super().grab_frame(**savefig_kwargs)
        self._frames[-1] = self._frames[-1].convert('RGB').convert(
            'P', palette=Image.Palette.ADAPTIVE)


def render(series, terrain, out: Path, speed: float = anim.DEFAULT_SPEED,
           fps: float = anim.DEFAULT_FPS, size=DEFAULT_SIZE, frame_at: Optional[float] = None,
           progress: Optional[Callable[[int, int, float], None]] = None,
           params: RobotParams = RobotParams()) -> int:
    """Write the animation of a BagSeries to ``out`` (.gif, .mp4) or, for .png, the one
    frame at ``frame_at`` [s] (default: the end); returns the number of frames written.
    ``progress(done, total, elapsed_s)`` is called after every frame."""
    starts = [series.robots[r]['odom']['t'][0] for r in series.robots if series.has(r, 'odom')]
    ends = [series.robots[r]['odom']['t'][-1] for r in series.robots if series.has(r, 'odom')]
    if not starts:
        raise AnimationError(f'{series.path}: no /<robot>/odom messages in the bag: '
                             'nothing to animate')
    t0, t1 = min(starts), max(ends)
    if out.suffix.lower() == '.png':
        at = t1 if frame_at is None else min(max(frame_at, t0), t1)
        times = np.array([at])
    else:
        times = anim.frame_times(t0, t1, speed, fps)
    name = Path(series.path)
    name = f'{name.parent.name}/{name.name}' if name.parent.name else name.name
    title = (f'{name}: top view' if out.suffix.lower() == '.png'
             else f'{name}: top view, {speed:g} s per video second')
    figure = AnimationFigure(series, terrain, times, size, params, title)
    started = time.monotonic()
    try:
        if out.suffix.lower() == '.png':
            figure.draw(0)
            figure.fig.savefig(out, dpi=DPI)
            if progress:
                progress(1, 1, time.monotonic() - started)
            return 1
        writer = (_PaletteGifWriter(fps=fps) if out.suffix.lower() == '.gif'
                  else mpl_animation.FFMpegWriter(fps=fps))
        with writer.saving(figure.fig, str(out), DPI):
            for k in range(len(times)):
                figure.draw(k)
                writer.grab_frame()
                if progress:
                    progress(k + 1, len(times), time.monotonic() - started)
        return len(times)
    finally:
        figure.close()
