"""The sliding-mode law (eqs. 16-20), its conditions (eq. 19) and closed-loop behaviour."""

import math

import numpy as np
import pytest

from cm_dynamics import sliding_mode as sm
from cm_dynamics.axis_controller import make_axis_controller
from cm_dynamics.identification import CharacteristicModelEstimate
from support.plants import VelocityPlant, linear_mass_schedule

T = 0.025

def test_equivalent_and_switching_control_are_eqs_17_18():
    assert sm.equivalent_control(0.2, 0.1, 1.6, -0.7, 0.5) == pytest.approx(
        -(1.6 * 0.2 - 0.7 * 0.1) / 0.5)
    assert sm.switching_control(0.2, 4.0, 0.5, T, 0.5) == pytest.approx(
        ((1 - 4.0 * T) * 0.2 - 0.5 * T) / 0.5)
    assert sm.switching_control(-0.2, 4.0, 0.5, T, 0.5) == pytest.approx(
        ((1 - 4.0 * T) * -0.2 + 0.5 * T) / 0.5)
    assert sm.sliding_mode_control(0.2, 0.1, 1.6, -0.7, 0.5, 4.0, 0.5, T) == pytest.approx(
        sm.equivalent_control(0.2, 0.1, 1.6, -0.7, 0.5)
        + sm.switching_control(0.2, 4.0, 0.5, T, 0.5))

def test_sgn_of_zero_is_zero_and_layer_is_linear_inside():
    assert sm.sgn(0.0) == 0.0
    assert sm.switching_function(-3.0) == -1.0
    assert sm.switching_function(0.001, boundary_layer=0.004) == pytest.approx(0.25)
    assert sm.switching_function(0.01, boundary_layer=0.004) == 1.0

def test_law_on_exact_model_gives_eq20_closed_loop():
    """Plugging eq. 16 into eq. 14 must give e(k+1) = (1 - qT) e - eps T sgn e exactly."""
    f1, f2, g0, q, eps = 1.7, -0.75, 3e-4, 6.0, 0.4
    e, e_prev = 0.3, 0.35
    u = sm.sliding_mode_control(e, e_prev, f1, f2, g0, q, eps, T)
    assert f1 * e + f2 * e_prev + g0 * u == pytest.approx(sm.reaching_law(e, q, eps, T))

def test_bias_equivalent_control_reaches_next_reference_and_matches_paper_when_static():
    est = CharacteristicModelEstimate(f1=1.2, f2=-0.2, g0=2e-5, g1=1e-5, d=-0.003)
    u = sm.bias_equivalent_control(3.0, 2.9, 100.0, 3.1, est)
    assert est.predict(3.0, 2.9, u, 100.0) == pytest.approx(3.1)
    static = CharacteristicModelEstimate(f1=1.2, f2=-0.2, g0=2e-5)
    x_r = 3.0
    assert sm.bias_equivalent_control(3.2, 3.1, 0.0, x_r, static) == pytest.approx(
        sm.equivalent_control(0.2, 0.1, 1.2, -0.2, 2e-5))

@pytest.mark.parametrize('kwargs, message', [
    (dict(q=-1.0), 'requires q > 0'),
    (dict(q=40.0), r'q\*T in \(0, 1\), got q\*T = 1 '),
    (dict(disturbance_bound=0.02), r'epsilon > f_m / T, got epsilon = 0.5 <= 0.8'),
    (dict(e0=0.001), r'T < 2\|e0\| / \(2 epsilon \+ q\|e0\|\), got T = 0.025 >= 0.00199203'),
])
def test_check_sliding_conditions_names_the_failing_condition(kwargs, message):
    args = dict(T=T, q=4.0, epsilon=0.5, e0=0.05, disturbance_bound=0.005)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        sm.check_sliding_conditions(**args)

def test_check_sliding_conditions_rejects_zero_q():
    with pytest.raises(ValueError, match='requires q > 0, got q = 0'):
        sm.check_sliding_conditions(T, 0.0, 0.5, 0.05, 0.0)

def test_check_sliding_conditions_accepts_a_valid_design():
    sm.check_sliding_conditions(T, 4.0, 0.5, 0.05, 0.005)

def test_band_without_disturbance_contains_the_two_step_oscillation():
    q, eps = 4.0, 0.5
    e = 0.3
    history = []
    for _ in range(400):
        e = sm.reaching_law(e, q, eps, T)
        history.append(e)
    amplitude = eps * T / (2 - q * T)
    np.testing.assert_allclose(np.abs(history[-20:]), amplitude, rtol=1e-9)
    assert amplitude < sm.quasi_sliding_band(T, q, eps, 0.0)
    with_layer = sm.quasi_sliding_band(T, q, eps, 0.0, boundary_layer=sm.minimum_boundary_layer(
        T, q, eps))
    assert with_layer == 0.0

def test_band_bounds_eq20_with_worst_case_disturbance():
    q, eps, f_m = 4.0, 0.5, 0.01
    band = sm.quasi_sliding_band(T, q, eps, f_m)
    rng = np.random.default_rng(0)
    e, worst = 1.0, 0.0
    for k in range(3000):
        e = sm.reaching_law(e, q, eps, T) + f_m * rng.choice([-1.0, 1.0])
        if k > 200:
            worst = max(worst, abs(e))
    assert worst <= band
    assert worst > 0.7 * band  # the bound is not loose by orders of magnitude

def _speed_run(law, boundary_layer, steps=int(60 / T)):
    """Constant reference 3 m/s from 0, mass 2920 -> 2620 kg, rolling resistance."""
    config = dict(law=law, boundary_layer=boundary_layer)
    if law == 'paper':
        config['epsilon'] = 1.0
    axis = make_axis_controller('cm', 'speed', config)
    plant = VelocityPlant(T, mass=linear_mass_schedule(2920.0, -5.0, 2320.0))
    e, u_s, delta = [], [], []
    for _ in range(steps):
        axis.update(3.0, plant.x)
        plant.step(axis.state.u)
        e.append(axis.state.e)
        u_s.append(axis.state.u_s)
    e = np.array(e)
    # Delta(k) of eq. 20, measured: what the plant did beyond the nominal reaching law.
    nominal = np.array([sm.reaching_law(value, axis.q, axis.epsilon, T, boundary_layer)
                        for value in e[:-1]])
    delta = e[1:] - nominal
    return axis, e, np.array(u_s), delta

@pytest.mark.parametrize('law', ['practical', 'practical-bias', 'paper'])
def test_speed_loop_stays_inside_eq19_band_after_settling(law):
    axis, e, _, delta = _speed_run(law, None)
    settle = int(5 / T)
    assert abs(e[0]) == pytest.approx(3.0)
    f_m = np.abs(delta[settle:]).max()
    sm.check_sliding_conditions(T, axis.q, axis.epsilon, 2 * (axis.epsilon * T + f_m), f_m)
    band = sm.quasi_sliding_band(T, axis.q, axis.epsilon, f_m)
    assert np.abs(e[settle:]).max() <= band
    # the band itself is small: ~1 mm/s for the practical laws, ~3 cm/s for eq. 17
    assert band < (0.03 if law == 'paper' else 0.005)

def test_boundary_layer_removes_sign_switching():
    _, e_sgn, u_s_sgn, _ = _speed_run('practical', None)
    layer = 2 * sm.minimum_boundary_layer(T, 4.0, 0.05)
    _, e_layer, u_s_layer, _ = _speed_run('practical', layer)
    steady = slice(int(10 / T), None)

    def sign_changes(values):
        signs = np.sign(values[steady])
        return int(np.count_nonzero(signs[1:] * signs[:-1] < 0))

    n_steady = len(e_sgn[steady])
    assert sign_changes(e_sgn) > 0.8 * n_steady  # two-step oscillation: nearly every step
    assert sign_changes(u_s_sgn) > 0.8 * n_steady
    assert sign_changes(e_layer) <= 2
    assert np.abs(e_layer[steady]).max() < layer


def test_incremental_equivalent_control_reaches_next_reference_on_the_incremental_model():
    est = CharacteristicModelEstimate(f1=1.7, f2=-0.75, g0=3e-4, g1=1e-4)
    x, x_prev, x_prev2, u_prev, u_prev2 = 0.31, 0.30, 0.28, 50.0, 40.0
    u = sm.incremental_equivalent_control(x, x_prev, x_prev2, u_prev, u_prev2, 0.35, est)
    x_next = x + est.f1 * (x - x_prev) + est.f2 * (x_prev - x_prev2) + est.g0 * (
        u - u_prev) + est.g1 * (u_prev - u_prev2)
    assert x_next == pytest.approx(0.35)
    # a constant load (any d) does not change the increments, hence not the answer
    loaded = CharacteristicModelEstimate(f1=1.7, f2=-0.75, g0=3e-4, g1=1e-4, d=0.02)
    assert sm.incremental_equivalent_control(
        x, x_prev, x_prev2, u_prev, u_prev2, 0.35, loaded) == pytest.approx(u)


def test_sgn_and_saturation_are_numpys_to_the_bit():
    """sgn and sat replace np.sign and np.clip (speed): the same values, zeros' signs too."""
    import numpy as np
    from cm_dynamics.sliding_mode import saturation, sgn
    for v in (-2.5, -1.0, -1e-300, -0.0, 0.0, 1e-300, 0.3, 1.0, 7.0, math.inf, -math.inf):
        assert repr(sgn(v)) == repr(float(np.sign(v))), v
        assert repr(saturation(v)) == repr(float(np.clip(v, -1.0, 1.0))), v
    assert math.isnan(sgn(math.nan))
