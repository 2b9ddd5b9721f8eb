"""Metrics of one run, from a bag's BagSeries: one small function per metric, and
``run_metrics`` that gathers them all in a flat, JSON-serialisable dict for a study.

Pure numpy (no rclpy: the BagSeries type is only annotated, the CLI reads the bag). The
per-segment settling times, peaks, RMS and final errors are formation_kinematics.metrics'
(``summarize_formation_errors``), so the study's numbers are those of metrics.md.

Conventions of every function here: samples whose time or value is NaN/inf are dropped
(a gap is bridged by the straight line between its neighbours), the rest is sorted by
time and a repeated time keeps its first sample, so unequal sampling is fine; integrals
are trapezoidal over the samples. A metric without data is NaN.

Keys of ``run_metrics`` (``<robot>`` as in the bag, e.g. r2; NaN where there is no data):

- per follower and formation segment ``seg<i>`` (i = switches before it, as metrics.py;
  segments cut at ``BagSeries.switch_times``): ``<robot>.seg<i>.t_start_s``, ``t_end_s``, ``settling_s`` (the later of position and
  angle, as metrics.md's "converged after"), ``settling_position_s``,
  ``settling_angle_s``, ``iae_position_m_s``, ``ise_position_m2_s``, ``iae_angle_rad_s``,
  ``ise_angle_rad2_s``, ``peak_position_m``, ``peak_angle_rad``, ``rms_position_m``,
  ``rms_angle_rad``, ``final_position_m``, ``final_angle_rad`` (position: the norm
  sqrt(x_e² + y_e²) of eq. 3's error; angle: |θ_e|); and over the whole run
  ``<robot>.run.<key>`` for the keys that need no segment (times, IAE, ISE, peaks, RMS);
- per robot with an inner loop (leader too) and axis ``speed`` / ``steering``:
  ``<robot>.<axis>.tracking_rms`` [m/s or rad] (cm_state reference − measured; without
  cm_state, cmd_vel/cmd_drive against odom/joint_states as figures.inner_loop_tracking),
  ``effort`` (∫|u| dt: [N m s] in the torque modes, [m] or [rad s] in cm_compensation),
  ``chattering_tv_per_s`` (total variation of u per second, [u]/s),
  ``chattering_sign_changes_per_s`` [1/s], ``saturation_fraction`` (the share of
  periods whose u was clipped at the axis' limit, from cm_state's ``saturated``; NaN
  for passthrough and for bags recorded before that key), ``g0_median_rel_error``
  (|ĝ0 − g0|/|g0|) and ``f_sum_median_abs_error`` (|f̂1 + f̂2 − (f1 + f2)|), both
  dimensionless medians over the samples outside ``exclude_after_events_s`` after each
  event, against the plant's /<robot>/model_truth. passthrough's u is 0 (effort and
  chattering 0); pid identifies nothing (identification errors NaN).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import TYPE_CHECKING, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from formation_kinematics.metrics import settling_time, summarize_formation_errors

if TYPE_CHECKING:   # the type only: importing bagread would import the ROS message types
    from sim_bridge.analysis.bagread import BagSeries

AXES = ('speed', 'steering')
SETTLE_TOLERANCE_M = 0.2       # metrics.py's settle_bound_m (plot_bag's --settle-bound)
SETTLE_TOLERANCE_RAD = 0.035   # metrics.py's settle_bound_rad
DEAD_BAND = 1e-6               # |u| at or below this has no sign (numerical noise) [u]
WHEELBASE_M = 1.9              # l of every scenario (fallback steering setpoint only)
WHEEL_RADIUS_M = 0.4           # r of every scenario (fallback wheel speed only)
SEGMENT_KEYS = ('t_start_s', 't_end_s', 'settling_s', 'settling_position_s',
                'settling_angle_s', 'iae_position_m_s', 'ise_position_m2_s',
                'iae_angle_rad_s', 'ise_angle_rad2_s', 'peak_position_m', 'peak_angle_rad',
                'rms_position_m', 'rms_angle_rad', 'final_position_m', 'final_angle_rad')
RUN_KEYS = ('t_start_s', 't_end_s', 'iae_position_m_s', 'ise_position_m2_s',
            'iae_angle_rad_s', 'ise_angle_rad2_s', 'peak_position_m', 'peak_angle_rad',
            'rms_position_m', 'rms_angle_rad')
AXIS_KEYS = ('tracking_rms', 'effort', 'chattering_tv_per_s',
             'chattering_sign_changes_per_s', 'saturation_fraction', 'g0_median_rel_error',
             'f_sum_median_abs_error')


# -- samples ---------------------------------------------------------------------------
def clean_samples(t, *values) -> Tuple[np.ndarray, ...]:
    """(t, *values) with every sample that is non-finite in any of them dropped, sorted by
    t, a repeated t keeping its first sample: what every metric here integrates."""
    t = np.asarray(t, dtype=float).ravel()
    columns = [np.asarray(v, dtype=float).ravel() for v in values]
    for c in columns:
        if c.shape != t.shape:
            raise ValueError(f'every series must have the shape of t {t.shape}, got {c.shape}')
    keep = np.isfinite(t)
    for c in columns:
        keep &= np.isfinite(c)
    order = np.argsort(t[keep], kind='stable')
    t = t[keep][order]
    columns = [c[keep][order] for c in columns]
    first = np.concatenate(([True], np.diff(t) > 0.0)) if t.size else np.zeros(0, bool)
    return (t[first], *(c[first] for c in columns))


def integral(t, y, t_start: float = -math.inf, t_end: float = math.inf) -> float:
    """∫ y dt [y·s] of the straight lines between the samples, over [t_start, t_end]
    clipped to the samples' span (ends interpolated, so integrals over adjacent
    intervals add up); NaN with fewer than 2 samples or no overlap."""
    t, y = clean_samples(t, y)
    if t.size < 2:
        return math.nan
    lo, hi = max(t_start, t[0]), min(t_end, t[-1])
    if hi < lo:
        return math.nan
    inner = (t > lo) & (t < hi)
    ts = np.concatenate(([lo], t[inner], [hi]))
    ys = np.concatenate(([np.interp(lo, t, y)], y[inner], [np.interp(hi, t, y)]))
    return float(np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(ts)))


def duration_s(t) -> float:
    """Span [s] of the finite times; NaN with fewer than 2 samples."""
    t = np.asarray(t, dtype=float)
    t = t[np.isfinite(t)]
    return float(t.max() - t.min()) if t.size >= 2 else math.nan


# -- formation error -------------------------------------------------------------------
def iae(t, error, t_start: float = -math.inf, t_end: float = math.inf) -> float:
    """Integral of the absolute error ∫|e| dt [e·s] (m·s for a position, rad·s for an
    angle) over [t_start, t_end]: the error's size and duration in one number."""
    return integral(t, np.abs(np.asarray(error, dtype=float)), t_start, t_end)


def ise(t, error, t_start: float = -math.inf, t_end: float = math.inf) -> float:
    """Integral of the squared error ∫e² dt [e²·s] over [t_start, t_end]: as IAE but
    weighing large errors (the transient) more."""
    return integral(t, np.square(np.asarray(error, dtype=float)), t_start, t_end)


def settling_time_s(t, error, tolerance: float = SETTLE_TOLERANCE_M) -> float:
    """Time [s] from the first sample after which |error| stays <= tolerance (same unit
    as the error); NaN if it is above at the last sample (metrics.py's rule)."""
    t, error = clean_samples(t, error)
    if t.size == 0:
        return math.nan
    return settling_time(t, np.abs(error) <= tolerance)


def peak(error) -> float:
    """max |error| over the finite samples (same unit as the error); NaN if none."""
    e = np.abs(np.asarray(error, dtype=float))
    e = e[np.isfinite(e)]
    return float(e.max()) if e.size else math.nan


def segment_edges(t, switch_times) -> List[Tuple[float, float]]:
    """[(start, end)] [s] of the formation segments as summarize_formation_errors cuts
    them: at the switches inside (t_0, t_end], the first from -inf, the last to +inf."""
    t = np.asarray(t, dtype=float)
    inside = [float(s) for s in sorted(switch_times) if t.size and t[0] < s <= t[-1]]
    edges = [-math.inf] + inside + [math.inf]
    return list(zip(edges[:-1], edges[1:]))


def formation_segment_metrics(t, x_e, y_e, theta_e, switch_times=(),
                              settle_tolerance_m: float = SETTLE_TOLERANCE_M,
                              settle_tolerance_rad: float = SETTLE_TOLERANCE_RAD
                              ) -> Dict[str, Dict[str, float]]:
    """{'seg<i>': {SEGMENT_KEYS: value}, 'run': {RUN_KEYS: value}} of one follower's eq. 3 error:
    settling, peaks, RMS and final values from metrics.py, IAE/ISE of the position norm
    [m·s, m²·s] and of |θ_e| [rad·s, rad²·s] over each segment's time span."""
    t, x_e, y_e, theta_e = clean_samples(t, x_e, y_e, theta_e)
    if t.size == 0:
        return {'seg0': {k: math.nan for k in SEGMENT_KEYS},
                'run': {k: math.nan for k in RUN_KEYS}}
    position, angle = np.hypot(x_e, y_e), np.abs(theta_e)
    edges = segment_edges(t, switch_times)
    out: Dict[str, Dict[str, float]] = {}
    summaries = summarize_formation_errors(
        t, x_e, y_e, theta_e, switch_times=[s for s, _ in edges[1:]],
        settle_bound_m=settle_tolerance_m, settle_bound_rad=settle_tolerance_rad)
    for m in summaries:
        lo, hi = edges[m.segment]
        out[f'seg{m.segment}'] = {
            't_start_s': m.t_start, 't_end_s': m.t_end, 'settling_s': m.convergence_time_s,
            'settling_position_s': m.position_convergence_time_s,
            'settling_angle_s': m.angle_convergence_time_s,
            'iae_position_m_s': iae(t, position, lo, hi),
            'ise_position_m2_s': ise(t, position, lo, hi),
            'iae_angle_rad_s': iae(t, angle, lo, hi), 'ise_angle_rad2_s': ise(t, angle, lo, hi),
            'peak_position_m': m.peak_position_error_m, 'peak_angle_rad': m.peak_angle_error_rad,
            'rms_position_m': m.rms_position_error_m, 'rms_angle_rad': m.rms_angle_error_rad,
            'final_position_m': m.final_position_error_m,
            'final_angle_rad': m.final_angle_error_rad}
    out['run'] = dict(t_start_s=float(t[0]), t_end_s=float(t[-1]),
                      iae_position_m_s=iae(t, position), ise_position_m2_s=ise(t, position),
                      iae_angle_rad_s=iae(t, angle), ise_angle_rad2_s=ise(t, angle),
                      peak_position_m=peak(position), peak_angle_rad=peak(angle),
                      rms_position_m=rms(position), rms_angle_rad=rms(angle))
    return out


# -- inner loop ------------------------------------------------------------------------
def rms(values) -> float:
    """Root mean square over the finite samples (same unit); NaN if none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v ** 2))) if v.size else math.nan


def tracking_rms(t_reference, reference, t_measured, measured) -> float:
    """RMS of reference − measured [axis unit], the measurement interpolated to the
    reference's times inside the span both cover (for signals sampled apart)."""
    t_r, r = clean_samples(t_reference, reference)
    t_m, m = clean_samples(t_measured, measured)
    if t_r.size == 0 or t_m.size == 0:
        return math.nan
    inside = (t_r >= t_m[0]) & (t_r <= t_m[-1])
    return rms(r[inside] - np.interp(t_r[inside], t_m, m))


def effort(t, u) -> float:
    """Control effort ∫|u| dt [u·s] (N·m·s for a torque): how much the loop pushes."""
    return integral(t, np.abs(np.asarray(u, dtype=float)))


def total_variation_per_s(t, u) -> float:
    """Σ|u(k+1) − u(k)| per second of run [u/s]: chattering as input travel, which a
    smooth input of the same size does not have."""
    t, u = clean_samples(t, u)
    span = duration_s(t)
    if not span > 0.0:
        return math.nan
    return float(np.sum(np.abs(np.diff(u))) / span)


def sign_changes_per_s(t, u, dead_band: float = DEAD_BAND) -> float:
    """Sign changes of u per second [1/s], samples with |u| <= dead_band skipped (they
    have no sign: noise around zero would count as switching)."""
    if not dead_band >= 0.0:
        raise ValueError(f'dead_band must be a number >= 0, got {dead_band!r}')
    t, u = clean_samples(t, u)
    span = duration_s(t)
    if not span > 0.0:
        return math.nan
    signs = np.sign(u[np.abs(u) > dead_band])
    return float(np.count_nonzero(signs[1:] != signs[:-1]) / span)


def saturation_fraction(saturated) -> float:
    """Share [0, 1] of the periods whose input was clipped at its limit (``saturated``:
    1 or 0 per period; NaN samples are left out). An input at its limit for most periods
    is a bang-bang loop, whatever its law: its effort and chattering say little then, and
    a model identified from those periods describes the plant at its limits."""
    flags = np.asarray(saturated, dtype=float)
    flags = flags[np.isfinite(flags)]
    return float(np.mean(flags > 0.5)) if flags.size else math.nan


def commanded_steering_rad(robot_data, wheelbase_m: float = WHEELBASE_M):
    """(t [s], steering setpoint [rad], what it is) of a robot's BagSeries data: the
    cm_state reference, else cmd_drive's angle, else atan(l ω / v) of cmd_vel; None
    without any (the figures' inner-loop plot draws the same)."""
    if 'cm_steering' in robot_data and np.isfinite(robot_data['cm_steering']['reference']).any():
        d = robot_data['cm_steering']
        return d['t'], d['reference'], 'steering reference (cm_state)'
    if 'cmd_drive' in robot_data:
        d = robot_data['cmd_drive']
        return d['t'], d['z'], 'cmd_drive steering'
    if 'cmd_vel' in robot_data:
        d = robot_data['cmd_vel']
        with np.errstate(divide='ignore', invalid='ignore'):
            phi = np.where(np.abs(d['v']) > 1e-3, np.arctan(wheelbase_m * d['z'] / d['v']), 0.0)
        return d['t'], phi, 'atan(l w / v) of cmd_vel'
    return None


def _has_values(data, kind, *columns) -> bool:
    return kind in data and all(np.isfinite(data[kind][c]).any() for c in columns)


def axis_tracking_rms(robot_data, axis: str, wheelbase_m: float = WHEELBASE_M,
                      wheel_radius_m: float = WHEEL_RADIUS_M) -> float:
    """Inner-loop tracking RMS of one axis [m/s or rad]: cm_state's reference − measured
    (every inner-loop mode publishes it), else the commands against the measurements."""
    cm = f'cm_{axis}'
    if _has_values(robot_data, cm, 'reference', 'measured'):
        d = robot_data[cm]
        return tracking_rms(d['t'], d['reference'], d['t'], d['measured'])
    if axis == 'speed':
        command = next((robot_data[k] for k in ('cmd_vel', 'cmd_drive') if k in robot_data),
                       None)
        if command is None:
            return math.nan
        if _has_values(robot_data, 'odom', 'v'):
            t_m, measured = robot_data['odom']['t'], robot_data['odom']['v']
        elif _has_values(robot_data, 'joint_states', 'wheel_speed'):
            js = robot_data['joint_states']
            t_m, measured = js['t'], js['wheel_speed'] * wheel_radius_m
        else:
            return math.nan
        return tracking_rms(command['t'], command['v'], t_m, measured)
    setpoint = commanded_steering_rad(robot_data, wheelbase_m)
    if setpoint is None or not _has_values(robot_data, 'joint_states', 'steering'):
        return math.nan
    js = robot_data['joint_states']
    return tracking_rms(setpoint[0], setpoint[1], js['t'], js['steering'])


# -- identification against the plant's truth -----------------------------------------
def truth_at(t, truth_t, truth_values) -> np.ndarray:
    """The truth interpolated to times t; NaN outside the truth's span (no
    extrapolation: the plant had not said)."""
    t = np.asarray(t, dtype=float)
    truth_t, truth_values = clean_samples(truth_t, truth_values)
    out = np.full(t.shape, math.nan)
    if truth_t.size == 0:
        return out
    inside = (t >= truth_t[0]) & (t <= truth_t[-1])
    out[inside] = np.interp(t[inside], truth_t, truth_values)
    return out


def relative_error(estimate, truth) -> np.ndarray:
    """|estimate − truth| / |truth| per sample (dimensionless); NaN where truth is 0."""
    estimate, truth = np.asarray(estimate, dtype=float), np.asarray(truth, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        out = np.abs(estimate - truth) / np.abs(truth)
    return np.where(truth != 0.0, out, math.nan)


def outside_events(t, event_times: Iterable[float], exclude_after_s: float) -> np.ndarray:
    """True for the times not within [event, event + exclude_after_s) of any event: the
    estimator is expected to be off while it re-identifies after a switch or load step."""
    if not exclude_after_s >= 0.0:
        raise ValueError(f'exclude_after_s must be a number >= 0, got {exclude_after_s!r}')
    t = np.asarray(t, dtype=float)
    keep = np.ones(t.shape, dtype=bool)
    for event in event_times:
        keep &= ~((t >= event) & (t < event + exclude_after_s))
    return keep


def median_outside_events(t, values, event_times: Iterable[float] = (),
                          exclude_after_s: float = 3.0) -> float:
    """Median of the finite values outside exclude_after_s [s] after each event; NaN
    if none are left."""
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    keep = outside_events(t, event_times, exclude_after_s) & np.isfinite(values)
    return float(np.median(values[keep])) if np.any(keep) else math.nan


def identification_errors(cm, truth, event_times: Iterable[float] = (),
                          exclude_after_s: float = 3.0) -> Dict[str, float]:
    """{'g0_median_rel_error', 'f_sum_median_abs_error'} (dimensionless) of one axis'
    cm_state row against its model_truth row (truth interpolated to cm_state's times);
    NaN without truth or without an identified model (pid, passthrough)."""
    nan = {'g0_median_rel_error': math.nan, 'f_sum_median_abs_error': math.nan}
    if cm is None or truth is None or len(truth['t']) == 0:
        return nan
    events = list(event_times)
    t = np.asarray(cm['t'], dtype=float)
    g0 = truth_at(t, truth['t'], truth['g0'])
    f_sum = truth_at(t, truth['t'], np.asarray(truth['f1']) + np.asarray(truth['f2']))
    estimate_sum = np.asarray(cm['f1'], dtype=float) + np.asarray(cm['f2'], dtype=float)
    return {'g0_median_rel_error': median_outside_events(
                t, relative_error(cm['g0'], g0), events, exclude_after_s),
            'f_sum_median_abs_error': median_outside_events(
                t, np.abs(estimate_sum - f_sum), events, exclude_after_s)}


def axis_metrics(robot_data, axis: str, event_times: Iterable[float] = (),
                 exclude_after_events_s: float = 3.0, dead_band: float = DEAD_BAND,
                 wheelbase_m: float = WHEELBASE_M,
                 wheel_radius_m: float = WHEEL_RADIUS_M) -> Dict[str, float]:
    """{AXIS_KEYS: value} of one robot's inner-loop axis (see the module docstring)."""
    cm = robot_data.get(f'cm_{axis}')
    u_t, u = (cm['t'], cm['u']) if cm is not None else ((), ())
    out = {'tracking_rms': axis_tracking_rms(robot_data, axis, wheelbase_m, wheel_radius_m),
           'effort': effort(u_t, u), 'chattering_tv_per_s': total_variation_per_s(u_t, u),
           'chattering_sign_changes_per_s': sign_changes_per_s(u_t, u, dead_band),
           'saturation_fraction': saturation_fraction(
               cm['saturated'] if cm is not None and 'saturated' in cm else ())}
    out.update(identification_errors(cm, robot_data.get(f'truth_{axis}'), event_times,
                                     exclude_after_events_s))
    return out


# -- one run ---------------------------------------------------------------------------
def default_followers(series: 'BagSeries') -> List[str]:
    """The robots with a leader (/<robot>/formation_leader) and a formation_error; all
    robots with a formation_error if the bag names no leader."""
    with_error = [r for r in sorted(series.robots) if series.has(r, 'formation_error')]
    named = [r for r in with_error if r in series.leaders]
    return named if series.leaders else with_error


def _inner_loop_robots(series: 'BagSeries') -> List[str]:
    kinds = ('cm_speed', 'cm_steering', 'cmd_vel', 'cmd_drive')
    return [r for r in sorted(series.robots) if any(series.has(r, k) for k in kinds)]


def run_metrics(series: 'BagSeries', followers: Optional[Sequence[str]] = None,
                settle_tolerance_m: float = SETTLE_TOLERANCE_M,
                exclude_after_events_s: float = 3.0, event_times: Iterable[float] = (),
                settle_tolerance_rad: float = SETTLE_TOLERANCE_RAD,
                dead_band: float = DEAD_BAND, wheelbase_m: float = WHEELBASE_M,
                wheel_radius_m: float = WHEEL_RADIUS_M) -> Dict[str, float]:
    """Every metric of a run as {key: float} (key scheme: the module docstring).

    followers: default ``default_followers``; event_times [s] (e.g. load changes) are
    added to the formation switch times for the identification errors' exclusion.
    """
    followers = default_followers(series) if followers is None else list(followers)
    events = sorted(set(series.switch_times) | {float(e) for e in event_times})
    out: Dict[str, float] = {}
    for robot in followers:
        e = series.robots.get(robot, {}).get('formation_error')
        columns = ((e['t'], e['x_e'], e['y_e'], e['theta_e']) if e is not None
                   else ((), (), (), ()))
        segments = formation_segment_metrics(*columns, switch_times=series.switch_times,
                                             settle_tolerance_m=settle_tolerance_m,
                                             settle_tolerance_rad=settle_tolerance_rad)
        for segment, values in segments.items():
            for key, value in values.items():
                out[f'{robot}.{segment}.{key}'] = float(value)
    for robot in _inner_loop_robots(series):
        for axis in AXES:
            values = axis_metrics(series.robots[robot], axis, events, exclude_after_events_s,
                                  dead_band, wheelbase_m, wheel_radius_m)
            for key in AXIS_KEYS:
                out[f'{robot}.{axis}.{key}'] = float(values[key])
    return out


# -- command line ----------------------------------------------------------------------
def _number_list(text: str) -> List[float]:
    try:
        return [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be comma-separated numbers, got {text!r}')


def main(argv: Optional[List[str]] = None) -> int:
    """Print (or --json write) run_metrics of a bag; exit 1 with one line on a bad bag."""
    parser = argparse.ArgumentParser(prog='run_metrics', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--json', metavar='OUT', help='write the dict to this file')
    parser.add_argument('--settle-tolerance', type=float, default=SETTLE_TOLERANCE_M,
                        help='position error bound of settling [m] (default %(default)g)')
    parser.add_argument('--settle-tolerance-angle', type=float, default=SETTLE_TOLERANCE_RAD,
                        help='angle error bound of settling [rad] (default %(default)g)')
    parser.add_argument('--exclude-after-events', type=float, default=3.0,
                        help='identification errors skip this long after each event [s]')
    parser.add_argument('--event-times', type=_number_list, default=[],
                        help='extra event times [s], comma-separated (e.g. load steps)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    from sim_bridge.analysis.bagread import read_bag   # ROS message types: only here
    from sim_bridge.bag.errors import BagError
    try:
        series = read_bag(args.bag)
    except BagError as error:
        print(f'run_metrics: {error}', file=sys.stderr)
        return 1
    for warning in series.warnings:
        print(f'run_metrics: warning: {warning}', file=sys.stderr)
    metrics = run_metrics(series, settle_tolerance_m=args.settle_tolerance,
                          settle_tolerance_rad=args.settle_tolerance_angle,
                          exclude_after_events_s=args.exclude_after_events,
                          event_times=args.event_times)
    # NaN is written as JSON's common extension NaN, which json.load reads back.
    text = json.dumps(metrics, indent=1, sort_keys=True)
    if args.json:
        try:
            with open(args.json, 'w') as stream:
                stream.write(text + '\n')
        except OSError as error:
            print(f'run_metrics: cannot write {args.json}: {error}', file=sys.stderr)
            return 1
        print(f'run_metrics: {len(metrics)} metrics written to {args.json}')
    else:
        print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
