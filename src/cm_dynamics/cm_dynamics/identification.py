"""Recursive least squares for the characteristic model (eqs. 12 and 13).

The model, with slowly time-varying coefficients,

    x(k+1) = f1 x(k) + f2 x(k-1) + g0 u(k) [+ g1 u(k-1)] [+ d]        (eq. 13 / eq. 12)

is identified on line. ``d`` is an optional bias per step (not in the paper): it absorbs
the steady input a real axis needs (rolling resistance, slope, a steering spring), which
eq. 13 cannot represent; see ``sliding_mode.bias_equivalent_control``. With a bias,
f1, f2, g0 (g1) are identified from increments, dx(k+1) = f1 dx(k) + f2 dx(k-1) +
g0 du(k) [+ g1 du(k-1)], where a slowly varying d cancels; d itself is then the residual
of the model, low-pass filtered (gain ``bias_gain`` per step). Increments are much
smaller than levels, so they are multiplied by ``increment_scale`` (e.g. 1 / T, giving
rates) before the RLS step; with the trace bound this sets the adaptation speed.
Identifying d inside the same RLS instead fails in closed loop: the controller makes
u ~ -d / g0, so a varying disturbance is attributed to g0 (g0 ended on its bound at 0.58
of the truth under a slope in a measured run). The price of increments: the f1/f2 split
is excited about ten times less (differencing is a high-pass), so identification of f1,
f2 is slower than in levels.

Conditioning: a heavy vehicle has g0 ~ T/(r M) ~ 1e-5 per N m, so the regressor uses
``u / input_scale`` (choose input_scale near the typical |u|, e.g. the actuator limit) and
the public estimate is always reported in the caller's physical units.

Excitation: a steady operating point carries no new information, yet forgetting keeps
inflating the covariance in the unexcited directions (wind-up). Three guards handle this:
a dead zone (no update when the prediction error is below ``dead_zone``, so a correct
model at rest leaves P alone), a trace bound (P is scaled down when trace(P) exceeds
``covariance_trace_max``) and a reset (P back to its initial value when trace(P) falls
below ``covariance_trace_min``, so a long exciting run cannot make the estimator deaf to
a later drift). The estimate is projected into the configured bounds after every update,
which keeps g0 away from zero with its sign fixed.

Measurement noise (``prefilter_alpha`` < 1): in closed loop the input reacts to the noise
that is also in the next output increment, and increments of white noise are mostly
high-frequency, so a plain regression drifts (g0 to its upper bound, measured). The
regression then runs on x and u both passed through the same low-pass filter (two
first-order stages, x_f += alpha (x - x_f)): a linear model holds for filtered signals
with the same coefficients (the filter commutes with the shift), while the noise above
the cutoff, where the loop's excitation is not, is gone. alpha = 1 - exp(-2 pi f_c T) for
a cutoff f_c [Hz] per stage; 1 turns the filter off (the paper's plain RLS).
"""
import math
from dataclasses import dataclass, replace

import numpy as np

from formation_base import checks

PRACTICE_F1_BOUNDS = (1.4331, 2.0)
PRACTICE_F2_BOUNDS = (-1.0, -0.4331)
_COEFFICIENTS = ('f1', 'f2', 'g0', 'g1', 'd')   # CharacteristicModelEstimate's fields
_ESTIMATE_LABELS = tuple(f'estimate.{name}' for name in _COEFFICIENTS)


@dataclass(frozen=True)
class CharacteristicModelEstimate:
    """Coefficients of eq. 12 (g1 = 0 gives eq. 13); ``d`` is the optional bias per step."""

    f1: float
    f2: float
    g0: float
    g1: float = 0.0
    d: float = 0.0

    def __post_init__(self):
        # The fields, named once (dataclasses.fields is slow, and this runs every period).
        for name, label in zip(_COEFFICIENTS, _ESTIMATE_LABELS):
            object.__setattr__(self, name, checks.finite_float(label, getattr(self, name)))

    def _model_terms(self, x, x_prev, u, u_prev):
        """f1 x(k) + f2 x(k-1) + g0 u(k) + g1 u(k-1): eq. 12 without the bias."""
        return self.f1 * x + self.f2 * x_prev + self.g0 * u + self.g1 * u_prev

    def predict(self, x, x_prev, u, u_prev=0.0):
        """One-step prediction x(k+1) of eq. 12 (plus bias)."""
        return self._model_terms(x, x_prev, u, u_prev) + self.d

    def predict_without_bias(self, x, x_prev, u, u_prev=0.0):
        """The prediction of eq. 12 with d = 0 (the same operations as ``predict``)."""
        return self._model_terms(x, x_prev, u, u_prev) + 0.0


@dataclass(frozen=True)
class CharacteristicModelBounds:
    """Box bounds for projection; g0's interval must exclude zero (its sign is fixed).

    Defaults for f1, f2 are the characteristic-model practice ranges, valid for a
    second-order plant sampled with T <= tau_min / 3; a first-order axis (a velocity
    loop, f1 + f2 = 1 with f2 ~ 0) needs wider ones.
    """

    g0: tuple
    f1: tuple = PRACTICE_F1_BOUNDS
    f2: tuple = PRACTICE_F2_BOUNDS
    g1: tuple = (-1.0, 1.0)
    d: tuple = (-1.0, 1.0)
    g1_over_g0_max: float = 0.98

    def __post_init__(self):
        for name in _COEFFICIENTS:
            object.__setattr__(self, name, checks.ordered_pair(
                f'bounds.{name}', getattr(self, name)))
        object.__setattr__(self, 'g1_over_g0_max', checks.float_in_range(
            'bounds.g1_over_g0_max', self.g1_over_g0_max, 0.0, 1.0, high_open=True))
        low, high = self.g0
        if low <= 0.0 <= high:
            raise ValueError(f'bounds.g0 must not contain 0 (g0 keeps its sign), '
                             f'got ({low!r}, {high!r})')

    def project(self, estimate):
        """Clip every coefficient into its interval, then |g1| to g1_over_g0_max |g0|.

        The ratio bound keeps the model's zero -g1/g0 inside the unit circle, so that
        inverting eq. 12 for u(k) (which feeds back -g1/g0 u(k-1)) stays stable.
        """
        return self.project_values(estimate.f1, estimate.f2, estimate.g0, estimate.g1,
                                   estimate.d)

    def project_values(self, f1, f2, g0, g1, d):
        """``project`` of the estimate with these coefficients: built once, as every
        period's update needs. A value that is not finite raises the ValueError that
        naming it in an estimate would (none is clipped into the bounds)."""
        isfinite = math.isfinite
        if not (isfinite(f1) and isfinite(f2) and isfinite(g0) and isfinite(g1)
                and isfinite(d)):
            CharacteristicModelEstimate(f1=f1, f2=f2, g0=g0, g1=g1, d=d)   # raises
        clamp = checks.clamp
        g0 = float(clamp(g0, *self.g0))
        g1_max = self.g1_over_g0_max * abs(g0)
        g1 = float(clamp(float(clamp(g1, *self.g1)), -g1_max, g1_max))
        return CharacteristicModelEstimate(
            f1=float(clamp(f1, *self.f1)), f2=float(clamp(f2, *self.f2)), g0=g0, g1=g1,
            d=float(clamp(d, *self.d)))

    def check_contains(self, estimate, name='initial_estimate'):
        """Raise ValueError if ``estimate`` lies outside the bounds."""
        for field_name in _COEFFICIENTS:
            low, high = getattr(self, field_name)
            value = getattr(estimate, field_name)
            if not low <= value <= high:
                raise ValueError(f'{name}.{field_name} must be in bounds.{field_name} '
                                 f'[{low:g}, {high:g}], got {value!r}')
        if abs(estimate.g1) > self.g1_over_g0_max * abs(estimate.g0):
            raise ValueError(f'{name}.g1 must satisfy |g1| <= bounds.g1_over_g0_max * |g0| '
                             f'= {self.g1_over_g0_max * abs(estimate.g0):g}, '
                             f'got {estimate.g1!r}')


class CharacteristicModelIdentifier:
    """RLS with forgetting, covariance guards and projection for eq. 13 (or eq. 12).

    ``update`` must be called once per period in time order (with a bias it differences
    consecutive calls, and it needs ``u_prev`` even for eq. 13).
    """

    def __init__(self, bounds, initial_estimate=None, order=13, forgetting_factor=0.98,
                 input_scale=1.0, with_bias=False, bias_gain=0.3, increment_scale=1.0,
                 initial_covariance=100.0,
                 covariance_trace_max=1.0e4, covariance_trace_min=1.0e-6, dead_zone=0.0,
                 prefilter_alpha=1.0):
        if not isinstance(bounds, CharacteristicModelBounds):
            raise ValueError(f'bounds must be a CharacteristicModelBounds, got {bounds!r}')
        if isinstance(order, bool) or order not in (12, 13):
            raise ValueError(f'order must be 12 or 13 (the equation number), got {order!r}')
        self._forgetting = checks.float_in_range('forgetting_factor', forgetting_factor,
                                               0.0, 1.0, low_open=True)
        self._input_scale = checks.positive_float('input_scale', input_scale)
        self._bias_gain = checks.float_in_range('bias_gain', bias_gain, 0.0, 1.0,
                                              low_open=True)
        self._increment_scale = checks.positive_float('increment_scale', increment_scale)
        self._p0 = checks.positive_float('initial_covariance', initial_covariance)
        self._trace_max = checks.positive_float('covariance_trace_max', covariance_trace_max)
        self._trace_min = checks.non_negative_float('covariance_trace_min', covariance_trace_min)
        if not self._trace_min < self._trace_max:
            raise ValueError(f'covariance_trace_min must be < covariance_trace_max, got '
                             f'{self._trace_min!r} >= {self._trace_max!r}')
        self._dead_zone = checks.non_negative_float('dead_zone', dead_zone)
        self._prefilter_alpha = checks.float_in_range('prefilter_alpha', prefilter_alpha,
                                                      0.0, 1.0, low_open=True)
        if not isinstance(with_bias, bool):
            raise ValueError(f'with_bias must be a bool, got {with_bias!r}')
        self._order = order
        self._with_bias = with_bias
        self._bounds = bounds
        if initial_estimate is None:
            initial_estimate = CharacteristicModelEstimate(
                f1=float(np.mean(bounds.f1)), f2=float(np.mean(bounds.f2)),
                g0=float(np.mean(bounds.g0)), g1=float(np.clip(0.0, *bounds.g1)),
                d=float(np.clip(0.0, *bounds.d)))
        if not isinstance(initial_estimate, CharacteristicModelEstimate):
            raise ValueError(f'initial_estimate must be a CharacteristicModelEstimate, '
                             f'got {initial_estimate!r}')
        if order == 13:
            initial_estimate = replace(initial_estimate, g1=float(np.clip(0.0, *bounds.g1)))
        if not with_bias:
            initial_estimate = replace(initial_estimate, d=float(np.clip(0.0, *bounds.d)))
        bounds.check_contains(initial_estimate)
        p0_trace = self._p0 * self._size()
        if not self._trace_min < p0_trace <= self._trace_max:
            raise ValueError(f'initial_covariance * n_parameters ({p0_trace:g}) must be in '
                             f'(covariance_trace_min, covariance_trace_max] = '
                             f'({self._trace_min:g}, {self._trace_max:g}]')
        self._initial = initial_estimate
        self.reset()

    def _size(self):
        return 3 + (self._order == 12)

    def reset(self):
        """Back to the initial estimate and covariance."""
        self._estimate = self._initial
        self._covariance = self._p0 * np.eye(self._size())
        self._previous = None
        self._filtered = None   # ([x(k+1), x(k), x(k-1)], [u(k), u(k-1)], stage states)
        self.n_updates = 0
        self.n_skipped = 0
        self.n_covariance_resets = 0

    @property
    def estimate(self):
        """The current CharacteristicModelEstimate, in physical units."""
        return self._estimate

    @property
    def covariance(self):
        """Copy of P, in the scaled coordinates (f1, f2, g0*s[, g1*s])."""
        return self._covariance.copy()

    @property
    def order(self):
        return self._order

    @property
    def bounds(self):
        return self._bounds

    def predict(self, x, x_prev, u, u_prev=0.0):
        """One-step prediction with the current estimate."""
        return self._estimate.predict(x, x_prev, u, u_prev)

    def _regressor(self, x, x_prev, u, u_prev):
        row = [x, x_prev, u / self._input_scale]
        if self._order == 12:
            row.append(u_prev / self._input_scale)
        return np.array(row)

    def _theta(self):
        est, s = self._estimate, self._input_scale
        theta = [est.f1, est.f2, est.g0 * s]
        if self._order == 12:
            theta.append(est.g1 * s)
        return np.array(theta)

    def _projected_from_theta(self, theta):
        """The estimate of theta (physical units), projected into the bounds."""
        s = self._input_scale
        g1 = theta[3] / s if self._order == 12 else self._estimate.g1
        return self._bounds.project_values(theta[0], theta[1], theta[2] / s, g1,
                                           self._estimate.d)

    def update(self, x_next, x, x_prev, u, u_prev=0.0):
        """One step with the measured x(k+1) and the regressor of time k.

        ``u`` must be the input actually applied (after saturation). Returns the new
        estimate; on bad input raises ValueError and leaves the state unchanged.
        """
        sample = tuple(checks.finite_float(name, value) for name, value in (
            ('x_next', x_next), ('x', x), ('x_prev', x_prev), ('u', u), ('u_prev', u_prev)))
        if self._prefilter_alpha < 1.0:
            sample = self._prefiltered(sample)
            if sample is None:
                return self._estimate
        if self._with_bias:
            previous, self._previous = self._previous, sample
            if previous is not None:
                self._rls_step(*(self._increment_scale * (now - before)
                                 for now, before in zip(sample, previous)))
            estimate = self._estimate
            residual = sample[0] - estimate.predict_without_bias(*sample[1:])
            d = estimate.d + self._bias_gain * (residual - estimate.d)
            self._estimate = self._bounds.project_values(estimate.f1, estimate.f2,
                                                         estimate.g0, estimate.g1, d)
        else:
            self._rls_step(*sample)
        return self._estimate

    def _prefiltered(self, sample):
        """The sample of filtered x and u, or None while the filtered history is not
        yet long enough. Each call brings the new x(k+1) and u(k) (the rest of the
        sample is the previous calls'); the first call starts the filter at rest on them,
        and only filtered values ever enter the regression (a raw value next to filtered
        ones is a step the RLS would fit)."""
        x_next, _x, _x_prev, u, _u_prev = sample
        if self._filtered is None:
            self._filtered = ([x_next], [u], [x_next, x_next], [u, u])
            return None
        xs, us, x_stages, u_stages = self._filtered
        alpha = self._prefilter_alpha
        for stages, value in ((x_stages, x_next), (u_stages, u)):
            for i in range(len(stages)):
                stages[i] += alpha * (value - stages[i])
                value = stages[i]
        xs.insert(0, x_stages[-1])
        us.insert(0, u_stages[-1])
        del xs[3:], us[2:]
        if len(xs) < 3:
            return None
        return (xs[0], xs[1], xs[2], us[0], us[1])

    def _rls_step(self, y, x, x_prev, u, u_prev):
        """RLS with forgetting on y = phi . theta, then the covariance guards and projection."""
        phi = self._regressor(x, x_prev, u, u_prev)
        theta = self._theta()
        error = y - float(phi @ theta)
        if abs(error) <= self._dead_zone:
            self.n_skipped += 1
            return
        p_phi = self._covariance @ phi
        gain = p_phi / (self._forgetting + float(phi @ p_phi))
        covariance = (self._covariance - np.outer(gain, p_phi)) / self._forgetting
        covariance = 0.5 * (covariance + covariance.T)
        trace = float(np.trace(covariance))
        if trace > self._trace_max:
            covariance *= self._trace_max / trace
        elif trace < self._trace_min:
            covariance = self._p0 * np.eye(self._size())
            self.n_covariance_resets += 1
        self._covariance = covariance
        self._estimate = self._projected_from_theta(theta + gain * error)
        self.n_updates += 1
