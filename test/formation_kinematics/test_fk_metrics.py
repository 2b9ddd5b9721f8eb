import math

import numpy as np
import pytest

from formation_kinematics.metrics import (FormationMetrics, position_error_norm,
                                          summarize_formation_errors, to_markdown_table)


def test_position_error_norm():
    np.testing.assert_allclose(position_error_norm([3.0, 0.0], [4.0, -2.0]), [5.0, 2.0])
    with pytest.raises(ValueError, match='x_e must be finite'):
        position_error_norm([math.nan], [0.0])


def _decay_series():
    """Position error 3-4-5 scaled by exp(-t/2) for 20 s, constant angle error."""
    t = np.arange(0.0, 20.0 + 1e-9, 0.1)
    scale = np.exp(-t / 2.0)
    return t, 3.0 * scale, 4.0 * scale, np.full_like(t, -0.01)


def test_single_segment_known_numbers():
    t, x, y, th = _decay_series()
    (m,) = summarize_formation_errors(t, x, y, th, settle_bound_m=0.2, settle_bound_rad=0.035,
                                      final_window_s=5.0)
    pos = 5.0 * np.exp(-t / 2.0)
    assert (m.segment, m.t_start, m.t_end) == (0, 0.0, 20.0)
    assert m.final_position_error_m == pytest.approx(np.mean(pos[t >= 15.0 - 1e-9]))
    assert m.final_angle_error_rad == pytest.approx(0.01)
    assert m.peak_position_error_m == pytest.approx(5.0)
    assert m.rms_position_error_m == pytest.approx(np.sqrt(np.mean(pos ** 2)))
    # 5 exp(-t/2) <= 0.2  <=>  t >= 2 ln 25 = 6.438 s: first sample at or after it is 6.5
    assert m.position_convergence_time_s == pytest.approx(6.5)
    assert m.angle_convergence_time_s == 0.0
    assert m.convergence_time_s == pytest.approx(6.5) and m.converged


def test_peak_after_given_time():
    t, x, y, th = _decay_series()
    (m,) = summarize_formation_errors(t, x, y, th, peak_after_s=2.0)
    assert m.peak_position_error_m == pytest.approx(5.0 * math.exp(-1.0))


def test_segments_at_switch_times():
    t = np.arange(0.0, 30.0, 0.5)
    pos = np.where(t < 10.0, 0.1, np.where(t < 12.0, 2.0, 0.05))
    th = np.where((t >= 10.0) & (t < 14.0), 0.1, 0.0)
    metrics = summarize_formation_errors(t, pos, np.zeros_like(t), th, switch_times=[10.0, 50.0])
    assert len(metrics) == 2  # 50 s lies after the run: ignored
    first, second = metrics
    assert (first.t_start, first.t_end) == (0.0, 9.5)
    assert (second.t_start, second.t_end) == (10.0, 29.5)
    assert first.convergence_time_s == 0.0
    assert second.peak_position_error_m == 2.0
    assert second.position_convergence_time_s == pytest.approx(2.0)
    assert second.angle_convergence_time_s == pytest.approx(4.0)
    assert second.convergence_time_s == pytest.approx(4.0)
    assert second.final_position_error_m == pytest.approx(0.05)


def test_two_switches_between_samples_leave_no_empty_segment():
    t = np.arange(0.0, 10.0, 1.0)
    metrics = summarize_formation_errors(t, 0 * t, 0 * t, 0 * t, switch_times=[4.2, 4.5])
    assert [m.segment for m in metrics] == [0, 2]
    assert [(m.t_start, m.t_end) for m in metrics] == [(0.0, 4.0), (5.0, 9.0)]


def test_not_converged_is_nan():
    t = np.linspace(0.0, 10.0, 101)
    (m,) = summarize_formation_errors(t, np.full_like(t, 0.5), np.zeros_like(t),
                                      np.zeros_like(t))
    assert math.isnan(m.position_convergence_time_s) and math.isnan(m.convergence_time_s)
    assert not m.converged
    assert m.angle_convergence_time_s == 0.0


def test_markdown_table():
    t, x, y, th = _decay_series()
    metrics = summarize_formation_errors(t, x, y, th, switch_times=[10.0])
    table = to_markdown_table(metrics)
    lines = table.strip().splitlines()
    assert len(lines) == 4 and lines[0].startswith('| segment |')
    assert '| 0 | 0.0-9.9 |' in lines[2]
    named = to_markdown_table({'r2': metrics, 'r3': metrics[:1]})
    assert named.count('| r2 |') == 2 and named.count('| r3 |') == 1
    not_converged = summarize_formation_errors(t, np.ones_like(t), 0 * t, 0 * t)
    assert to_markdown_table(not_converged).strip().endswith('| - |')
    with pytest.raises(TypeError, match='metrics must be FormationMetrics'):
        to_markdown_table([1, 2])


@pytest.mark.parametrize('kwargs, message', [
    (dict(t=[0.0, 1.0, 1.0]), 't must be strictly increasing'),
    (dict(t=[]), 't must be a non-empty 1-D sequence'),
    (dict(x_e=[0.0, 1.0]), r'x_e must have the shape of t \(3,\), got \(2,\)'),
    (dict(theta_e=[0.0, math.nan, 0.0]), 'theta_e must be finite'),
    (dict(switch_times=[2.0, 1.0]), r'switch_times must be strictly increasing'),
    (dict(settle_bound_m=0.0), 'settle_bound_m must be a finite number > 0, got 0.0'),
    (dict(settle_bound_rad=-1.0), 'settle_bound_rad must be a finite number > 0, got -1.0'),
    (dict(final_window_s=math.inf), 'final_window_s must be a finite number > 0, got inf'),
    (dict(peak_after_s=-1.0), 'peak_after_s must be a finite number >= 0, got -1.0'),
])
def test_validation(kwargs, message):
    args = dict(t=[0.0, 1.0, 2.0], x_e=[0.0, 0.0, 0.0], y_e=[0.0, 0.0, 0.0],
                theta_e=[0.0, 0.0, 0.0])
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        summarize_formation_errors(**args)


def test_metrics_dataclass_is_frozen():
    (m,) = summarize_formation_errors([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert isinstance(m, FormationMetrics)
    with pytest.raises(AttributeError):
        m.segment = 3


def test_switch_time_validation():
    args = ([0.0, 1.0, 2.0], [0.0] * 3, [0.0] * 3, [0.0] * 3)
    with pytest.raises(ValueError, match='switch_times must be finite'):
        summarize_formation_errors(*args, switch_times=[math.nan])
    with pytest.raises(ValueError, match='switch_times must be a 1-D sequence'):
        summarize_formation_errors(*args, switch_times=[[1.0]])
