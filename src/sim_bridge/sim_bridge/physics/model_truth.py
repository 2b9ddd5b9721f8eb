"""The true characteristic model of each inner-loop axis, from what the plant knows.

The inner loop identifies, per axis, x(k+1) = f1 x(k) + f2 x(k-1) + g0 u(k) + g1 u(k-1)
(eq. 12; eq. 13 is g1 = 0). The plant knows the robot's mass, the rack's inertia and
damping and its own drive modules' gains, so it can say what those coefficients are for
the linear model of each axis at this moment: the zero-order-hold sampling, at the
control period T, of

- speed, torque input (actuator ``effort``): r M v' = tau, so f1 = 1, f2 = 0,
  g0 = T / (r M), g1 = 0, with M the effective translational mass (wheels' spin
  included: formation_base.robot);
- steering, torque input: J phi'' + b phi' = tau;
- speed, drive module (actuator ``drive``, the input is the speed setpoint w [m/s]):
  the factory PI loop r M v' = kp (w - v) + ki integral(w - v);
- steering, drive module (the input is the angle setpoint [rad]): the PD servo
  J phi'' + (b + kd) phi' + kp phi = kp w.

The drive modules run every physics sub-step (T / substeps) with their output held over
it, as in drive_modules.py; their models here are those sampled loops, held over the
period. What the models leave out (rolling resistance, slopes, tyre forces, saturation)
is what the identifier's bias and adaptation are for; the truth here is the part eq. 12
can represent. Pure numpy (no scipy: importing scipy.linalg took 0.6 s of the plant's
start-up, for one 3 x 3 matrix exponential).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Dict

import numpy as np

from formation_base.robot import RobotParams


@dataclass(frozen=True)
class AxisModel:
    """Coefficients of eq. 12 for one axis (units as the inner loop's cm_state)."""

    f1: float
    f2: float
    g0: float
    g1: float

    def as_dict(self) -> Dict[str, float]:
        return {'f1': self.f1, 'f2': self.f2, 'g0': self.g0, 'g1': self.g1}


def matrix_exponential(m: np.ndarray) -> np.ndarray:
    """exp(M) of a small square matrix: scaling and squaring of its Taylor series.

    M is halved s times until its norm is at most 1/2, the series is summed until a
    term no longer changes the sum, and the result squared s times. For the sampled
    axis models (T |A| well below 1, so s = 0) it agrees with scipy.linalg.expm to
    about 1e-15 (test_sb_model_truth)."""
    m = np.asarray(m, dtype=float)
    norm = float(np.abs(m).sum(axis=1).max()) if m.size else 0.0
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = m / 2.0 ** squarings
    result = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 40):
        term = term @ scaled / k
        updated = result + term
        if np.array_equal(updated, result):
            break
        result = updated
    for _ in range(squarings):
        result = result @ result
    return result


def zero_order_hold(a: np.ndarray, b: np.ndarray, period_s: float):
    """(A_d, B_d) of x' = A x + B u sampled with the input held over ``period_s``:
    the exponential of the block matrix [[A, B], [0, 0]] T."""
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n] = a
    block[:n, n] = b
    sampled = matrix_exponential(block * period_s)
    return sampled[:n, :n], sampled[:n, n]


def characteristic_model_of_sampled(ad, bd, c) -> AxisModel:
    """eq. 12's coefficients of a sampled second-order SISO system x+ = A_d x + B_d u,
    y = C x. Its transfer function is C (zI - A_d)^-1 B_d = (g0 z + g1) / (z^2 - f1 z - f2),
    and for a 2 x 2 matrix adj(zI - A_d) = z I + A_d - tr(A_d) I, so f1 = tr A_d,
    f2 = -det A_d, g0 = C B_d and g1 = C (A_d - tr(A_d) I) B_d."""
    ad, bd, c = (np.asarray(m, dtype=float) for m in (ad, bd, c))
    trace = float(np.trace(ad))
    return AxisModel(f1=trace, f2=-float(np.linalg.det(ad)), g0=float(c @ bd),
                     g1=float(c @ (ad - trace * np.eye(2)) @ bd))


def characteristic_model_of(a, b, c, period_s: float) -> AxisModel:
    """eq. 12's coefficients of x' = A x + B u, y = C x, sampled by ZOH at ``period_s``."""
    ad, bd = zero_order_hold(np.asarray(a, dtype=float), np.asarray(b, dtype=float), period_s)
    return characteristic_model_of_sampled(ad, bd, c)


def held_over_substeps(m, n_vec, substeps: int):
    """A sub-step loop x+ = M x + N w run ``substeps`` times with w held: (M^n, sum M^i N),
    one control period of a drive module that runs every physics sub-step."""
    m, n_vec = np.asarray(m, dtype=float), np.asarray(n_vec, dtype=float)
    a, b = np.eye(m.shape[0]), np.zeros(m.shape[0])
    for _ in range(int(substeps)):
        a, b = m @ a, m @ b + n_vec
    return a, b


def speed_torque_model(effective_mass_kg: float, wheel_radius_m: float,
                       period_s: float) -> AxisModel:
    """Speed axis, drive torque [N m] in, speed [m/s] out: an integrator, eq. 13."""
    return AxisModel(f1=1.0, f2=0.0, g0=period_s / (wheel_radius_m * effective_mass_kg),
                     g1=0.0)


@lru_cache(maxsize=64)      # no load in it: the plant asks for the same one every time
def steering_torque_model(inertia_kg_m2: float, damping_nms_per_rad: float,
                          period_s: float) -> AxisModel:
    """Steering axis, rack torque [N m] in, angle [rad] out: J phi'' + b phi' = tau."""
    j, b = inertia_kg_m2, damping_nms_per_rad
    return characteristic_model_of([[0.0, 1.0], [0.0, -b / j]], [0.0, 1.0 / j], [1.0, 0.0],
                                   period_s)


def speed_drive_module_model(effective_mass_kg: float, wheel_radius_m: float, kp: float,
                             ki: float, period_s: float, substeps: int) -> AxisModel:
    """Speed axis through the factory PI loop: setpoint w [m/s] in, speed [m/s] out.

    The loop runs every sub-step h = T / substeps as drive_modules.SpeedController does:
    z+ = z + (w - v) h, tau = kp (w - v) + ki z+, v+ = v + h tau / (r M). State (v, z)."""
    h = period_s / substeps
    c = h / (wheel_radius_m * effective_mass_kg)
    m = [[1.0 - c * (kp + ki * h), c * ki], [-h, 1.0]]
    return characteristic_model_of_sampled(*held_over_substeps(m, [c * (kp + ki * h), h],
                                                               substeps), [1.0, 0.0])


@lru_cache(maxsize=64)
def steering_drive_module_model(inertia_kg_m2: float, damping_nms_per_rad: float, kp: float,
                                kd: float, period_s: float, substeps: int) -> AxisModel:
    """Steering axis through the factory PD servo: angle setpoint in, angle out.

    Every sub-step the servo sets tau = kp (w - phi) - kd phi' and the rack integrates
    J phi'' + b phi' = tau exactly with tau held (robot_model.SteeringRack)."""
    j, b = inertia_kg_m2, damping_nms_per_rad
    ad, bd = zero_order_hold(np.array([[0.0, 1.0], [0.0, -b / j]]), np.array([0.0, 1.0 / j]),
                             period_s / substeps)
    m = ad - np.outer(bd, [kp, kd])
    return characteristic_model_of_sampled(*held_over_substeps(m, bd * kp, substeps),
                                           [1.0, 0.0])


def axis_models(params: RobotParams, load_kg: float, actuator: str, period_s: float,
                substeps: int = 1, drive_gains=None) -> Dict[str, AxisModel]:
    """{'speed': ..., 'steering': ...} for a robot carrying ``load_kg`` whose input is
    ``actuator`` ('effort': torques; 'drive': its drive modules' setpoints, with
    ``drive_gains`` a sim_bridge.physics.drive_modules.DriveGains, which run every one of
    the ``substeps`` physics sub-steps of a period)."""
    mass = params.effective_translational_mass_kg(load_kg)
    j, b = params.steering_inertia_kg_m2, params.steering_damping_nms_per_rad
    if actuator == 'drive':
        if drive_gains is None:
            raise ValueError('axis_models: actuator drive needs the drive modules\' gains')
        return {'speed': speed_drive_module_model(mass, params.wheel_radius_m,
                                                  drive_gains.speed_kp, drive_gains.speed_ki,
                                                  period_s, substeps),
                'steering': steering_drive_module_model(j, b, drive_gains.steer_kp,
                                                        drive_gains.steer_kd, period_s, substeps)}
    return {'speed': speed_torque_model(mass, params.wheel_radius_m, period_s),
            'steering': steering_torque_model(j, b, period_s)}
