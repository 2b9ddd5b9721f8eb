"""Formation-error metrics from time series of eq. 3's error (x_e, y_e, theta_e).

A run is cut into segments at the formation switch times; each segment gets final,
peak and RMS errors and a convergence time. Statistics are over samples (the lockstep
recording is uniformly sampled).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Mapping, Sequence, Union

import numpy as np

from formation_base.checks import finite_array, finite_float, positive_float


def position_error_norm(x_e, y_e):
    """sqrt(x_e^2 + y_e^2) [m]: distance between follower and virtual robot."""
    return np.hypot(finite_array('x_e', x_e), finite_array('y_e', y_e))


@dataclass(frozen=True)
class FormationMetrics:
    """Error statistics of one segment [t_start, t_end] (between formation switches).

    Angles are |theta_e| [rad]. Peaks are over [t_start + peak_after_s, t_end].
    Convergence times count from t_start: the first time after which the position error
    stays <= settle_bound_m (angle: <= settle_bound_rad; both: the later of the two);
    NaN if the error is still above the bound at the segment's last sample.
    """

    segment: int
    t_start: float
    t_end: float
    final_position_error_m: float
    final_angle_error_rad: float
    peak_position_error_m: float
    peak_angle_error_rad: float
    rms_position_error_m: float
    rms_angle_error_rad: float
    position_convergence_time_s: float
    angle_convergence_time_s: float
    convergence_time_s: float

    @property
    def converged(self) -> bool:
        return not math.isnan(self.convergence_time_s)


def settling_time(t: np.ndarray, within: np.ndarray) -> float:
    """Time [s] from t[0] after which ``within`` stays true; NaN if false at the end
    (t increasing, ``within`` a boolean array of its shape)."""
    outside = np.nonzero(~within)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return math.nan
    return float(t[last + 1] - t[0])


def _segment_bounds(t: np.ndarray, switch_times) -> List[int]:
    switches = finite_array('switch_times', switch_times)
    if switches.ndim != 1:
        raise ValueError(f'switch_times must be a 1-D sequence, got shape {switches.shape}')
    if np.any(np.diff(switches) <= 0.0):
        raise ValueError(f'switch_times must be strictly increasing, got {list(switches)}')
    inside = switches[(switches > t[0]) & (switches <= t[-1])]
    return [0] + [int(np.searchsorted(t, s, side='left')) for s in inside] + [len(t)]


def summarize_formation_errors(t, x_e, y_e, theta_e, switch_times=(), settle_bound_m=0.2,
                               settle_bound_rad=0.035, final_window_s=5.0,
                               peak_after_s=0.0) -> List[FormationMetrics]:
    """One FormationMetrics per segment between formation switches.

    t [s] strictly increasing; x_e, y_e [m], theta_e [rad] of the same length.
    Segments: [t_0, s_1), [s_1, s_2), ..., [s_n, t_end]; switch times outside
    (t_0, t_end] are ignored (the run stopped before them). ``segment`` counts the
    switches before a segment; segments without samples are left out. "Final" values
    are the mean over the segment's last ``final_window_s`` [s]; peaks are over
    [t_start + peak_after_s, t_end] (the last sample if the segment is shorter).
    """
    t = finite_array('t', t)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f't must be a non-empty 1-D sequence, got shape {t.shape}')
    if np.any(np.diff(t) <= 0.0):
        raise ValueError('t must be strictly increasing')
    series = {}
    for name, values in (('x_e', x_e), ('y_e', y_e), ('theta_e', theta_e)):
        series[name] = finite_array(name, values)
        if series[name].shape != t.shape:
            raise ValueError(f'{name} must have the shape of t {t.shape}, '
                             f'got {series[name].shape}')
    settle_bound_m = positive_float('settle_bound_m', settle_bound_m)
    settle_bound_rad = positive_float('settle_bound_rad', settle_bound_rad)
    final_window_s = positive_float('final_window_s', final_window_s)
    peak_after_s = finite_float('peak_after_s', peak_after_s)
    if peak_after_s < 0.0:
        raise ValueError(f'peak_after_s must be a finite number >= 0, got {peak_after_s!r}')

    position = np.hypot(series['x_e'], series['y_e'])
    angle = np.abs(series['theta_e'])
    bounds = _segment_bounds(t, switch_times)
    result = []
    for index, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:])):
        if lo == hi:  # two switches between the same two samples: nothing to measure
            continue
        ts, pos, ang = t[lo:hi], position[lo:hi], angle[lo:hi]
        final = ts >= ts[-1] - final_window_s
        peak = ts >= ts[0] + peak_after_s
        if not np.any(peak):
            peak = np.zeros_like(peak)
            peak[-1] = True
        t_pos = settling_time(ts, pos <= settle_bound_m)
        t_ang = settling_time(ts, ang <= settle_bound_rad)
        result.append(FormationMetrics(
            segment=index, t_start=float(ts[0]), t_end=float(ts[-1]),
            final_position_error_m=float(np.mean(pos[final])),
            final_angle_error_rad=float(np.mean(ang[final])),
            peak_position_error_m=float(np.max(pos[peak])),
            peak_angle_error_rad=float(np.max(ang[peak])),
            rms_position_error_m=float(np.sqrt(np.mean(pos ** 2))),
            rms_angle_error_rad=float(np.sqrt(np.mean(ang ** 2))),
            position_convergence_time_s=t_pos, angle_convergence_time_s=t_ang,
            convergence_time_s=max(t_pos, t_ang) if not (math.isnan(t_pos) or
                                                          math.isnan(t_ang)) else math.nan))
    return result


def _cell(value: float, digits: int) -> str:
    return '-' if math.isnan(value) else f'{value:.{digits}f}'


def to_markdown_table(metrics: Union[Sequence[FormationMetrics],
                                     Mapping[str, Sequence[FormationMetrics]]]) -> str:
    """A Markdown table of metrics; pass {robot: metrics} for a robot column.

    Angles are shown in degrees; '-' marks a segment that did not converge.
    """
    by_robot = metrics if isinstance(metrics, Mapping) else {'': metrics}
    named = isinstance(metrics, Mapping)
    header = (['robot'] if named else []) + [
        'segment', 't [s]', 'final pos [m]', 'final |θ| [deg]', 'peak pos [m]',
        'peak |θ| [deg]', 'RMS pos [m]', 'RMS θ [deg]', 'converged after [s]']
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for robot, rows in by_robot.items():
        for m in rows:
            if not isinstance(m, FormationMetrics):
                raise TypeError(f'metrics must be FormationMetrics, got {type(m).__name__}')
            cells = ([robot] if named else []) + [
                str(m.segment), f'{m.t_start:.1f}-{m.t_end:.1f}',
                _cell(m.final_position_error_m, 3),
                _cell(math.degrees(m.final_angle_error_rad), 2),
                _cell(m.peak_position_error_m, 3),
                _cell(math.degrees(m.peak_angle_error_rad), 2),
                _cell(m.rms_position_error_m, 3),
                _cell(math.degrees(m.rms_angle_error_rad), 2),
                _cell(m.convergence_time_s, 2)]
            lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


# ---- string stability of chains ---------------------------------------------------------
def chain_positions(leaders: Mapping[str, str]) -> dict:
    """Each follower's position in its chain: 1 follows a head leader (a robot that
    follows no one), 2 follows a robot at position 1, and so on.

    ``leaders`` maps each follower to the robot it follows. A leader cycle has no
    position and raises ValueError naming it.
    """
    positions: dict = {}
    for robot in leaders:
        chain, current = [robot], robot
        while current in leaders:
            current = leaders[current]
            if current in chain:
                raise ValueError(f"leader cycle {' -> '.join(chain + [current])}")
            chain.append(current)
        positions[robot] = len(chain) - 1
    return positions


@dataclass(frozen=True)
class ChainRobotErrors:
    """One follower's error over a whole run, against its position in the chain."""

    robot: str
    leader: str
    position: int
    peak_position_error_m: float
    rms_position_error_m: float
    peak_angle_error_rad: float
    rms_angle_error_rad: float


@dataclass(frozen=True)
class Amplification:
    """How the error grows from a follower (``leader``) to the one that follows it."""

    leader: str
    follower: str
    peak_ratio: float    # peak position error of follower / of leader
    rms_ratio: float     # RMS position error of follower / of leader


@dataclass(frozen=True)
class StringStability:
    robots: tuple        # ChainRobotErrors, ordered by chain position, then name
    ratios: tuple        # Amplification, one per follower whose leader is a follower

    @property
    def max_peak_ratio(self) -> float:
        """The largest peak amplification ratio (NaN when there is no follower of a
        follower): <= 1 means the error does not grow down the chain."""
        return max((a.peak_ratio for a in self.ratios), default=math.nan)


def _ratio(num: float, den: float) -> float:
    if den > 0.0:
        return num / den
    return math.nan if num == 0.0 else math.inf


def string_stability(errors: Mapping[str, Sequence], leaders: Mapping[str, str],
                     after_s: float = 0.0) -> StringStability:
    """Peak and RMS errors per follower against its chain position, and the
    amplification ratios from each follower to the next.

    ``errors`` maps a follower to its (t, x_e, y_e, theta_e) series (eq. 3; samples
    with t < ``after_s`` [s] are left out); ``leaders`` maps each follower to the robot it
    follows. The amplification ratio of a follower F whose leader L is itself a follower
    is peak|e_F| / peak|e_L| (and the same of the RMS values): a chain is string-stable
    on a run when every ratio is <= 1. Followers without data are left out.
    """
    after_s = finite_float('after_s', after_s)
    positions = chain_positions(leaders)
    rows = {}
    for robot, leader in leaders.items():
        if robot not in errors:
            continue
        t, x_e, y_e, theta_e = (np.asarray(c, dtype=float) for c in errors[robot])
        keep = t >= after_s
        if not keep.any():
            continue
        pos = position_error_norm(x_e[keep], y_e[keep])
        ang = np.abs(finite_array('theta_e', theta_e[keep]))
        rows[robot] = ChainRobotErrors(
            robot, leader, positions[robot], float(pos.max()),
            float(np.sqrt(np.mean(pos ** 2))), float(ang.max()),
            float(np.sqrt(np.mean(ang ** 2))))
    ordered = tuple(sorted(rows.values(), key=lambda r: (r.position, r.robot)))
    ratios = tuple(
        Amplification(r.leader, r.robot,
                      _ratio(r.peak_position_error_m, rows[r.leader].peak_position_error_m),
                      _ratio(r.rms_position_error_m, rows[r.leader].rms_position_error_m))
        for r in ordered if r.leader in rows)
    return StringStability(ordered, ratios)


def string_stability_table(result: StringStability) -> str:
    """A Markdown table: one row per follower along the chain, with its amplification
    ratio against its leader ('-' for a robot that follows a head leader)."""
    ratio_of = {a.follower: a for a in result.ratios}
    lines = ['| robot | follows | chain position | peak pos [m] | RMS pos [m] | '
             'peak |θ| [deg] | peak ratio | RMS ratio |', '|' + '---|' * 8]
    for r in result.robots:
        a = ratio_of.get(r.robot)
        lines.append(
            f'| {r.robot} | {r.leader} | {r.position} | {r.peak_position_error_m:.3f} | '
            f'{r.rms_position_error_m:.3f} | {math.degrees(r.peak_angle_error_rad):.2f} | '
            + (f'{a.peak_ratio:.3f} | {a.rms_ratio:.3f} |' if a else '- | - |'))
    return '\n'.join(lines) + '\n'
