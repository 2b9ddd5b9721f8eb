"""Load mass carried by a robot as a function of simulation time.

Simulation 1 of the paper starts the follower at 2000 kg of load and removes 5 kg every
second; this module expresses that (a ramp with a floor) and a few other shapes. Pure
Python, no physics: the plant asks ``mass_at(t)`` every physics sub-step.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Mapping, Sequence

from formation_base.checks import finite_float

KINDS = ('constant', 'ramp', 'piecewise')
INTERPOLATIONS = ('linear', 'step')



@dataclass(frozen=True)
class LoadSchedule:
    """Load mass [kg] over time [s]; build with constant(), ramp() or piecewise().

    kind 'constant': ``initial_kg`` forever.
    kind 'ramp': ``initial_kg + rate_kg_per_s * (t - start_s)`` after ``start_s``,
    clamped to [floor_kg, ceiling_kg].
    kind 'piecewise': through the points (times_s[i], masses_kg[i]), linear or step
    interpolation, held constant before the first and after the last point.
    """

    kind: str = 'constant'
    initial_kg: float = 2000.0
    rate_kg_per_s: float = 0.0
    floor_kg: float = 0.0
    ceiling_kg: float = math.inf
    start_s: float = 0.0
    times_s: tuple = ()
    masses_kg: tuple = ()
    interpolation: str = 'linear'

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field that breaks its rule."""
        if self.kind not in KINDS:
            raise ValueError(f'load.kind must be one of {KINDS}, got {self.kind!r}')
        if self.kind in ('constant', 'ramp'):
            if finite_float('load.initial_kg', self.initial_kg) < 0.0:
                raise ValueError(f'load.initial_kg must be >= 0 kg, got {self.initial_kg!r}')
        if self.kind == 'ramp':
            finite_float('load.rate_kg_per_s', self.rate_kg_per_s)
            finite_float('load.start_s', self.start_s)
            if finite_float('load.floor_kg', self.floor_kg) < 0.0:
                raise ValueError(f'load.floor_kg must be >= 0 kg, got {self.floor_kg!r}')
            if isinstance(self.ceiling_kg, bool) or not isinstance(self.ceiling_kg, numbers.Real) \
                    or math.isnan(self.ceiling_kg):
                raise ValueError(f'load.ceiling_kg must be a number or inf, got {self.ceiling_kg!r}')
            if self.ceiling_kg < self.floor_kg:
                raise ValueError(f'load.ceiling_kg must be >= load.floor_kg '
                                 f'({self.floor_kg!r} kg), got {self.ceiling_kg!r}')
        if self.kind == 'piecewise':
            if self.interpolation not in INTERPOLATIONS:
                raise ValueError(f'load.interpolation must be one of {INTERPOLATIONS}, '
                                 f'got {self.interpolation!r}')
            if len(self.times_s) == 0 or len(self.times_s) != len(self.masses_kg):
                raise ValueError('load.times_s and load.masses_kg must be non-empty and of equal '
                                 f'length, got {len(self.times_s)} and {len(self.masses_kg)}')
            times = [finite_float(f'load.times_s[{i}]', t) for i, t in enumerate(self.times_s)]
            for i, m in enumerate(self.masses_kg):
                if finite_float(f'load.masses_kg[{i}]', m) < 0.0:
                    raise ValueError(f'load.masses_kg[{i}] must be >= 0 kg, got {m!r}')
            for i in range(1, len(times)):
                if times[i] <= times[i - 1]:
                    raise ValueError(f'load.times_s must be strictly increasing, got times_s[{i - 1}]'
                                     f'={times[i - 1]!r} then times_s[{i}]={times[i]!r}')

    def mass_at(self, t_s: float) -> float:
        """Load mass [kg] at simulation time ``t_s`` [s]."""
        t = finite_float('time t_s', t_s)
        if self.kind == 'constant':
            return float(self.initial_kg)
        if self.kind == 'ramp':
            mass = float(self.initial_kg) + float(self.rate_kg_per_s) * max(0.0, t - float(self.start_s))
            return min(max(mass, float(self.floor_kg)), float(self.ceiling_kg))
        return _piecewise_mass(self.times_s, self.masses_kg, self.interpolation, t)

    def mass_range(self) -> tuple:
        """(min, max) load mass [kg] the schedule can ever take (for bounds elsewhere)."""
        if self.kind == 'constant':
            return (float(self.initial_kg), float(self.initial_kg))
        if self.kind == 'ramp':
            ends = [float(self.initial_kg)]
            if self.rate_kg_per_s < 0.0:
                ends.append(float(self.floor_kg))
            elif self.rate_kg_per_s > 0.0:
                ends.append(float(self.ceiling_kg))
            clamped = [min(max(m, float(self.floor_kg)), float(self.ceiling_kg)) for m in ends]
            return (min(clamped), max(clamped))
        return (float(min(self.masses_kg)), float(max(self.masses_kg)))

    def scaled(self, factor: float) -> 'LoadSchedule':
        """The same schedule with every mass (and rate) times ``factor`` > 0: the true
        load of a robot whose load is uncertain (physics.uncertainty)."""
        if finite_float('load factor', factor) <= 0.0:
            raise ValueError(f'load factor must be > 0, got {factor!r}')
        f = float(factor)
        return dataclasses.replace(
            self, initial_kg=self.initial_kg * f, rate_kg_per_s=self.rate_kg_per_s * f,
            floor_kg=self.floor_kg * f, ceiling_kg=self.ceiling_kg * f,
            masses_kg=tuple(m * f for m in self.masses_kg))

    @classmethod
    def from_dict(cls, config: Mapping) -> 'LoadSchedule':
        """Schedule from a params-file style mapping, e.g.
        ``{'schedule': 'ramp', 'initial': 2000.0, 'rate': -5.0, 'floor': 0.0}``.

        Keys: schedule (constant|ramp|piecewise), initial [kg], rate [kg/s], floor [kg],
        ceiling [kg], start [s], times [s], masses [kg], interpolation (linear|step).
        """
        known = {'schedule', 'initial', 'rate', 'floor', 'ceiling', 'start', 'times', 'masses',
                 'interpolation'}
        unknown = sorted(set(config) - known)
        if unknown:
            raise ValueError(f'load: unknown key(s) {unknown}; known keys are {sorted(known)}')
        kind = config.get('schedule', 'constant')
        if kind == 'constant':
            return constant(config.get('initial', 2000.0))
        if kind == 'ramp':
            return ramp(config.get('initial', 2000.0), config.get('rate', 0.0),
                        floor_kg=config.get('floor', 0.0), ceiling_kg=config.get('ceiling', math.inf),
                        start_s=config.get('start', 0.0))
        if kind == 'piecewise':
            return piecewise(config.get('times', ()), config.get('masses', ()),
                             interpolation=config.get('interpolation', 'linear'))
        raise ValueError(f'load.schedule must be one of {KINDS}, got {kind!r}')


def _piecewise_mass(times: Sequence[float], masses: Sequence[float], interpolation: str,
                    t: float) -> float:
    """Interpolated mass [kg] at t [s]; held before the first and after the last point."""
    if t <= times[0]:
        return float(masses[0])
    if t >= times[-1]:
        return float(masses[-1])
    # Few points: a linear scan is clear and fast enough.
    for i in range(1, len(times)):
        if t < times[i]:
            if interpolation == 'step':
                return float(masses[i - 1])
            frac = (t - times[i - 1]) / (times[i] - times[i - 1])
            return float(masses[i - 1]) + frac * (float(masses[i]) - float(masses[i - 1]))
    return float(masses[-1])


def constant(mass_kg: float = 2000.0) -> LoadSchedule:
    """The same load [kg] for the whole run."""
    return LoadSchedule(kind='constant', initial_kg=mass_kg)


def ramp(initial_kg: float, rate_kg_per_s: float, floor_kg: float = 0.0,
         ceiling_kg: float = math.inf, start_s: float = 0.0) -> LoadSchedule:
    """Load changing linearly at ``rate_kg_per_s`` from ``start_s``, kept >= ``floor_kg``.

    Simulation 1: ``ramp(2000.0, -5.0)`` (5 kg removed every second).
    """
    return LoadSchedule(kind='ramp', initial_kg=initial_kg, rate_kg_per_s=rate_kg_per_s,
                        floor_kg=floor_kg, ceiling_kg=ceiling_kg, start_s=start_s)


def piecewise(times_s: Sequence[float], masses_kg: Sequence[float],
              interpolation: str = 'linear') -> LoadSchedule:
    """Load through the points (times_s[i] [s], masses_kg[i] [kg])."""
    return LoadSchedule(kind='piecewise', times_s=tuple(times_s), masses_kg=tuple(masses_kg),
                        interpolation=interpolation)
