"""Small simulated plants for tests and tuning (not the PyBullet plant).

Each plant advances one control period T per ``step(u)`` with a zero-order hold on u,
integrated in ``substeps`` semi-implicit Euler steps, and returns the new measured x.
Time-varying quantities (mass, disturbance) are callables of time t [s].
"""
import math

import numpy as np

from formation_base import checks

GRAVITY = 9.81  # [m/s^2]


def _constant(value):
    return lambda t: value


def _callable(name, value):
    if callable(value):
        return value
    return _constant(checks.finite_float(name, value))


def linear_mass_schedule(initial_kg, rate_kg_per_s, minimum_kg):
    """Mass [kg] at time t: initial + rate t, never below ``minimum_kg``."""
    return lambda t: max(initial_kg + rate_kg_per_s * t, minimum_kg)


class VelocityPlant:
    """M(t) dv/dt = u / r - c_rr M g tanh(v / v_eps) - M g sin(slope(t)) + F_d(t).

    x = rear-wheel speed v [m/s], u = total drive torque [N m]. ``slope`` [rad] and
    ``disturbance_force`` [N] are constants or callables of t. tanh smooths the sign of
    rolling resistance around v = 0 (v_eps = 0.05 m/s).
    """

    def __init__(self, period, mass=2920.0, wheel_radius=0.4, rolling_resistance=0.015,
                 slope=0.0, disturbance_force=0.0, initial_speed=0.0, substeps=5):
        self.period = checks.positive_float('period', period)
        self.mass = _callable('mass', mass)
        self.wheel_radius = checks.positive_float('wheel_radius', wheel_radius)
        self.rolling_resistance = checks.non_negative_float('rolling_resistance',
                                                          rolling_resistance)
        self.slope = _callable('slope', slope)
        self.disturbance_force = _callable('disturbance_force', disturbance_force)
        self.substeps = int(checks.positive_float('substeps', substeps))
        self.x = checks.finite_float('initial_speed', initial_speed)
        self.t = 0.0

    def acceleration(self, v, u, t):
        """dv/dt [m/s^2] at speed v [m/s], torque u [N m], time t [s]."""
        mass = self.mass(t)
        force = (u / self.wheel_radius
                 - self.rolling_resistance * mass * GRAVITY * math.tanh(v / 0.05)
                 - mass * GRAVITY * math.sin(self.slope(t)) + self.disturbance_force(t))
        return force / mass

    def step(self, u):
        """Apply torque u [N m] for one period; return the new speed [m/s]."""
        u = checks.finite_float('u', u)
        dt = self.period / self.substeps
        for _ in range(self.substeps):
            self.x += dt * self.acceleration(self.x, u, self.t)
            self.t += dt
        return self.x


class SteeringRackPlant:
    """J phi'' + b phi' + k phi = u - tau_d(t), phi limited to +-angle_limit (hard stop).

    x = steering angle phi [rad], u = steering torque [N m]; J [kg m^2], b [N m s/rad],
    k [N m/rad] an optional centring spring, tau_d [N m] a disturbance torque.
    """

    def __init__(self, period, inertia=4.0, damping=40.0, stiffness=0.0,
                 disturbance_torque=0.0, angle_limit=0.6, initial_angle=0.0, substeps=10):
        self.period = checks.positive_float('period', period)
        self.inertia = checks.positive_float('inertia', inertia)
        self.damping = checks.non_negative_float('damping', damping)
        self.stiffness = checks.non_negative_float('stiffness', stiffness)
        self.disturbance_torque = _callable('disturbance_torque', disturbance_torque)
        self.angle_limit = checks.positive_float('angle_limit', angle_limit)
        self.substeps = int(checks.positive_float('substeps', substeps))
        self.x = checks.float_in_range('initial_angle', initial_angle,
                                     -self.angle_limit, self.angle_limit)
        self.rate = 0.0
        self.t = 0.0

    def step(self, u):
        """Apply torque u [N m] for one period; return the new angle [rad]."""
        u = checks.finite_float('u', u)
        dt = self.period / self.substeps
        for _ in range(self.substeps):
            torque = (u - self.damping * self.rate - self.stiffness * self.x
                      - self.disturbance_torque(self.t))
            self.rate += dt * torque / self.inertia
            self.x += dt * self.rate
            if abs(self.x) > self.angle_limit:
                self.x = math.copysign(self.angle_limit, self.x)
                self.rate = 0.0
            self.t += dt
        return self.x


class LinearCharacteristicPlant:
    """A known discrete system of the form of eq. 12, for identification tests.

    ``noise_std`` adds white equation noise (per step, x units) from a seeded generator.
    """

    def __init__(self, f1, f2, g0, g1=0.0, d=0.0, x0=0.0, noise_std=0.0, seed=0):
        self.f1, self.f2, self.g0, self.g1, self.d = (
            checks.finite_float(name, value) for name, value in
            (('f1', f1), ('f2', f2), ('g0', g0), ('g1', g1), ('d', d)))
        self.noise_std = checks.non_negative_float('noise_std', noise_std)
        self._rng = np.random.default_rng(seed)
        self.x = checks.finite_float('x0', x0)
        self.x_prev = self.x
        self.u_prev = 0.0

    def step(self, u):
        """x(k+1) from x(k), x(k-1), u(k), u(k-1)."""
        u = checks.finite_float('u', u)
        x_next = (self.f1 * self.x + self.f2 * self.x_prev + self.g0 * u
                  + self.g1 * self.u_prev + self.d)
        if self.noise_std:
            x_next += self.noise_std * self._rng.standard_normal()
        self.x_prev, self.x, self.u_prev = self.x, x_next, u
        return x_next


class FactoryLoop:
    """A robot's own fixed-gain drive module around a plant (compensation mode, fig. 3).

    ``step(setpoint)`` runs the factory controller (anything with ``update(reference,
    measured) -> u``) on the plant's measurement ``substeps`` times per control period,
    each time applying its output for one plant period (build the plant and the
    controller with period T / substeps; sim_bridge runs its modules every physics step).
    """

    def __init__(self, plant, controller, substeps=1):
        self.plant = plant
        self.controller = controller
        self.substeps = int(checks.positive_float('substeps', substeps))

    @property
    def x(self):
        return self.plant.x

    @property
    def t(self):
        return self.plant.t

    def step(self, setpoint):
        """Returns the plant's measurement after one control period."""
        for _ in range(self.substeps):
            self.plant.step(self.controller.update(setpoint, self.plant.x))
        return self.plant.x


def run_closed_loop(controller, plant, reference, n_steps, period, correction=False):
    """Simulate ``controller`` on ``plant`` for ``n_steps`` periods.

    ``reference`` is a callable of t [s]. With ``correction`` the controller's output is
    added to the reference as the plant's setpoint (compensation mode), and ``controller``
    may be None (no correction). Returns a dict of numpy arrays: t, reference, measured,
    u (controller output), error (measured - reference).
    """
    log = {key: np.empty(n_steps) for key in ('t', 'reference', 'measured', 'u', 'error')}
    for k in range(n_steps):
        t = k * period
        r = reference(t)
        x = plant.x
        u = 0.0 if controller is None else controller.update(r, x)
        plant.step(r + u if correction else u)
        log['t'][k], log['reference'][k], log['measured'][k], log['u'][k] = t, r, x, u
        log['error'][k] = x - r
    return log
