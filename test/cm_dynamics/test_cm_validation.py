"""Every validation rule: a bad value raises ValueError naming the value and the rule."""
import math

import pytest

from cm_dynamics import sliding_mode as sm
from cm_dynamics.axis_controller import (CharacteristicModelAxis, PidAxis,
                                         default_axis_config, make_axis_controller)
from cm_dynamics.identification import (CharacteristicModelBounds,
                                        CharacteristicModelEstimate,
                                        CharacteristicModelIdentifier)
from cm_dynamics.pid import PID
from support.plants import LinearCharacteristicPlant, SteeringRackPlant, VelocityPlant

T = 0.025
BOUNDS = CharacteristicModelBounds(g0=(1e-5, 1e-2))


def _identifier(**kwargs):
    return CharacteristicModelIdentifier(BOUNDS, **kwargs)


def _axis(**kwargs):
    args = dict(identifier=_identifier(), period=T, u_min=-1.0, u_max=1.0, q=4.0,
                epsilon=0.1)
    args.update(kwargs)
    return CharacteristicModelAxis(**args)


def _pid(**kwargs):
    args = dict(kp=1.0, ki=1.0, kd=0.0, period=T, u_min=-1.0, u_max=1.0)
    args.update(kwargs)
    return PID(**args)


CASES = [
    # identification
    (lambda: CharacteristicModelEstimate(math.nan, 0, 1), r'estimate.f1 must be a finite'),
    (lambda: CharacteristicModelEstimate(1, 'a', 1), r'estimate.f2 must be a real number'),
    (lambda: CharacteristicModelBounds(g0=(-1e-3, 1e-3)), r'bounds.g0 must not contain 0'),
    (lambda: CharacteristicModelBounds(g0=(1e-2, 1e-3)), r'bounds.g0 must satisfy min < max'),
    (lambda: CharacteristicModelBounds(g0=1e-3), r'bounds.g0 must be a \(min, max\) pair'),
    (lambda: CharacteristicModelBounds(g0=(1e-3, 1.0), f1=(1.0, math.inf)),
     r'bounds.f1\[1\] must be a finite'),
    (lambda: CharacteristicModelBounds(g0=(1e-3, 1.0), g1_over_g0_max=1.0),
     r'bounds.g1_over_g0_max must be in \[0, 1\)'),
    (lambda: CharacteristicModelIdentifier((1e-5, 1e-2)), r'bounds must be a'),
    (lambda: _identifier(order=14), r'order must be 12 or 13'),
    (lambda: _identifier(order=True), r'order must be 12 or 13'),
    (lambda: _identifier(forgetting_factor=0.0), r'forgetting_factor must be in \(0, 1\]'),
    (lambda: _identifier(forgetting_factor=1.01), r'forgetting_factor must be in \(0, 1\]'),
    (lambda: _identifier(input_scale=0.0), r'input_scale must be a finite number > 0'),
    (lambda: _identifier(bias_gain=0.0), r'bias_gain must be in \(0, 1\]'),
    (lambda: _identifier(initial_covariance=-1.0), r'initial_covariance must be a finite number > 0'),
    (lambda: _identifier(covariance_trace_max=math.nan), r'covariance_trace_max must be a finite'),
    (lambda: _identifier(covariance_trace_min=-1.0), r'covariance_trace_min must be >= 0'),
    (lambda: _identifier(covariance_trace_min=10.0, covariance_trace_max=5.0),
     r'covariance_trace_min must be < covariance_trace_max'),
    (lambda: _identifier(initial_covariance=1e4), r'initial_covariance \* n_parameters'),
    (lambda: _identifier(dead_zone=-1e-3), r'dead_zone must be >= 0'),
    (lambda: _identifier(increment_scale=0.0), r'increment_scale must be a finite number > 0'),
    (lambda: _identifier(with_bias=1), r'with_bias must be a bool'),
    (lambda: _identifier(initial_estimate=(1.6, -0.7, 1e-3)), r'initial_estimate must be a'),
    (lambda: _identifier(initial_estimate=CharacteristicModelEstimate(3.0, -0.7, 1e-3)),
     r'initial_estimate.f1 must be in bounds.f1 \[1.4331, 2\], got 3.0'),
    (lambda: CharacteristicModelIdentifier(
        CharacteristicModelBounds(g0=(1e-3, 1.0)), CharacteristicModelEstimate(
            1.6, -0.7, 1e-2, 0.5), order=12),
     r'initial_estimate.g1 must satisfy \|g1\| <= bounds.g1_over_g0_max'),
    (lambda: _identifier().update(1.0, 1.0, 1.0, math.inf), r'u must be a finite'),
    # sliding mode
    (lambda: sm.equivalent_control(0.1, 0.1, 1.6, -0.7, 0.0), r'g0 must be non-zero'),
    (lambda: sm.switching_control(0.1, 4.0, 0.1, T, 1.0, boundary_layer=0.0),
     r'boundary_layer must be a finite number > 0'),
    (lambda: sm.minimum_boundary_layer(T, 50.0, 0.1), r'q\*T must be in \(0, 1\)'),
    (lambda: sm.quasi_sliding_band(T, 4.0, 0.1, 0.0, boundary_layer=1e-4),
     r'boundary_layer must be >= epsilon T / \(1 - qT\)'),
    (lambda: sm.quasi_sliding_band(T, 4.0, 0.1, 0.01), r'epsilon > f_m / T'),
    (lambda: sm.quasi_sliding_band(T, 4.0, 0.1, -0.01), r'disturbance_bound must be >= 0'),
    (lambda: sm.check_sliding_conditions(0.0, 4.0, 0.1, 0.1, 0.0), r'T must be a finite number > 0'),
    (lambda: sm.check_sliding_conditions(T, 4.0, 0.0, 0.1, 0.0), r'epsilon must be a finite number > 0'),
    # PID
    (lambda: _pid(kp=-1.0), r'kp must be >= 0'),
    (lambda: _pid(ki=math.nan), r'ki must be a finite'),
    (lambda: _pid(kd=-0.1), r'kd must be >= 0'),
    (lambda: _pid(period=0.0), r'period must be a finite number > 0'),
    (lambda: _pid(u_min=1.0, u_max=1.0), r'u_min must be < u_max, got u_min = 1.0, u_max = 1.0'),
    (lambda: _pid(derivative_filter_tau=-0.01), r'derivative_filter_tau must be >= 0'),
    (lambda: _pid().update(math.nan, 0.0), r'reference must be a finite'),
    (lambda: _pid().update(0.0, None), r'measured must be a real number'),
    # axes
    (lambda: _axis(identifier=None), r'identifier must be a CharacteristicModelIdentifier'),
    (lambda: _axis(period=-T), r'period must be a finite number > 0'),
    (lambda: _axis(u_min=2.0), r'u_min must be < u_max'),
    (lambda: _axis(q=0.0), r'q must be a finite number > 0'),
    (lambda: _axis(q=40.0), r'q\*period must be in \(0, 1\), got 1.0'),
    (lambda: _axis(epsilon=0.0), r'epsilon must be a finite number > 0'),
    (lambda: _axis(boundary_layer=-1.0), r'boundary_layer must be a finite number > 0'),
    (lambda: _axis(law='exact'),
     r"law must be one of \['paper', 'practical', 'practical-bias'\], got 'exact'"),
    (lambda: _axis(reference_prediction='cubic'), r'reference_prediction must be one of'),
    (lambda: _axis(compensation='yes'), r'compensation must be a bool'),
    (lambda: _axis(adapt=None), r'adapt must be a bool'),
    (lambda: _axis(freeze_when_saturated=1), r'freeze_when_saturated must be a bool'),
    (lambda: _axis().update(math.inf, 0.0), r'reference must be a finite'),
    (lambda: PidAxis(None), r'pid must be a PID'),
    (lambda: default_axis_config('position', 'speed'), r'mode must be one of'),
    (lambda: default_axis_config('torque', 'yaw'), r'axis must be one of'),
    (lambda: default_axis_config('torque', 'speed', kind='lqr'), r'kind must be one of'),
    (lambda: default_axis_config('compensation', 'speed', kind='pid'),
     r"kind 'pid' needs mode 'torque'"),
    (lambda: make_axis_controller('cm', 'speed', {'gain': 1.0}),
     r"unknown cm speed config key\(s\) \['gain'\]"),
    (lambda: make_axis_controller('cm', 'speed', {'forgetting_factor': 2.0}),
     r'forgetting_factor must be in \(0, 1\]'),
    (lambda: make_axis_controller('pid', 'steering', {'kp': 'high'}),
     r'kp must be a real number'),
    # plants
    (lambda: VelocityPlant(T, wheel_radius=0.0), r'wheel_radius must be a finite number > 0'),
    (lambda: VelocityPlant(T, mass=math.nan), r'mass must be a finite'),
    (lambda: VelocityPlant(T).step(math.nan), r'u must be a finite'),
    (lambda: SteeringRackPlant(T, inertia=0.0), r'inertia must be a finite number > 0'),
    (lambda: LinearCharacteristicPlant(1.6, -0.7, 1e-3, noise_std=-1.0),
     r'noise_std must be >= 0'),
    (lambda: SteeringRackPlant(T, initial_angle=1.0), r'initial_angle must be in \[-0.6, 0.6\]'),
]


@pytest.mark.parametrize('build, message', CASES)
def test_bad_value_raises_value_error_naming_the_rule(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_bool_is_not_accepted_as_a_number():
    with pytest.raises(ValueError, match=r'kp must be a real number, got bool True'):
        _pid(kp=True)


def test_axis_state_unchanged_by_rejected_update():
    axis = make_axis_controller('cm', 'steering')
    axis.update(0.1, 0.0)
    axis.update(0.1, 0.01)
    state, estimate = axis.state, axis.identifier.estimate
    for bad in (math.nan, -math.inf, '0.1', None):
        with pytest.raises(ValueError, match='measured must be'):
            axis.update(0.1, bad)
    assert axis.state == state and axis.identifier.estimate == estimate
    reference = make_axis_controller('cm', 'steering')
    reference.update(0.1, 0.0)
    reference.update(0.1, 0.01)
    assert axis.update(0.1, 0.02) == reference.update(0.1, 0.02)
