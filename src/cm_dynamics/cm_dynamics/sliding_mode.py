"""Discrete adaptive sliding-mode law on the characteristic model (eqs. 14-20).

Units: e and x in the axis' units ([m/s] or [rad]); T [s]; q [1/s]; epsilon [axis units/s]
(epsilon T is a per-step error change); u in the axis' input units ([N m], or [m/s] /
[rad] as a setpoint correction); g0 in [axis units per input unit] per step.

sgn follows numpy: sgn(0) = 0, so an exact zero error gets no switching term.

Three forms of the equivalent control are provided:

* ``equivalent_control`` is eq. 17 literally. It presumes the error system eq. 14, which
  holds only if x_r obeys the plant's homogeneous dynamics (x_r constant and f1 + f2 = 1
  for a velocity loop) and the plant needs no steady input. A real axis needs one
  (rolling resistance, slope, a steering spring), so with eq. 17 the steady input must
  come out of the switching term: epsilon must exceed the steady disturbance acceleration
  and the input chatters by about +-epsilon T / g0.
* ``incremental_equivalent_control`` (deviation from the paper; the 'practical' law)
  inverts the identified model written in increments for the next reference x_r(k+1),
  so that with eq. 18 the closed loop is eq. 20 for a moving reference and any slowly
  varying load: the steady input is carried by u(k-1), not by epsilon.
* ``bias_equivalent_control`` (deviation; the 'practical-bias' law) inverts eq. 12/13
  in levels with an identified bias d. It equals eq. 17 when x_r is constant, d = 0,
  g1 = 0 and f1 + f2 = 1, but d is ill-conditioned when the model is near an integrator
  with a DC gain that is not exactly right (measured: a drive loop in compensation mode
  with d on its bound and the correction saturated for seconds), and with 1 mm/s of
  speed-measurement noise it lost the speed loop (0.45 m/s rms). Kept for comparison
  only.
"""
import math

from formation_base import checks


def sgn(value):
    """Sign function of eq. 18 with sgn(0) = 0 (as numpy's sign, NaN stays NaN; plain
    comparisons: this runs every period)."""
    if value > 0.0:
        return 1.0
    if value < 0.0:
        return -1.0
    return 0.0 if value == 0.0 else math.nan


def saturation(value):
    """sat(v) = v clipped to [-1, 1], the boundary-layer replacement for sgn."""
    return float(checks.clamp(value, -1.0, 1.0))


def switching_function(e, boundary_layer=None):
    """sgn(e), or sat(e / Phi) when a boundary layer Phi [axis units] is given."""
    if boundary_layer is None:
        return sgn(e)
    return saturation(e / checks.positive_float('boundary_layer', boundary_layer))


def _g0(g0):
    g0 = checks.finite_float('g0', g0)
    if g0 == 0.0:
        raise ValueError('g0 must be non-zero (the law divides by it), got 0.0')
    return g0


def equivalent_control(e, e_prev, f1, f2, g0):
    """Eq. 17: u_eq(k) = -[f1 e(k) + f2 e(k-1)] / g0 (the paper's form)."""
    return -(f1 * e + f2 * e_prev) / _g0(g0)


def bias_equivalent_control(x, x_prev, u_prev, x_r_next, estimate):
    """Model inversion replacing eq. 17: the input that brings eq. 12 (+ bias d) to x_r(k+1).

    u_eq(k) = [x_r(k+1) - f1 x(k) - f2 x(k-1) - g1 u(k-1) - d] / g0.
    Deviation from the paper, see the module docstring.
    """
    return (x_r_next - estimate.f1 * x - estimate.f2 * x_prev - estimate.g1 * u_prev
            - estimate.d) / _g0(estimate.g0)


def incremental_equivalent_control(x, x_prev, x_prev2, u_prev, u_prev2, x_r_next, estimate):
    """Model inversion of eq. 12 in increments (deviation from the paper).

    From dx(k+1) = f1 dx(k) + f2 dx(k-1) + g0 du(k) + g1 du(k-1), solved for x(k+1) =
    x_r(k+1): u_eq(k) = u(k-1) + [x_r(k+1) - x(k) - f1 dx(k) - f2 dx(k-1) - g1 du(k-1)] / g0.
    A constant load cancels in the increments, so no bias estimate is needed, and the
    form integrates by itself (use the applied u(k-1): no wind-up under saturation).
    """
    dx, dx_prev, du_prev = x - x_prev, x_prev - x_prev2, u_prev - u_prev2
    return u_prev + (x_r_next - x - estimate.f1 * dx - estimate.f2 * dx_prev
                     - estimate.g1 * du_prev) / _g0(estimate.g0)


def reaching_law(e, q, epsilon, T, boundary_layer=None):
    """Eq. 20 without Delta: the next error (1 - qT) e(k) - epsilon T sgn(e(k))."""
    return (1.0 - q * T) * e - epsilon * T * switching_function(e, boundary_layer)


def switching_control(e, q, epsilon, T, g0, boundary_layer=None):
    """Eq. 18: u_s(k) = [(1 - qT) e(k) - epsilon T sgn(e(k))] / g0 (sat(e/Phi) if a layer)."""
    return reaching_law(e, q, epsilon, T, boundary_layer) / _g0(g0)


def sliding_mode_control(e, e_prev, f1, f2, g0, q, epsilon, T, boundary_layer=None):
    """Eq. 16: u(k) = u_eq(k) + u_s(k), the paper's form (eqs. 17 and 18)."""
    return (equivalent_control(e, e_prev, f1, f2, g0)
            + switching_control(e, q, epsilon, T, g0, boundary_layer))


def minimum_boundary_layer(T, q, epsilon):
    """Smallest Phi that removes the switching: epsilon T / (1 - qT) (qT in (0, 1))."""
    T = checks.positive_float('T', T)
    q = checks.positive_float('q', q)
    epsilon = checks.positive_float('epsilon', epsilon)
    checks.float_in_range('q*T', q * T, 0.0, 1.0, low_open=True, high_open=True)
    return epsilon * T / (1.0 - q * T)


def check_sliding_conditions(T, q, epsilon, e0, disturbance_bound):
    """Eq. 19: raise ValueError naming the first condition that fails, with the numbers.

    Checks q > 0, epsilon > f_m / T and T < 2|e0| / (2 epsilon + q|e0|) (eq. 19), with
    f_m = ``disturbance_bound`` (|Delta(k)| <= f_m per step, axis units), and qT in (0, 1),
    which the reaching law (eqs. 18, 20) needs so that 1 - qT > 0.
    """
    T = checks.positive_float('T', T)
    q = checks.finite_float('q', q)
    epsilon = checks.positive_float('epsilon', epsilon)
    e0 = abs(checks.finite_float('e0', e0))
    f_m = checks.non_negative_float('disturbance_bound', disturbance_bound)
    if not q > 0.0:
        raise ValueError(f'eq. 19 requires q > 0, got q = {q:.6g}')
    if not 0.0 < q * T < 1.0:
        raise ValueError(f'the reaching law (eqs. 18, 20) requires q*T in (0, 1), got q*T = {q * T:.6g} '
                         f'(q = {q:.6g}, T = {T:.6g})')
    if not epsilon > f_m / T:
        raise ValueError(f'eq. 19 requires epsilon > f_m / T, got epsilon = {epsilon:.6g} '
                         f'<= {f_m / T:.6g} (f_m = {f_m:.6g}, T = {T:.6g})')
    limit = 2.0 * e0 / (2.0 * epsilon + q * e0)
    if not T < limit:
        raise ValueError(f'eq. 19 requires T < 2|e0| / (2 epsilon + q|e0|), got T = {T:.6g} '
                         f'>= {limit:.6g} (e0 = {e0:.6g}, epsilon = {epsilon:.6g}, q = {q:.6g})')


def quasi_sliding_band(T, q, epsilon, disturbance_bound=0.0, boundary_layer=None):
    """Bound on |e| that eq. 20 keeps once reached, given |Delta| <= f_m and eq. 19.

    With sgn: epsilon T + f_m (from e ~ 0+ the next error is -epsilon T + Delta; the
    band is invariant because epsilon T > f_m). Without disturbance the error ends in a
    two-step oscillation of +-epsilon T / (2 - qT), inside this band; eq. 19's e0 satisfies
    |e0| > 2 epsilon T / (2 - qT). With a layer Phi >= epsilon T / (1 - qT) the law is linear
    inside it, e(k+1) = a e(k) + Delta with a = 1 - qT - epsilon T / Phi in [0, 1), and
    the ultimate bound is f_m / (1 - a) (zero without disturbance).
    """
    T = checks.positive_float('T', T)
    q = checks.positive_float('q', q)
    epsilon = checks.positive_float('epsilon', epsilon)
    f_m = checks.non_negative_float('disturbance_bound', disturbance_bound)
    check_sliding_conditions(T, q, epsilon, 2.0 * (epsilon * T + f_m) / (2.0 - q * T) * 1.01,
                             f_m)
    if boundary_layer is None:
        return epsilon * T + f_m
    phi_min = minimum_boundary_layer(T, q, epsilon)
    if checks.positive_float('boundary_layer', boundary_layer) < phi_min:
        raise ValueError(f'boundary_layer must be >= epsilon T / (1 - qT) = {phi_min!r} '
                         f'for a linear layer, got {boundary_layer!r}')
    contraction = 1.0 - q * T - epsilon * T / boundary_layer
    return f_m / (1.0 - contraction)
