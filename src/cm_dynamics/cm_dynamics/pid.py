"""Discrete PID, the fixed-gain baseline of simulation 1 and the 'factory' drive modules.

Derivative on the measurement (no kick on reference steps) through a first-order filter
(backward Euler, time constant ``derivative_filter_tau`` [s]; 0 gives the raw difference).
Anti-windup by conditional integration: the integrator is frozen whenever the output is
saturated and the error would drive it further into saturation.
"""
from formation_base import checks


class PID:
    """u = kp e + ki sum(e T) - kd d(measured)/dt, e = reference - measured, clipped."""

    def __init__(self, kp, ki, kd, period, u_min, u_max, derivative_filter_tau=0.0):
        self.kp = checks.non_negative_float('kp', kp)
        self.ki = checks.non_negative_float('ki', ki)
        self.kd = checks.non_negative_float('kd', kd)
        self.period = checks.positive_float('period', period)
        self.u_min = checks.finite_float('u_min', u_min)
        self.u_max = checks.finite_float('u_max', u_max)
        if not self.u_min < self.u_max:
            raise ValueError(f'u_min must be < u_max, got u_min = {self.u_min!r}, '
                             f'u_max = {self.u_max!r}')
        self.derivative_filter_tau = checks.non_negative_float('derivative_filter_tau',
                                                             derivative_filter_tau)
        self.reset()

    def reset(self):
        """Zero integrator and derivative state."""
        self.integral = 0.0
        self.derivative = 0.0
        self._measured_prev = None
        self.saturated = False
        self.last_error = 0.0
        self.last_output = 0.0

    def update(self, reference, measured):
        """One control period; returns the saturated output."""
        reference = checks.finite_float('reference', reference)
        measured = checks.finite_float('measured', measured)
        error = reference - measured
        if self._measured_prev is None:
            derivative = 0.0
        else:
            rate = -(measured - self._measured_prev) / self.period
            tau, T = self.derivative_filter_tau, self.period
            derivative = (tau * self.derivative + T * rate) / (tau + T)
        candidate = self.integral + self.ki * error * self.period
        unclipped = self.kp * error + candidate + self.kd * derivative
        output = min(max(unclipped, self.u_min), self.u_max)
        pushing_out = (unclipped > self.u_max and error > 0.0) or (
            unclipped < self.u_min and error < 0.0)
        if not pushing_out:
            self.integral = candidate
        self.derivative = derivative
        self._measured_prev = measured
        self.saturated = output != unclipped
        self.last_error = error
        self.last_output = output
        return output
