"""The paper-style figures (figs. 4 and 6) from BagSeries, drawn with matplotlib (Agg).

Each function takes [(label, BagSeries), ...] and writes one PNG, or returns None when no
bag has the data it needs (so the caller can say what was skipped).
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (backend first)
import numpy as np  # noqa: E402

from sim_bridge.analysis.run_metrics import commanded_steering_rad  # noqa: E402

Bags = Sequence[Tuple[str, 'BagSeries']]  # noqa: F821
LINESTYLES = ('-', '--', '-.', ':')


def _robots_with(bags: Bags, kind: str, exclude: Sequence[str] = ()) -> List[str]:
    names = {r for _, b in bags for r in b.robots if b.has(r, kind) and r not in exclude}
    return sorted(names)


def _switch_lines(ax, switch_times):
    for t in switch_times:
        ax.axvline(t, color='0.5', linestyle=':', linewidth=1.0)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def formation_paths(bags: Bags, path: Path) -> Optional[Path]:
    """(1) x-y paths: every robot's odom solid, each follower's virtual_odom dashed."""
    if not _robots_with(bags, 'odom'):
        return None
    fig, axes = plt.subplots(1, len(bags), figsize=(6 * len(bags), 5.5), squeeze=False)
    for ax, (label, bag) in zip(axes[0], bags):
        for i, robot in enumerate(sorted(bag.robots)):
            color = f'C{i}'
            if bag.has(robot, 'odom'):
                o = bag.robots[robot]['odom']
                ax.plot(o['x'], o['y'], color=color, label=f'{robot} odom')
                ax.plot(o['x'][:1], o['y'][:1], 'o', color=color)
            if bag.has(robot, 'virtual_odom'):
                v = bag.robots[robot]['virtual_odom']
                ax.plot(v['x'], v['y'], '--', color=color, linewidth=1.0,
                        label=f'{robot} reference')
        ax.set_title(f'formation paths ({label})')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.set_aspect('equal', adjustable='datalim')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def position_errors(bags: Bags, followers: Sequence[str], switch_times, path: Path):
    """(2) |(x_e, y_e)|, x_e, y_e [m] per follower vs time, bags overlaid."""
    if not followers:
        return None
    fig, axes = plt.subplots(len(followers), 3, figsize=(15, 3.2 * len(followers)),
                             squeeze=False)
    for row, robot in zip(axes, followers):
        for j, (label, bag) in enumerate(bags):
            if not bag.has(robot, 'formation_error'):
                continue
            e = bag.robots[robot]['formation_error']
            style = dict(color=f'C{j}', label=label)
            row[0].plot(e['t'], np.hypot(e['x_e'], e['y_e']), **style)
            row[1].plot(e['t'], e['x_e'], **style)
            row[2].plot(e['t'], e['y_e'], **style)
        for ax, name in zip(row, ('|(x_e, y_e)| [m]', 'x_e [m]', 'y_e [m]')):
            _switch_lines(ax, switch_times)
            ax.set_title(f'{robot} position error: {name}')
            ax.set_xlabel('t [s]')
            ax.set_ylabel(name)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    return _save(fig, path)


def angle_errors(bags: Bags, followers: Sequence[str], switch_times, path: Path):
    """(3) theta_e [rad] per follower vs time, bags overlaid."""
    if not followers:
        return None
    fig, axes = plt.subplots(len(followers), 1, figsize=(10, 3.2 * len(followers)),
                             squeeze=False)
    for ax, robot in zip(axes[:, 0], followers):
        for j, (label, bag) in enumerate(bags):
            if bag.has(robot, 'formation_error'):
                e = bag.robots[robot]['formation_error']
                ax.plot(e['t'], e['theta_e'], color=f'C{j}', label=label)
        _switch_lines(ax, switch_times)
        ax.set_title(f'{robot} angle error')
        ax.set_xlabel('t [s]')
        ax.set_ylabel('theta_e [rad]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def inner_loop_tracking(bags: Bags, wheelbase_m: float, wheel_radius_m: float, path: Path):
    """(4) commanded vs actual speed [m/s] and steering angle [rad] per robot."""
    robots = sorted(set(_robots_with(bags, 'cmd_vel')) | set(_robots_with(bags, 'cmd_drive'))
                    | set(_robots_with(bags, 'cm_speed')))
    robots = [r for r in robots if any(b.has(r, 'odom') or b.has(r, 'joint_states')
                                       for _, b in bags)]
    if not robots:
        return None
    fig, axes = plt.subplots(len(robots), 2, figsize=(14, 3.2 * len(robots)), squeeze=False)
    for row, robot in zip(axes, robots):
        for j, (label, bag) in enumerate(bags):
            data = bag.robots.get(robot, {})
            color = f'C{j}'
            if 'cmd_vel' in data:
                row[0].plot(data['cmd_vel']['t'], data['cmd_vel']['v'], '--', color=color,
                            label=f'{label} commanded v (cmd_vel)')
            if 'cmd_drive' in data:
                row[0].plot(data['cmd_drive']['t'], data['cmd_drive']['v'], ':', color=color,
                            label=f'{label} drive setpoint (cmd_drive)')
            if 'odom' in data:
                row[0].plot(data['odom']['t'], data['odom']['v'], '-', color=color,
                            label=f'{label} actual v (odom)')
            elif 'joint_states' in data:
                js = data['joint_states']
                row[0].plot(js['t'], js['wheel_speed'] * wheel_radius_m, '-', color=color,
                            label=f'{label} actual v (wheel)')
            commanded = commanded_steering_rad(data, wheelbase_m)
            if commanded is not None:
                row[1].plot(commanded[0], commanded[1], '--', color=color,
                            label=f'{label} {commanded[2]}')
            if 'joint_states' in data:
                js = data['joint_states']
                row[1].plot(js['t'], js['steering'], '-', color=color,
                            label=f'{label} actual (joint_states)')
        for ax, name in zip(row, ('speed [m/s]', 'steering angle [rad]')):
            ax.set_title(f'{robot} inner loop: {name}')
            ax.set_xlabel('t [s]')
            ax.set_ylabel(name)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    return _save(fig, path)


def identified_parameters(bags: Bags, path: Path):
    """(5) f1, f2, g0 of the characteristic model (eq. 12-15) over time, per robot/axis."""
    rows = [(r, axis) for axis in ('speed', 'steering')
            for r in _robots_with(bags, f'cm_{axis}')]
    rows.sort()
    if not rows:
        return None
    fig, axes = plt.subplots(len(rows), 3, figsize=(15, 3.0 * len(rows)), squeeze=False)
    for ax_row, (robot, axis) in zip(axes, rows):
        for j, (label, bag) in enumerate(bags):
            if not bag.has(robot, f'cm_{axis}'):
                continue
            d = bag.robots[robot][f'cm_{axis}']
            for ax, key in zip(ax_row, ('f1', 'f2', 'g0')):
                ax.plot(d['t'], d[key], color=f'C{j}', label=label)
        for ax, key in zip(ax_row, ('f1', 'f2', 'g0')):
            ax.set_title(f'{robot} {axis}: identified {key}')
            ax.set_xlabel('t [s]')
            ax.set_ylabel(key)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    return _save(fig, path)


def load_masses(bags: Bags, path: Path):
    """(6) load mass [kg] over time per robot, bags overlaid."""
    robots = _robots_with(bags, 'load_mass')
    if not robots:
        return None
    fig, ax = plt.subplots(figsize=(10, 4))
    for j, (label, bag) in enumerate(bags):
        for i, robot in enumerate(robots):
            if bag.has(robot, 'load_mass'):
                d = bag.robots[robot]['load_mass']
                ax.plot(d['t'], d['mass'], color=f'C{i}', linestyle=LINESTYLES[j % 4],
                        label=f'{robot} ({label})')
    ax.set_title('load mass')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('mass [kg]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)

