"""One SISO inner-loop controller per axis (speed or steering), same interface for all kinds.

``CharacteristicModelAxis`` owns an identifier (eq. 13/12) and the sliding-mode law
(eqs. 16-18); ``PidAxis`` wraps the fixed-gain baseline. Both: ``update(reference,
measured) -> u`` once per period, ``state`` (an AxisState) and ``reset()``.

Modes:
* torque (fig. 2): u is the actuator command ([N m]), saturated at [u_min, u_max].
* compensation (fig. 3): u is a correction ([m/s] or [rad]) added to the reference and
  sent as the setpoint of the robot's own drive module; [u_min, u_max] bound the
  correction. The identifier then models the drive loop from its setpoint w = x_r + u to
  the measurement, since that is the plant input; the law solves for w and returns
  u = w - x_r.
"""
import math
from dataclasses import dataclass

from cm_dynamics import defaults, sliding_mode
from formation_base import checks
from formation_base.interfaces import CM_LAWS
from cm_dynamics.defaults import default_axis_config  # noqa: F401  (re-exported)
from cm_dynamics.identification import (CharacteristicModelBounds,
                                        CharacteristicModelEstimate,
                                        CharacteristicModelIdentifier)
from cm_dynamics.pid import PID


REFERENCE_PREDICTIONS = ('hold', 'linear')


@dataclass(frozen=True)
class AxisState:
    """What one axis did in its last period (for /cm_state and plots).

    e = measured - reference (eq. 14); s the sliding variable (s = e for this scalar
    surface); u the saturated output; f1, f2, g0 the current estimate (NaN for PID).
    """

    reference: float
    measured: float
    e: float
    s: float
    u: float
    f1: float
    f2: float
    g0: float
    mode: str
    u_eq: float = 0.0
    u_s: float = 0.0
    g1: float = 0.0
    d: float = 0.0
    saturated: bool = False


def _limits(u_min, u_max):
    u_min = checks.finite_float('u_min', u_min)
    u_max = checks.finite_float('u_max', u_max)
    if not u_min < u_max:
        raise ValueError(f'u_min must be < u_max, got u_min = {u_min!r}, u_max = {u_max!r}')
    return u_min, u_max


class CharacteristicModelAxis:
    """Adaptive sliding-mode controller of one axis on an identified characteristic model.

    ``law='practical'`` (default) inverts the identified model in increments for the next
    reference (steady input implicit), ``'practical-bias'`` inverts it in levels with the
    identified bias d, ``'paper'`` uses eq. 17 literally (see sliding_mode).
    ``freeze_when_saturated`` skips identification on samples whose input was clipped.
    ``reference_prediction`` gives x_r(k+1) for the practical law: 'hold' (x_r(k)) or
    'linear' (2 x_r(k) - x_r(k-1)). ``adapt=False`` freezes the estimate.
    """

    def __init__(self, identifier, period, u_min, u_max, q, epsilon, boundary_layer=None,
                 law='practical', reference_prediction='hold', compensation=False,
                 adapt=True, freeze_when_saturated=False):
        if not isinstance(identifier, CharacteristicModelIdentifier):
            raise ValueError(f'identifier must be a CharacteristicModelIdentifier, '
                             f'got {identifier!r}')
        self.identifier = identifier
        self.period = checks.positive_float('period', period)
        self.u_min, self.u_max = _limits(u_min, u_max)
        self.q = checks.positive_float('q', q)
        checks.float_in_range('q*period', self.q * self.period, 0.0, 1.0,
                            low_open=True, high_open=True)
        self.epsilon = checks.positive_float('epsilon', epsilon)
        if boundary_layer is not None:
            boundary_layer = checks.positive_float('boundary_layer', boundary_layer)
        self.boundary_layer = boundary_layer
        self.law = checks.one_of('law', law, CM_LAWS)
        self.reference_prediction = checks.one_of(
            'reference_prediction', reference_prediction, REFERENCE_PREDICTIONS)
        for name, flag in (('compensation', compensation), ('adapt', adapt),
                           ('freeze_when_saturated', freeze_when_saturated)):
            if not isinstance(flag, bool):
                raise ValueError(f'{name} must be a bool, got {flag!r}')
        self.compensation = compensation
        self.adapt = adapt
        self.freeze_when_saturated = freeze_when_saturated
        self.mode = f"cm-{law}-{'compensation' if compensation else 'torque'}"
        self.reset()

    def reset(self):
        """Forget the history and the identified model."""
        self.identifier.reset()
        self._x = [None, None]          # x(k-1), x(k-2)
        self._w = [0.0, 0.0]            # plant input w(k-1), w(k-2)
        self._saturated = [False, False]  # whether u(k-1), u(k-2) were clipped
        self._r_prev = None
        self._n = 0
        self._state = None

    @property
    def state(self):
        """AxisState of the last update (None before the first)."""
        return self._state

    def update(self, reference, measured):
        """One period: identify with the new measurement, then compute u (saturated)."""
        reference = checks.finite_float('reference', reference)
        measured = checks.finite_float('measured', measured)
        x_prev, x_prev2 = self._x
        w_prev, w_prev2 = self._w
        if self.adapt and self._n >= 2 and not (self.freeze_when_saturated
                                                and any(self._saturated)):
            self.identifier.update(measured, x_prev, x_prev2, w_prev, w_prev2)
        estimate = self.identifier.estimate
        if x_prev is None:
            x_prev = measured
        if x_prev2 is None:
            x_prev2 = x_prev
        r_prev = reference if self._r_prev is None else self._r_prev
        e, e_prev = measured - reference, x_prev - r_prev
        u_s = sliding_mode.switching_control(e, self.q, self.epsilon, self.period,
                                             estimate.g0, self.boundary_layer)
        offset = reference if self.compensation else 0.0
        if self._n == 0:
            # no input applied yet: the drive module's setpoint was the reference itself
            # (compensation), the torque is taken as zero (torque mode)
            w_prev = w_prev2 = offset
        if self.law == 'paper':
            u_eq = sliding_mode.equivalent_control(e, e_prev, estimate.f1, estimate.f2,
                                                   estimate.g0)
            u_raw = u_eq + u_s
        else:
            r_next = reference if self.reference_prediction == 'hold' else (
                2.0 * reference - r_prev)
            if self.law == 'practical':
                u_eq = sliding_mode.incremental_equivalent_control(
                    measured, x_prev, x_prev2, w_prev, w_prev2, r_next, estimate) - offset
            else:
                u_eq = sliding_mode.bias_equivalent_control(
                    measured, x_prev, w_prev, r_next, estimate) - offset
            u_raw = u_eq + u_s
        u = min(max(u_raw, self.u_min), self.u_max)
        self._x = [measured, x_prev]
        self._w = [u + offset, w_prev]
        self._saturated = [u != u_raw, self._saturated[0]]
        self._r_prev = reference
        self._n += 1
        self._state = AxisState(
            reference=reference, measured=measured, e=e, s=e, u=u, f1=estimate.f1,
            f2=estimate.f2, g0=estimate.g0, mode=self.mode, u_eq=u_eq, u_s=u_s,
            g1=estimate.g1, d=estimate.d, saturated=u != u_raw)
        return u


class PidAxis:
    """The fixed-gain PID baseline behind the same interface (torque mode only)."""

    def __init__(self, pid):
        if not isinstance(pid, PID):
            raise ValueError(f'pid must be a PID, got {pid!r}')
        self.pid = pid
        self.mode = 'pid'
        self._state = None

    def reset(self):
        self.pid.reset()
        self._state = None

    @property
    def state(self):
        return self._state

    def update(self, reference, measured):
        """PID on e = reference - measured; output saturated, integrator anti-windup."""
        u = self.pid.update(reference, measured)
        e = measured - reference
        nan = float('nan')
        self._state = AxisState(reference=float(reference), measured=float(measured), e=e,
                                s=e, u=u, f1=nan, f2=nan, g0=nan, mode=self.mode,
                                saturated=self.pid.saturated)
        return u


def identifier_from_config(config):
    """The characteristic-model identifier of a complete flat 'cm' axis config (the keys
    of defaults.default_axis_config)."""
    bounds = CharacteristicModelBounds(
        f1=config['f1_bounds'], f2=config['f2_bounds'], g0=config['g0_bounds'],
        g1=config['g1_bounds'], d=config['d_bounds'],
        g1_over_g0_max=config['g1_over_g0_max'])
    initial = CharacteristicModelEstimate(
        f1=config['f1_init'], f2=config['f2_init'], g0=config['g0_init'],
        g1=config['g1_init'] if config['order'] == 12 else 0.0)
    return CharacteristicModelIdentifier(
        bounds, initial, order=config['order'], forgetting_factor=config['forgetting_factor'],
        input_scale=config['input_scale'], with_bias=config['with_bias'],
        bias_gain=config['bias_gain'], increment_scale=config['increment_scale'],
        initial_covariance=config['initial_covariance'],
        covariance_trace_max=config['covariance_trace_max'],
        covariance_trace_min=config['covariance_trace_min'], dead_zone=config['dead_zone'],
        prefilter_alpha=prefilter_alpha(config['prefilter_cutoff_hz'], config['period']))


def prefilter_alpha(cutoff_hz, period):
    """Smoothing factor per step of a first-order low-pass with cutoff ``cutoff_hz`` [Hz]
    at ``period`` [s]; a cutoff of 0 means no filter (1)."""
    cutoff_hz = checks.non_negative_float('prefilter_cutoff_hz', cutoff_hz)
    period = checks.positive_float('period', period)
    return 1.0 if cutoff_hz == 0.0 else 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * period)


def make_axis_controller(kind, axis, config=None):
    """Build a 'cm' or 'pid' controller for the 'speed' or 'steering' axis.

    ``config`` overrides keys of ``default_axis_config(mode, axis, kind, law, period)``
    (mode, law and period are read from it first; defaults 'torque', 'practical',
    0.025 s). An unknown key raises ValueError naming it.
    """
    config = dict(config or {})
    checks.one_of('kind', kind, defaults.KINDS)
    checks.one_of('axis', axis, defaults.AXES)
    mode = config.get('mode', 'torque')
    law = config.get('law', 'practical')
    period = config.get('period', defaults.DEFAULT_PERIOD)
    merged = defaults.default_axis_config(mode, axis, kind, law, period)
    unknown = sorted(set(config) - set(merged))
    if unknown:
        raise ValueError(f'unknown {kind} {axis} config key(s) {unknown}; '
                         f'known: {sorted(merged)}')
    merged.update(config)
    if kind == 'pid':
        return PidAxis(PID(**{key: merged[key] for key in (
            'kp', 'ki', 'kd', 'period', 'u_min', 'u_max', 'derivative_filter_tau')}))
    return CharacteristicModelAxis(
        identifier_from_config(merged), merged['period'], merged['u_min'], merged['u_max'], merged['q'],
        merged['epsilon'], merged['boundary_layer'], law=merged['law'],
        reference_prediction=merged['reference_prediction'],
        compensation=merged['mode'] == 'compensation', adapt=merged['adapt'],
        freeze_when_saturated=merged['freeze_when_saturated'])
