"""Smooth, rate-limited transitions of a formation's parameters (rho and phi).

A formation switch applied as a step makes the virtual robot jump; differentiating the
offset point (exact virtual robot) then needs bounded first and second derivatives of
rho and phi. A quintic from the current (value, rate, acceleration) to the target at
rest gives continuous value, rate and acceleration, with the peak rate kept at or
below the configured maximum.
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from formation_base.checks import finite_float, positive_float
from formation_base.planar import wrap_angle

# peak rate of the rest-to-rest quintic 10s^3 - 15s^4 + 6s^5 is 15/8 of the mean rate
_REST_TO_REST_PEAK = 15.0 / 8.0
_DURATION_GRID_S = np.geomspace(1e-3, 1e4, 400)
_SAMPLES = np.linspace(0.0, 1.0, 129)


def _quintic_coefficients(p0, v0, a0, p1, duration):
    """Coefficients c0..c5 (in tau = t - t0) from (p0, v0, a0) to (p1, 0, 0) at duration."""
    d, T = p1 - p0, np.asarray(duration, dtype=float)
    return np.array(np.broadcast_arrays(
        p0, v0, a0 / 2.0,
        (20.0 * d - 12.0 * v0 * T - 3.0 * a0 * T ** 2) / (2.0 * T ** 3),
        (-30.0 * d + 16.0 * v0 * T + 3.0 * a0 * T ** 2) / (2.0 * T ** 4),
        (12.0 * d - 6.0 * v0 * T - a0 * T ** 2) / (2.0 * T ** 5)))


def _peak_rate(p0, v0, a0, p1, durations):
    """Largest |rate| along the quintic for each candidate duration (sampled)."""
    T = durations[:, None]
    c = _quintic_coefficients(p0, v0, a0, p1, T)
    tau = _SAMPLES[None, :] * T
    rate = c[1] + 2 * c[2] * tau + 3 * c[3] * tau ** 2 + 4 * c[4] * tau ** 3 + 5 * c[5] * tau ** 4
    return np.max(np.abs(rate), axis=1)


class SmoothTransition:
    """One coordinate that moves to its target along a quintic, |rate| <= max_rate."""

    def __init__(self, value: float, max_rate: float, name: str = 'value'):
        self._name = name
        self._max_rate = positive_float(f'max_{name}_rate', max_rate)
        self.reset(value)

    def reset(self, value: float) -> None:
        """Jump to ``value`` at rest (no transition)."""
        value = finite_float(self._name, value)
        self._t0: Optional[float] = None
        self._duration = 0.0
        self._coeffs = np.array([value, 0.0, 0.0, 0.0, 0.0, 0.0])
        self._target = value

    @property
    def target(self) -> float:
        return self._target

    @property
    def max_rate(self) -> float:
        return self._max_rate

    def active(self, t: float) -> bool:
        """True while a transition is under way at time t [s]."""
        return self._t0 is not None and t < self._t0 + self._duration

    def state(self, t: float) -> Tuple[float, float, float]:
        """(value, rate, acceleration) at time t [s]; before or after a transition: at rest."""
        if self._t0 is None or t >= self._t0 + self._duration:
            return self._target, 0.0, 0.0
        tau = max(t - self._t0, 0.0)
        c = self._coeffs
        value = np.polynomial.polynomial.polyval(tau, c)
        rate = np.polynomial.polynomial.polyval(tau, c[1:] * np.arange(1, 6))
        accel = np.polynomial.polynomial.polyval(tau, c[2:] * np.array([2., 6., 12., 20.]))
        return float(value), float(rate), float(accel)

    def retarget(self, target: float, t: float) -> None:
        """Start moving at time t [s] from the current state towards ``target``."""
        target = finite_float(self._name, target)
        t = finite_float('t', t)
        p0, v0, a0 = self.state(t)
        if v0 == 0.0 and a0 == 0.0:
            if target == p0:
                self.reset(target)
                return
            duration = _REST_TO_REST_PEAK * abs(target - p0) / self._max_rate
        else:
            peaks = _peak_rate(p0, v0, a0, target, _DURATION_GRID_S)
            ok = np.nonzero(peaks <= self._max_rate * (1.0 + 1e-9))[0]
            # mid-transition the current acceleration can force a peak above the limit
            # for every duration; then take the gentlest one
            index = ok[0] if ok.size else int(np.argmin(peaks))
            duration = float(_DURATION_GRID_S[index])
        self._t0 = t
        self._duration = duration
        self._coeffs = _quintic_coefficients(p0, v0, a0, target, duration)
        self._target = target


class FormationTransition:
    """A follower's formation (rho [m], phi [rad]) that switches smoothly.

    The part the smooth virtual robots share (``ExactVirtualRobot``, the chain's
    ``PathFollowingVirtualRobot``): ``switch_to`` holds a new formation until the next
    ``start`` at time t, which glides rho and phi (the short way round) from where they
    are along SmoothTransition's quintics; before the first update the switch is a jump,
    as nothing has moved yet. Callers check the values they pass.
    """

    def __init__(self, rho: float, phi: float, max_rho_rate: float, max_phi_rate: float):
        self._rho = SmoothTransition(rho, max_rho_rate, 'rho')
        self._phi = SmoothTransition(phi, max_phi_rate, 'phi')
        self._pending: Optional[Tuple[float, float]] = None

    def rho(self, t: float) -> float:
        """rho [m] at time t [s] (a pending switch has not begun)."""
        return self._rho.state(t)[0]

    def phi(self, t: float) -> float:
        """phi [rad] at time t [s], in (-pi, pi]."""
        return wrap_angle(self._phi.state(t)[0])

    @property
    def target(self) -> Tuple[float, float]:
        """(rho, phi) the formation is switching or will switch to."""
        if self._pending is not None:
            return self._pending
        return self._rho.target, wrap_angle(self._phi.target)

    def in_transition(self, t: float) -> bool:
        """True while a switch is pending or under way at time t [s]."""
        return self._pending is not None or self._rho.active(t) or self._phi.active(t)

    def switch_to(self, rho: float, phi: float) -> None:
        """Switch to (rho, phi) from the next ``start`` on."""
        self._pending = (rho, phi)

    def complete(self) -> None:
        """End any pending or running switch at its target at once."""
        rho, phi = self.target
        self._rho.reset(rho)
        self._phi.reset(phi)
        self._pending = None

    def start(self, t: float, first: bool) -> None:
        """Begin a pending switch at time t [s]; ``first``: no update has been made yet."""
        if self._pending is None:
            return
        rho, phi = self._pending
        if first:
            self._rho.reset(rho)
            self._phi.reset(phi)
        else:
            phi_now = self._phi.state(t)[0]
            self._rho.retarget(rho, t)
            self._phi.retarget(phi_now + wrap_angle(phi - phi_now), t)
        self._pending = None

    def state(self, t: float) -> Tuple[Tuple[float, float, float], Tuple[float, float, float]]:
        """((rho, rho', rho''), (phi, phi', phi'')) at time t [s]."""
        return self._rho.state(t), self._phi.state(t)
