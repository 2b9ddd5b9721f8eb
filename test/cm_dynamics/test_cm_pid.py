"""PID baseline: anti-windup, derivative on measurement with a filter."""
import numpy as np
import pytest

from cm_dynamics.pid import PID
from support.plants import VelocityPlant

T = 0.025


class _NoAntiWindupPID(PID):
    """Same PID with the integrator always running (the failure anti-windup prevents)."""

    def update(self, reference, measured):
        error = reference - measured
        self.integral += self.ki * error * self.period
        output = self.kp * error + self.integral
        return min(max(output, self.u_min), self.u_max)


def _blocked_then_released(controller):
    """A 30 s uphill the drive cannot climb (torque saturated), then flat ground."""
    plant = VelocityPlant(T, mass=2920.0, slope=lambda t: 0.35 if t < 30.0 else 0.0,
                          initial_speed=0.0)
    speeds = []
    for _ in range(int(60 / T)):
        plant.step(controller.update(3.0, plant.x))
        speeds.append(plant.x)
    return np.array(speeds)


def test_anti_windup_prevents_overshoot_after_long_saturation():
    gains = dict(kp=4672.0, ki=4672.0, kd=0.0, period=T, u_min=-4000.0, u_max=4000.0)
    with_aw = _blocked_then_released(PID(**gains))
    without = _blocked_then_released(_NoAntiWindupPID(**gains))
    after = slice(int(30 / T), None)
    assert with_aw[after].max() - 3.0 < 0.15          # measured 0.088 m/s (5 %)
    assert without[after].max() - 3.0 > 5.0           # measured 21 m/s: wound up
    assert abs(with_aw[-1] - 3.0) < 1e-3


def test_derivative_is_on_measurement_no_kick_on_reference_step():
    pid = PID(kp=2.0, ki=0.0, kd=5.0, period=T, u_min=-100, u_max=100)
    pid.update(0.0, 0.0)
    assert pid.update(1.0, 0.0) == pytest.approx(2.0)


def test_derivative_filter_smooths_noise_and_keeps_the_slope():
    rng = np.random.default_rng(0)
    time = np.arange(400) * T
    measured = 0.5 * time + 0.001 * rng.standard_normal(time.size)

    def derivative_terms(tau):
        pid = PID(kp=0.0, ki=0.0, kd=1.0, period=T, u_min=-1e6, u_max=1e6,
                  derivative_filter_tau=tau)
        return np.array([pid.update(0.0, value) for value in measured])

    raw, filtered = derivative_terms(0.0), derivative_terms(0.1)
    tail = slice(100, None)
    assert np.std(filtered[tail]) < 0.3 * np.std(raw[tail])
    assert np.mean(filtered[tail]) == pytest.approx(-0.5, abs=0.01)


def test_output_saturated_and_reset_clears_state():
    pid = PID(kp=10.0, ki=1.0, kd=0.0, period=T, u_min=-1.0, u_max=2.0)
    assert pid.update(5.0, 0.0) == 2.0 and pid.saturated
    assert pid.update(-5.0, 0.0) == -1.0
    pid.reset()
    assert pid.integral == 0.0 and not pid.saturated
