"""The plant's truth of eq. 12 per axis predicts its own sampled loops exactly."""
import numpy as np
import pytest

from formation_base.robot import RobotParams
from sim_bridge.physics.drive_modules import SpeedController, SteeringServo, tuned_gains
from sim_bridge.physics.model_truth import axis_models
from sim_bridge.physics.robot_model import SteeringRack

T, SUBSTEPS = 0.025, 6
PARAMS = RobotParams()


def _gains():
    mass = PARAMS.effective_translational_mass_kg(PARAMS.nominal_load_kg)
    return tuned_gains(mass, PARAMS.wheel_radius_m, PARAMS.steering_inertia_kg_m2,
                       PARAMS.steering_damping_nms_per_rad)


def _one_step_prediction_error(model, y, u):
    """max |y(k+1) - [f1 y(k) + f2 y(k-1) + g0 u(k) + g1 u(k-1)]| over the run."""
    pred = model.f1 * y[1:-1] + model.f2 * y[:-2] + model.g0 * u[1:-1] + model.g1 * u[:-2]
    return float(np.max(np.abs(y[2:] - pred)))


def _setpoints(n, scale, seed=3):
    return scale * np.random.default_rng(seed).uniform(-1.0, 1.0, n)


@pytest.mark.parametrize('load_kg', [0.0, 2000.0, 5000.0])
def test_the_speed_drive_module_truth_predicts_the_pi_loop(load_kg):
    mass = PARAMS.effective_translational_mass_kg(load_kg)
    gains = _gains()
    model = axis_models(PARAMS, load_kg, 'drive', T, SUBSTEPS, gains)['speed']
    pi = SpeedController(gains.speed_kp, gains.speed_ki, max_torque_nm=1e12)  # no saturation
    w = _setpoints(400, 2.0)
    v, h, speeds = 0.0, T / SUBSTEPS, []
    for wk in w:
        speeds.append(v)
        for _ in range(SUBSTEPS):
            tau = pi.update(wk, v, h)
            v += h * tau / (PARAMS.wheel_radius_m * mass)
    assert _one_step_prediction_error(model, np.array(speeds), w) < 1e-9


def test_the_steering_drive_module_truth_predicts_the_servo_and_rack():
    gains = _gains()
    model = axis_models(PARAMS, 2000.0, 'drive', T, SUBSTEPS, gains)['steering']
    servo = SteeringServo(gains.steer_kp, gains.steer_kd, max_torque_nm=1e12,
                          max_angle_rad=10.0)
    rack = SteeringRack(PARAMS.steering_inertia_kg_m2, PARAMS.steering_damping_nms_per_rad,
                        max_angle_rad=10.0)
    w = _setpoints(400, 0.3)
    angles = []
    for wk in w:
        angles.append(rack.angle_rad)
        for _ in range(SUBSTEPS):
            rack.advance(servo.update(wk, rack.angle_rad, rack.rate_rad_s), T / SUBSTEPS)
    assert _one_step_prediction_error(model, np.array(angles), w) < 1e-9


def test_the_torque_truths_predict_an_integrator_and_the_rack():
    models = axis_models(PARAMS, 1000.0, 'effort', T)
    mass = PARAMS.effective_translational_mass_kg(1000.0)
    tau = _setpoints(300, 2000.0)
    v = np.concatenate([[0.0], np.cumsum(tau * T / (PARAMS.wheel_radius_m * mass))])[:-1]
    assert _one_step_prediction_error(models['speed'], v, tau) < 1e-12
    rack = SteeringRack(PARAMS.steering_inertia_kg_m2, PARAMS.steering_damping_nms_per_rad,
                        max_angle_rad=10.0)
    tau = _setpoints(300, 50.0)
    angles = []
    for tk in tau:
        angles.append(rack.angle_rad)
        rack.advance(tk, T)
    assert _one_step_prediction_error(models['steering'], np.array(angles), tau) < 1e-12


def test_a_heavier_robot_has_a_smaller_speed_g0_in_both_modes():
    light, heavy = (axis_models(PARAMS, load, 'effort', T)['speed'].g0 for load in (0.0, 3000.0))
    assert heavy < light
    assert light / heavy == pytest.approx(PARAMS.effective_translational_mass_kg(3000.0)
                                          / PARAMS.effective_translational_mass_kg(0.0))
    gains = _gains()
    light, heavy = (axis_models(PARAMS, load, 'drive', T, SUBSTEPS, gains)['speed'].g0
                    for load in (0.0, 3000.0))
    assert heavy < light


def test_the_drive_models_need_the_gains():
    with pytest.raises(ValueError, match='gains'):
        axis_models(PARAMS, 0.0, 'drive', T, SUBSTEPS)


@pytest.mark.parametrize('seed', range(6))
@pytest.mark.parametrize('scale', [0.01, 0.3, 3.0, 40.0])
def test_matrix_exponential_agrees_with_scipy(seed, scale):
    """The numpy exponential replaces scipy.linalg.expm (0.6 s of the plant's import)."""
    from scipy.linalg import expm
    from sim_bridge.physics.model_truth import matrix_exponential
    m = scale * np.random.default_rng(seed).normal(size=(3, 3))
    expected = expm(m)
    assert np.allclose(matrix_exponential(m), expected, rtol=1e-11,
                       atol=1e-14 * np.abs(expected).max())
    assert np.array_equal(matrix_exponential(np.zeros((3, 3))), np.eye(3))
