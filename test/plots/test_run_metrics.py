"""analysis.run_metrics on synthetic signals with known answers, on a written bag (with
the plant's model_truth) and on a real short run."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from sim_bridge.analysis import run_metrics as rm
from sim_bridge.analysis.bagread import BagSeries, read_bag
from sim_bridge.bag import BagWriter

RUN_METRICS = [sys.executable, '-m', 'sim_bridge.analysis.run_metrics']


def uneven_times(T, n, seed=1):
    """n sorted times in [0, T], both ends included, randomly spaced."""
    rng = np.random.default_rng(seed)
    return np.concatenate(([0.0], np.sort(rng.uniform(0.0, T, n - 2)), [T]))


# -- integrals: IAE, ISE, effort -------------------------------------------------------
def test_iae_and_ise_of_an_exponential_match_the_closed_form_on_uneven_samples():
    e0, tau, T = 5.0, 1.5, 10.0
    t = uneven_times(T, 20000)
    e = -e0 * np.exp(-t / tau)           # the sign must not matter
    assert rm.iae(t, e) == pytest.approx(e0 * tau * (1 - math.exp(-T / tau)), rel=1e-4)
    assert rm.ise(t, e) == pytest.approx(e0 ** 2 * tau / 2 * (1 - math.exp(-2 * T / tau)),
                                         rel=1e-4)
    # over a window: the closed form between t1 and t2
    t1, t2 = 2.0, 4.0
    assert rm.iae(t, e, t1, t2) == pytest.approx(
        e0 * tau * (math.exp(-t1 / tau) - math.exp(-t2 / tau)), rel=1e-4)


def test_integral_is_exact_for_straight_lines_and_bridges_nan_samples():
    t = np.array([0.0, 0.5, 2.0, 3.0, 7.0])
    y = 2.0 * t + 1.0                    # ∫_0^7 = 49 + 7 = 56
    assert rm.integral(t, y) == pytest.approx(56.0)
    y_gap = y.copy()
    y_gap[2] = math.nan
    t_gap = t.copy()
    t_gap[3] = math.inf
    assert rm.integral(t, y_gap) == pytest.approx(56.0)     # a line, bridged exactly
    assert rm.integral(t_gap, y) == pytest.approx(56.0)
    # the window is clipped to the samples, and its ends are interpolated
    assert rm.integral(t, y, -5.0, 1.0) == pytest.approx(2.0)
    assert rm.integral(t, y, 1.0, 1.0) == 0.0
    assert math.isnan(rm.integral(t, y, 8.0, 9.0))
    assert math.isnan(rm.integral([1.0], [2.0]))
    assert math.isnan(rm.integral([0.0, 1.0], [math.nan, math.nan]))


def test_unsorted_and_repeated_times_are_sorted_and_kept_once():
    t = np.array([2.0, 0.0, 1.0, 1.0])
    y = np.array([2.0, 0.0, 1.0, 50.0])   # the repeated t keeps its first sample
    assert rm.integral(t, y) == pytest.approx(2.0)
    with pytest.raises(ValueError, match='shape'):
        rm.integral([0.0, 1.0], [1.0])


finite_times = st.lists(st.floats(0.0, 100.0), min_size=3, max_size=40, unique=True)


@settings(max_examples=60, deadline=None)
@given(finite_times, st.floats(0.0, 1.0), st.integers(0, 2 ** 31))
def test_iae_over_adjacent_windows_adds_up(times, fraction, seed):
    t = np.sort(np.array(times))
    e = np.random.default_rng(seed).normal(size=t.size)
    cut = t[0] + fraction * (t[-1] - t[0])
    whole = rm.iae(t, e)
    assert rm.iae(t, e, -math.inf, cut) + rm.iae(t, e, cut, math.inf) == \
        pytest.approx(whole, rel=1e-9, abs=1e-9)
    assert whole >= 0.0 and rm.ise(t, e) >= 0.0


def test_effort_of_a_constant_and_of_a_sine():
    t = np.linspace(0.0, 4.0, 4001)
    assert rm.effort(t, np.full_like(t, -300.0)) == pytest.approx(1200.0)
    # ∫|A sin(2πft)| over whole periods = 2 A T / π
    assert rm.effort(t, 10.0 * np.sin(2 * np.pi * 2.0 * t)) == pytest.approx(
        2 * 10.0 * 4.0 / np.pi, rel=1e-4)


# -- chattering ------------------------------------------------------------------------
def test_square_wave_sign_change_rate_is_twice_its_frequency():
    f, T = 3.0, 5.0
    t = np.linspace(0.0, T, 5001)
    u = 40.0 * np.sign(np.sin(2 * np.pi * f * t + 0.3))
    # 2 f T = 30 crossings of sin(2π f t + 0.3) in (0, T], none on a sample
    assert rm.sign_changes_per_s(t, u) == pytest.approx(2 * f)
    assert rm.sign_changes_per_s(t, np.abs(u)) == 0.0


def test_dead_band_ignores_noise_around_zero():
    t = np.linspace(0.0, 2.0, 201)
    u = np.where(t < 1.0, 1.0, -1.0)
    u[50:60] = 1e-9 * (-1.0) ** np.arange(10)       # numerical noise about zero
    assert rm.sign_changes_per_s(t, u, dead_band=1e-6) == pytest.approx(0.5)   # 1 in 2 s
    assert rm.sign_changes_per_s(t, u, dead_band=0.0) == pytest.approx(11 / 2.0)
    with pytest.raises(ValueError, match='dead_band'):
        rm.sign_changes_per_s(t, u, dead_band=-1.0)


def test_total_variation_of_a_sine_and_of_a_ramp():
    f, A, T = 2.0, 3.0, 5.0
    t = np.linspace(0.0, T, 10001)
    # each period goes 0 → A → −A → 0: 4 A of travel, f periods per second
    assert rm.total_variation_per_s(t, A * np.sin(2 * np.pi * f * t)) == \
        pytest.approx(4 * A * f, rel=1e-4)
    assert rm.total_variation_per_s(t, 0.7 * t) == pytest.approx(0.7)   # monotonic: the rise
    assert math.isnan(rm.total_variation_per_s([1.0], [1.0]))


@settings(max_examples=60, deadline=None)
@given(finite_times, st.integers(0, 2 ** 31), st.floats(-50.0, 50.0), st.floats(-5.0, 5.0))
def test_total_variation_ignores_offsets_and_scales_with_the_signal(times, seed, offset, gain):
    t = np.array(times)
    u = np.random.default_rng(seed).normal(size=t.size)
    tv = rm.total_variation_per_s(t, u)
    assert rm.total_variation_per_s(t, u + offset) == pytest.approx(tv, rel=1e-9, abs=1e-9)
    assert rm.total_variation_per_s(t, gain * u) == pytest.approx(abs(gain) * tv, rel=1e-9,
                                                                  abs=1e-9)
    # a sign change costs at least 2 × the dead band of travel: rate × 2 db ≤ TV
    assert rm.sign_changes_per_s(t, u, 0.1) * 0.2 <= tv + 1e-12


def test_saturation_fraction_counts_clipped_periods_and_skips_nan():
    flags = np.r_[np.ones(30), np.zeros(70)]
    assert rm.saturation_fraction(flags) == pytest.approx(0.3)
    assert rm.saturation_fraction(np.r_[flags, np.full(50, np.nan)]) == pytest.approx(0.3)
    assert rm.saturation_fraction(np.zeros(10)) == 0.0
    assert math.isnan(rm.saturation_fraction([]))
    assert math.isnan(rm.saturation_fraction([np.nan, np.nan]))   # a bag without the key


# -- settling, segments ----------------------------------------------------------------
def test_settling_time_of_an_exponential_at_a_stated_tolerance():
    t = uneven_times(10.0, 4000, seed=3)
    e = 2.0 * np.exp(-t)
    dt_max = np.max(np.diff(t))
    for tolerance in (0.2, 0.05):
        expected = math.log(2.0 / tolerance)
        assert expected <= rm.settling_time_s(t, e, tolerance) <= expected + dt_max
    assert rm.settling_time_s(t, e, 5.0) == 0.0
    assert math.isnan(rm.settling_time_s(t, e, 1e-6))          # not settled at the end
    e[-1] = math.nan                                           # a NaN sample is skipped
    assert rm.settling_time_s(t, e, 0.2) == pytest.approx(math.log(10.0), abs=dt_max)
    assert math.isnan(rm.settling_time_s([], [], 0.2))


def test_formation_segments_settle_and_their_integrals_add_to_the_run():
    """Segment 0: x_e = y_e = 3 e^-t; a switch at 10 s; segment 1: (0.6, 0.8) for 2 s,
    then 0.05 m; θ_e = 0.01 rad throughout."""
    t = np.round(np.arange(0.0, 20.0 + 1e-9, 0.01), 10)
    x = np.where(t < 10.0, 3 * np.exp(-t), np.where(t < 12.0 - 1e-9, 0.6, 0.03))
    y = np.where(t < 10.0, 3 * np.exp(-t), np.where(t < 12.0 - 1e-9, 0.8, 0.04))
    th = np.full_like(t, 0.01)
    out = rm.formation_segment_metrics(t, x, y, th, switch_times=[10.0, 30.0],
                                       settle_tolerance_m=0.2)
    assert sorted(out) == ['run', 'seg0', 'seg1']
    s0, s1 = out['seg0'], out['seg1']
    # |e| = 3√2 e^-t <= 0.2 from t = ln(15√2)
    assert s0['settling_position_s'] == pytest.approx(math.log(15 * math.sqrt(2)), abs=0.01)
    assert s0['settling_s'] == s0['settling_position_s'] and s0['settling_angle_s'] == 0.0
    assert s1['settling_s'] == pytest.approx(2.0) and s1['t_start_s'] == 10.0
    assert s0['peak_position_m'] == pytest.approx(3 * math.sqrt(2))
    assert s1['peak_position_m'] == pytest.approx(1.0)
    # (the straight line across the step at the switch adds up to 0.005 m·s to a side)
    assert s0['iae_position_m_s'] == pytest.approx(3 * math.sqrt(2) * (1 - math.exp(-10)),
                                                   abs=0.01)
    assert s1['iae_position_m_s'] == pytest.approx(1.0 * 2.0 + 0.05 * 8.0, abs=0.01)
    assert s1['ise_position_m2_s'] == pytest.approx(1.0 * 2.0 + 0.0025 * 8.0, abs=0.01)
    for key in ('iae_position_m_s', 'ise_position_m2_s', 'iae_angle_rad_s', 'ise_angle_rad2_s'):
        assert s0[key] + s1[key] == pytest.approx(out['run'][key], rel=1e-12)
    assert out['run']['iae_angle_rad_s'] == pytest.approx(0.01 * 20.0)
    assert out['run']['ise_angle_rad2_s'] == pytest.approx(1e-4 * 20.0)
    # a tighter tolerance is stated, and honoured
    tight = rm.formation_segment_metrics(t, x, y, th, [10.0], settle_tolerance_m=0.01)
    assert math.isnan(tight['seg1']['settling_s'])
    assert tight['seg0']['settling_position_s'] == pytest.approx(math.log(300 * math.sqrt(2)),
                                                                 abs=0.01)


def test_formation_metrics_without_samples_are_nan():
    out = rm.formation_segment_metrics([0.0, 1.0], [math.nan] * 2, [0.0] * 2, [0.0] * 2)
    assert set(out['seg0']) == set(rm.SEGMENT_KEYS) and set(out['run']) == set(rm.RUN_KEYS)
    assert all(math.isnan(v) for seg in out.values() for v in seg.values())


# -- tracking --------------------------------------------------------------------------
def test_tracking_rms_interpolates_a_measurement_sampled_apart():
    t_ref = np.linspace(0.0, 10.0, 101)
    t_meas = uneven_times(12.0, 300, seed=5) - 1.0            # covers the reference
    assert rm.tracking_rms(t_ref, 0.5 * t_ref, t_meas, 0.5 * t_meas - 0.1) == \
        pytest.approx(0.1)
    # a measurement covering only half the reference: the other half is not counted
    assert rm.tracking_rms(t_ref, np.where(t_ref <= 5, 1.0, 9.0), [0.0, 5.0], [0.7, 0.7]) == \
        pytest.approx(0.3)
    assert math.isnan(rm.tracking_rms(t_ref, t_ref, [], []))
    assert rm.rms([3.0, -4.0, math.nan]) == pytest.approx(math.sqrt(12.5))


# -- identification --------------------------------------------------------------------
def test_relative_error_against_a_known_truth():
    assert np.allclose(rm.relative_error([1.1, 0.9, -2.2], [1.0, 1.0, -2.0]), 0.1)
    assert math.isnan(rm.relative_error([1.0], [0.0])[0])
    # truth at coarse times, estimate on a fine grid: interpolated, NaN outside its span
    truth = rm.truth_at([0.5, 1.5, 3.0], [0.0, 1.0, 2.0], [2.0, 4.0, 6.0])
    assert truth[:2] == pytest.approx([3.0, 5.0]) and math.isnan(truth[2])


def test_median_outside_events_skips_the_seconds_after_each_event():
    t = np.round(np.arange(0.0, 20.0, 0.025), 10)
    error = np.full_like(t, 0.1)
    error[(t >= 5.0) & (t < 8.0)] = 0.9         # re-identifying after an event at 5 s
    error[(t >= 12.0) & (t < 13.0)] = 0.9       # and after one at 12 s (1 s of it)
    assert rm.median_outside_events(t, error, [5.0, 12.0], 3.0) == pytest.approx(0.1)
    mask = rm.outside_events(t, [5.0, 12.0], 3.0)
    assert np.count_nonzero(~mask) == 2 * 120
    # without events every sample is kept (160 of 800 at 0.9)
    assert error[rm.outside_events(t, [], 3.0)].mean() == pytest.approx(0.26)
    assert math.isnan(rm.median_outside_events(t, error, [0.0], 30.0))
    with pytest.raises(ValueError, match='exclude_after_s'):
        rm.outside_events(t, [], -1.0)


def _axis(t, **columns):
    return {'t': np.asarray(t, dtype=float), **{k: np.asarray(v, dtype=float)
                                                 for k, v in columns.items()}}


def test_identification_errors_of_g0_and_f1_plus_f2():
    t = np.round(np.arange(0.0, 10.0, 0.025), 10)
    g0 = 2e-5 * (1 + 0.01 * t)
    truth = _axis(t[::8], f1=np.full(t[::8].size, 1.0), f2=np.full(t[::8].size, 0.0),
                  g0=g0[::8], g1=np.zeros(t[::8].size))
    estimate = np.where(t < 4.0, 0.5, 1.2) * g0    # -50 % until 4 s, then +20 %
    cm = _axis(t, f1=np.full_like(t, 1.05), f2=np.full_like(t, -0.02), g0=estimate)
    out = rm.identification_errors(cm, truth, event_times=[0.0], exclude_after_s=4.0)
    assert out['g0_median_rel_error'] == pytest.approx(0.2, rel=1e-6)
    assert out['f_sum_median_abs_error'] == pytest.approx(0.03, rel=1e-6)
    assert rm.identification_errors(cm, truth, [], 0.0)['g0_median_rel_error'] == \
        pytest.approx(0.2, rel=1e-6)     # 233 of the 393 samples inside the truth at +20 %
    none = rm.identification_errors(cm, None)
    assert all(math.isnan(v) for v in none.values())
    pid = rm.identification_errors(_axis(t, f1=t * math.nan, f2=t * math.nan,
                                         g0=t * math.nan), truth)
    assert all(math.isnan(v) for v in pid.values())


# -- a whole run from a BagSeries ------------------------------------------------------
def synthetic_series():
    """r1 leads r2; r2 has cm_state and model_truth, r1 only commands and measurements
    (an inner loop without cm_state: the fallback). A switch at 5 s."""
    t = np.round(np.arange(0.0, 10.0 + 1e-9, 0.025), 10)
    n = t.size
    e = np.where(t < 5.0, np.exp(-t), 0.01)
    series = BagSeries(Path('synthetic'), switch_times=[5.0], leaders={'r2': [(0.0, 'r1')]})
    series.robots['r1'] = {
        'formation_error': _axis(t, x_e=np.zeros(n), y_e=np.zeros(n), theta_e=np.zeros(n)),
        'cmd_vel': _axis(t, v=np.full(n, 2.0), z=np.full(n, 0.1)),
        'odom': _axis(t, v=np.full(n, 1.9), x=np.zeros(n), y=np.zeros(n), theta=np.zeros(n),
                      omega=np.zeros(n)),
        'cmd_drive': _axis(t, v=np.full(n, 2.0), z=np.full(n, 0.1)),
        'joint_states': _axis(t, wheel_speed=np.full(n, 5.0), steering=np.full(n, 0.08))}
    cm = _axis(t, reference=np.full(n, 2.0), measured=np.full(n, 2.0) - 0.05, e=np.zeros(n),
               s=np.zeros(n), u=np.where(np.arange(n) % 2, 100.0, -100.0),
               f1=np.full(n, 1.0), f2=np.zeros(n), g0=np.where(t < 5.0, 3e-5, 2.2e-5),
               saturated=(t >= 7.5).astype(float))
    truth = _axis(t, f1=np.full(n, 1.0), f2=np.zeros(n), g0=np.full(n, 2e-5), g1=np.zeros(n))
    series.robots['r2'] = {
        'formation_error': _axis(t, x_e=e, y_e=np.zeros(n), theta_e=np.zeros(n)),
        'cm_speed': cm, 'cm_steering': dict(cm, u=np.zeros(n)),
        'truth_speed': truth}
    return series


def test_run_metrics_keys_values_and_json():
    series = synthetic_series()
    out = rm.run_metrics(series, settle_tolerance_m=0.1)
    assert not any(k.startswith('r1.seg') or k.startswith('r1.run') for k in out)
    assert {k.split('.')[1] for k in out if k.startswith('r2.')} == \
        {'seg0', 'seg1', 'run', 'speed', 'steering'}
    for robot in ('r1', 'r2'):
        for axis in rm.AXES:
            assert all(f'{robot}.{axis}.{k}' in out for k in rm.AXIS_KEYS)
    assert out['r2.seg0.settling_s'] == pytest.approx(math.log(10.0), abs=0.025)
    assert out['r2.seg1.settling_s'] == 0.0 and out['r2.seg1.t_start_s'] == 5.0
    assert out['r2.speed.tracking_rms'] == pytest.approx(0.05)
    assert out['r2.speed.effort'] == pytest.approx(1000.0)            # |u| = 100 for 10 s
    assert out['r2.speed.chattering_tv_per_s'] == pytest.approx(200.0 * 400 / 10.0)
    assert out['r2.speed.chattering_sign_changes_per_s'] == pytest.approx(40.0)
    assert out['r2.steering.effort'] == 0.0
    assert out['r2.steering.chattering_sign_changes_per_s'] == 0.0
    assert out['r2.speed.saturation_fraction'] == pytest.approx(101 / 401)   # t ≥ 7.5 s
    assert math.isnan(out['r1.speed.saturation_fraction'])                   # no cm_state
    # ĝ0 is 50 % high until the switch at 5 s, then 10 % high; 3 s after it are skipped:
    # 200 samples at 0.5, 81 at 0.1
    assert out['r2.speed.g0_median_rel_error'] == pytest.approx(0.5)
    assert rm.run_metrics(series, event_times=[0.0], exclude_after_events_s=5.0)[
        'r2.speed.g0_median_rel_error'] == pytest.approx(0.1)
    assert out['r2.speed.f_sum_median_abs_error'] == pytest.approx(0.0)
    assert math.isnan(out['r2.steering.g0_median_rel_error'])        # no truth_steering
    # r1 has no cm_state: cmd_vel against odom (2.0 − 1.9), cmd_drive against joint_states
    assert out['r1.speed.tracking_rms'] == pytest.approx(0.1)
    assert out['r1.steering.tracking_rms'] == pytest.approx(0.02)
    assert math.isnan(out['r1.speed.effort'])
    assert all(isinstance(v, float) for v in out.values())
    back = json.loads(json.dumps(out))
    assert back.keys() == out.keys()
    assert all(back[k] == out[k] or (math.isnan(back[k]) and math.isnan(out[k])) for k in out)


def test_followers_default_to_the_robots_with_a_leader():
    series = synthetic_series()
    assert rm.default_followers(series) == ['r2']
    series.leaders = {}
    assert rm.default_followers(series) == ['r1', 'r2']
    out = rm.run_metrics(series, followers=['r3'])      # asked for, but no data: NaN
    assert math.isnan(out['r3.seg0.settling_s']) and math.isnan(out['r3.run.iae_position_m_s'])


# -- the bag: model_truth parsing, the CLI ---------------------------------------------
def header(t):
    sec = int(math.floor(t))
    h = Header(frame_id='world')
    h.stamp.sec, h.stamp.nanosec = sec, int(round((t - sec) * 1e9))
    return h


def status(name, **values):
    return DiagnosticStatus(name=name, hardware_id='r2', values=[
        KeyValue(key=k, value=v if isinstance(v, str) else repr(float(v)))
        for k, v in values.items()])


def write_truth_bag(path):
    """r2 (leader r1 not in the bag) at 40 Hz for 6 s: cm_state with ĝ0 10 % high on the
    speed axis, model_truth at 10 Hz with g0 = 2e-5 (1 + t/10); a bad truth value at 1 s."""
    with BagWriter(path) as writer:
        writer.add_topic('/r2/cm_state', 'diagnostic_msgs/msg/DiagnosticArray')
        writer.add_topic('/r2/model_truth', 'diagnostic_msgs/msg/DiagnosticArray')
        writer.add_topic('/r2/formation_error', 'geometry_msgs/msg/Vector3Stamped')
        for k in range(241):
            t = k * 0.025
            ns = int(round(t * 1e9))
            g0 = 2e-5 * (1 + t / 10)
            cm = DiagnosticArray(header=header(t), status=[
                status(f'r2/{axis}', mode='cm', reference=1.0, measured=0.9, e=-0.1, s=-0.1,
                       u=50.0 * (-1) ** k, f1=1.1, f2=-0.05, g0=scale * g0)
                for axis, scale in (('speed', 1.1), ('steering', 0.8))])
            writer.write('/r2/cm_state', serialize_message(cm), ns, ns)
            error = Vector3Stamped(header=header(t))
            error.vector.x = math.exp(-t)
            writer.write('/r2/formation_error', serialize_message(error), ns, ns)
            if k % 4 == 0:
                bad = 'oops' if k == 40 else g0
                truth = DiagnosticArray(header=header(t), status=[
                    status('r2/model_truth/speed', f1=1.0, f2=0.0, g0=bad, g1=0.0),
                    status('r2/model_truth/steering', f1=1.0, f2=0.0, g0=g0, g1=0.9 * g0),
                    status('r2/model_truth/other', f1=1.0)])
                writer.write('/r2/model_truth', serialize_message(truth), ns, ns)
    return path


@pytest.fixture(scope='module')
def truth_bag(tmp_path_factory):
    return write_truth_bag(tmp_path_factory.mktemp('truth') / 'bag')


def test_bagread_reads_model_truth_per_axis(truth_bag):
    series = read_bag(truth_bag)
    r2 = series.robots['r2']
    assert sorted(k for k in r2 if k.startswith('truth_')) == ['truth_speed', 'truth_steering']
    for axis in rm.AXES:
        truth = r2[f'truth_{axis}']
        assert sorted(truth) == ['f1', 'f2', 'g0', 'g1', 't']
        assert len(truth['t']) == 61 and truth['t'][1] == pytest.approx(0.1)
        assert np.all(truth['f1'] == 1.0)
    speed, steering = r2['truth_speed'], r2['truth_steering']
    assert math.isnan(speed['g0'][10]) and speed['g0'][11] == pytest.approx(2.22e-5)
    assert steering['g1'][20] == pytest.approx(0.9 * 2e-5 * 1.2)


def test_run_metrics_of_a_bag_with_truth(truth_bag):
    out = rm.run_metrics(read_bag(truth_bag))
    assert out['r2.speed.g0_median_rel_error'] == pytest.approx(0.1)
    assert out['r2.steering.g0_median_rel_error'] == pytest.approx(0.2)
    assert out['r2.speed.f_sum_median_abs_error'] == pytest.approx(0.05)
    assert out['r2.speed.tracking_rms'] == pytest.approx(0.1)
    assert out['r2.speed.chattering_sign_changes_per_s'] == pytest.approx(240 / 6.0)
    assert out['r2.seg0.settling_position_s'] == pytest.approx(math.log(5.0), abs=0.025)


def cli(*args):
    return subprocess.run(RUN_METRICS + [str(a) for a in args], capture_output=True,
                          text=True, timeout=120)


def test_cli_prints_and_writes_the_dict(truth_bag, tmp_path):
    printed = cli(truth_bag)
    assert printed.returncode == 0, printed.stderr
    assert json.loads(printed.stdout) == pytest.approx(rm.run_metrics(read_bag(truth_bag)),
                                                       nan_ok=True)
    out = tmp_path / 'm.json'
    written = cli(truth_bag, '--json', out, '--settle-tolerance', '0.01')
    assert written.returncode == 0, written.stderr
    data = json.loads(out.read_text())
    assert data['r2.seg0.settling_position_s'] == pytest.approx(math.log(100.0), abs=0.025)


def test_cli_corrupt_bag_is_one_line_and_exit_1(truth_bag, tmp_path):
    data = next(Path(truth_bag).glob('*.mcap')).read_bytes()
    (tmp_path / 'cut').mkdir()
    (tmp_path / 'cut' / 'cut.mcap').write_bytes(data[:len(data) // 2])
    (tmp_path / 'empty').mkdir()
    for bag in (tmp_path / 'cut', tmp_path / 'empty', tmp_path / 'missing'):
        result = cli(bag)
        assert result.returncode == 1, result.stderr
        assert result.stderr.startswith('run_metrics: ') and result.stderr.count('\n') == 1
        assert 'Traceback' not in result.stderr and result.stdout == ''


def test_run_metrics_imports_neither_ros_nor_matplotlib():
    code = ('import sys, sim_bridge.analysis.run_metrics; '
            'print(sorted(m for m in ("rclpy", "matplotlib", "diagnostic_msgs") '
            'if m in sys.modules))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and result.stdout == '[]\n', result.stdout + result.stderr


# -- a real short run ------------------------------------------------------------------
@pytest.mark.integration
def test_run_metrics_of_a_real_quick_run(repo_root, tmp_path):
    run_dir = tmp_path / 'run'
    launch = subprocess.run(
        [sys.executable, '-m', 'sim_bridge.run.launcher', 'quick', '--duration', '10',
         '--run-dir', str(run_dir), '--no-plots', '--quiet', '--compose', 'all'],
        cwd=repo_root, capture_output=True, text=True, timeout=400,
        env={**os.environ, 'REPO_ROOT': str(repo_root)})
    assert launch.returncode == 0, launch.stdout[-3000:] + launch.stderr[-3000:]
    series = read_bag(run_dir / 'bag')
    out = rm.run_metrics(series)
    # r2 starts 7.07 m off its place (error (5, 5, 0)) and settles within the 10 s
    assert out['r2.seg0.peak_position_m'] == pytest.approx(math.hypot(5.0, 5.0), abs=0.1)
    assert 0.0 < out['r2.seg0.settling_position_s'] < 10.0
    assert 0.0 < out['r2.seg0.settling_s'] < 10.0
    assert out['r2.seg0.iae_position_m_s'] > 5.0 and out['r2.seg0.ise_position_m2_s'] > 25.0
    assert not any(k.startswith('r1.seg') for k in out)         # the leader has no segment
    for robot in ('r1', 'r2'):
        for axis in rm.AXES:
            for key in ('tracking_rms', 'effort', 'chattering_tv_per_s',
                        'chattering_sign_changes_per_s', 'saturation_fraction'):
                assert math.isfinite(out[f'{robot}.{axis}.{key}']), (robot, axis, key)
            assert out[f'{robot}.{axis}.effort'] > 0.0
            has_truth = series.has(robot, f'truth_{axis}')
            assert math.isfinite(out[f'{robot}.{axis}.g0_median_rel_error']) == has_truth
