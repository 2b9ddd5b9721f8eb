"""A study: many runs of one scenario (seeds x inner-loop modes x variants) and the
claims they test. Read from ``config/studies/<name>.yaml``; pure (no ROS).

    study:
      description: Simulation 1, the characteristic-model loop against the PID
      scenario: sim1_circle        # a scenario of config/ (name or path)
      duration: 120.0              # [s] simulated; default the scenario's
      seeds: 10                    # runs per cell: seeds 1..N
      modes: [cm_dynamics, pid]    # inner-loop modes compared (--mode)
      noise: {odom_position_sigma: 0.02, load_uncertainty: 0.1}   # the plant's noise.*
      terrain_seed: false          # rough ground: world.rough.seed = the run's seed
      variants:                    # default: one variant, 'base', the scenario as it is
        - {name: light, x: 0.3, label: 'final load 0.3x', params: {plant: {r2.load.floor: 600.0}}}
      followers: [r2]              # whose metrics the tables show (default: every follower)
      claims:
        - {name: ..., metric: r2.seg1.settling_s, better: cm_dynamics, than: pid,
           lower_is_better: true}

A run's seed sets the plant's noise.seed (and, with terrain_seed, the terrain), so the
runs of one seed in different modes see the same noise, load and start: comparisons are
paired by seed.
"""
from __future__ import annotations

import hashlib
import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import yaml

from formation_base.interfaces import INNER_LOOP_MODES

DEFAULT_SEEDS = 10
BASE_VARIANT = 'base'


class StudyError(ValueError):
    """A study file that cannot be run, with the reason."""


@dataclass(frozen=True)
class Variant:
    """One version of the scenario: parameter overrides per node, and where it sits on
    the study's sweep axis (x)."""

    name: str
    params: Dict[str, Dict[str, object]] = field(default_factory=dict)
    x: Optional[float] = None
    label: str = ''

    @property
    def title(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class Claim:
    """'``better`` gives a lower (or higher) ``metric`` than ``than``', in every variant
    (or those named)."""

    name: str
    metric: str
    better: str
    than: str
    lower_is_better: bool = True
    variants: Tuple[str, ...] = ()


@dataclass(frozen=True)
class RunPlan:
    """One run of the study."""

    variant: Variant
    mode: str
    seed: int

    @property
    def run_id(self) -> str:
        return f'{self.variant.name}-{self.mode}-seed{self.seed:02d}'

    @property
    def cell(self) -> Tuple[str, str]:
        return (self.variant.name, self.mode)


@dataclass(frozen=True)
class StudySpec:
    name: str
    path: Path
    description: str
    scenario: str
    duration: Optional[float]
    seeds: int
    modes: Tuple[str, ...]
    noise: Dict[str, float]
    terrain_seed: bool
    variants: Tuple[Variant, ...]
    followers: Tuple[str, ...]
    claims: Tuple[Claim, ...]
    x_label: str = ''
    compose: str = 'all'

    def runs(self) -> List[RunPlan]:
        """Every run, seed-major (the first seeds of every cell finish first, so a study
        stopped half-way already has paired runs)."""
        return [RunPlan(v, m, s) for s in range(1, self.seeds + 1) for v in self.variants
                for m in self.modes]

    def with_seeds(self, seeds: int) -> 'StudySpec':
        return StudySpec(**{**self.__dict__, 'seeds': _positive_int('seeds', seeds)})

    def with_duration(self, duration: float) -> 'StudySpec':
        return StudySpec(**{**self.__dict__, 'duration': _positive_float('duration', duration)})

    def run_params(self, plan: RunPlan) -> Dict[str, dict]:
        """The ROS 2 params file of one run (read after the scenario's): the study's
        noise, the variant's overrides (which may change the noise), the run's seed as
        noise.seed, the terrain seed."""
        plant = {f'noise.{key}': value for key, value in self.noise.items()}
        nodes: Dict[str, Dict[str, object]] = {'/plant': plant}
        for node, values in plan.variant.params.items():     # a variant may change noise.*
            nodes.setdefault(_node_name(node), {}).update(values)
        plant['noise.seed'] = int(plan.seed)
        if self.terrain_seed:
            plant['world.rough.seed'] = int(plan.seed)
        return {node: {'ros__parameters': _nested(values)} for node, values in nodes.items()}

    def fingerprint(self, plan: RunPlan) -> str:
        """What a finished run was made from: a changed study reruns it, not reuses it."""
        text = json.dumps({'scenario': self.scenario, 'duration': self.duration,
                           'compose': self.compose, 'mode': plan.mode,
                           'params': self.run_params(plan)}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _node_name(node: str) -> str:
    return node if node.startswith('/') else '/' + node


def _nested(values: Dict[str, object]) -> Dict[str, object]:
    """{'r2.load.floor': 1} -> {'r2': {'load': {'floor': 1}}}, as a params file nests."""
    out: Dict[str, object] = {}
    for key, value in values.items():
        parts = key.split('.')
        here = out
        for part in parts[:-1]:
            here = here.setdefault(part, {})
            if not isinstance(here, dict):
                raise StudyError(f'parameter {key!r} clashes with another one')
        here[parts[-1]] = _homogeneous(value)
    return out


def _homogeneous(value):
    """A list mixing integers and floats as floats: a ROS 2 parameter array has one type
    (rcl refuses `[0.0, 20.0, 48]` in a params file: "Sequence should be of same type")."""
    if isinstance(value, list) and any(isinstance(v, float) for v in value) and all(
            isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return value


def _positive_int(what, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise StudyError(f'{what} must be an integer >= 1, got {value!r}')
    return int(value)


def _positive_float(what, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not math.isfinite(value) or value <= 0:
        raise StudyError(f'{what} must be a number > 0, got {value!r}')
    return float(value)


def _mapping(value, where) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise StudyError(f'{where} must be a mapping, got {value!r}')
    return value


def _variant(raw, index) -> Variant:
    where = f'variants[{index}]'
    raw = _mapping(raw, where)
    unknown = sorted(set(raw) - {'name', 'params', 'x', 'label'})
    if unknown:
        raise StudyError(f'{where}: unknown key(s) {unknown}')
    name = raw.get('name')
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in '_.' for c in name):
        raise StudyError(f'{where}.name must be letters, digits, _ or ., got {name!r}')
    params = {}
    for node, values in _mapping(raw.get('params'), f'{where}.params').items():
        params[str(node)] = dict(_mapping(values, f'{where}.params.{node}'))
    x = raw.get('x')
    if x is not None and (isinstance(x, bool) or not isinstance(x, numbers.Real)):
        raise StudyError(f'{where}.x must be a number, got {x!r}')
    return Variant(name=name, params=params, x=None if x is None else float(x),
                   label=str(raw.get('label', '')))


def _claim(raw, index, modes, variants) -> Claim:
    where = f'claims[{index}]'
    raw = _mapping(raw, where)
    for key in ('name', 'metric', 'better', 'than'):
        if not isinstance(raw.get(key), str) or not raw[key]:
            raise StudyError(f'{where}.{key} must be a non-empty string')
    for key in ('better', 'than'):
        if raw[key] not in modes:
            raise StudyError(f'{where}.{key}: {raw[key]!r} is not one of the modes {modes}')
    named = tuple(raw.get('variants', ()) or ())
    unknown = sorted(set(named) - set(variants))
    if unknown:
        raise StudyError(f'{where}.variants: unknown {unknown}')
    lower = raw.get('lower_is_better', True)
    if not isinstance(lower, bool):
        raise StudyError(f'{where}.lower_is_better must be true or false')
    return Claim(name=raw['name'], metric=raw['metric'], better=raw['better'],
                 than=raw['than'], lower_is_better=lower, variants=named)


KEYS = {'description', 'scenario', 'duration', 'seeds', 'modes', 'noise', 'terrain_seed',
        'variants', 'followers', 'claims', 'x_label', 'compose'}


def load_study(path: Path) -> StudySpec:
    """The study of a YAML file; StudyError naming the field on anything wrong."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise StudyError(f'{path}: cannot read it ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise StudyError(f'{path}: not valid YAML: {exc}') from None
    s = _mapping(_mapping(data, str(path)).get('study'), f'{path}: study')
    unknown = sorted(set(s) - KEYS)
    if unknown:
        raise StudyError(f'{path}: unknown key(s) {unknown}; known: {sorted(KEYS)}')
    if not isinstance(s.get('scenario'), str):
        raise StudyError(f'{path}: study.scenario must name a scenario')
    modes = tuple(s.get('modes') or ())
    if not modes or any(m not in INNER_LOOP_MODES for m in modes) or len(set(modes)) < len(modes):
        raise StudyError(f'{path}: study.modes must be distinct inner-loop modes of '
                         f'{INNER_LOOP_MODES}, got {list(modes)}')
    variants = tuple(_variant(v, i) for i, v in enumerate(s.get('variants') or [])) \
        or (Variant(BASE_VARIANT),)
    names = [v.name for v in variants]
    if len(set(names)) < len(names):
        raise StudyError(f'{path}: variant names must be distinct, got {names}')
    noise = {}
    for key, value in _mapping(s.get('noise'), 'study.noise').items():
        if key == 'seed':
            raise StudyError(f'{path}: study.noise.seed is set per run (the seeds)')
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise StudyError(f'{path}: study.noise.{key} must be a number, got {value!r}')
        noise[str(key)] = float(value)
    duration = s.get('duration')
    compose = s.get('compose', 'all')
    if compose not in ('none', 'robot', 'all'):
        raise StudyError(f'{path}: study.compose must be none, robot or all')
    return StudySpec(
        name=path.stem, path=path, description=str(s.get('description', '')),
        scenario=s['scenario'],
        duration=None if duration is None else _positive_float('study.duration', duration),
        seeds=_positive_int('study.seeds', s.get('seeds', DEFAULT_SEEDS)), modes=modes,
        noise=noise, terrain_seed=bool(s.get('terrain_seed', False)), variants=variants,
        followers=tuple(s.get('followers') or ()),
        claims=tuple(_claim(c, i, modes, names) for i, c in enumerate(s.get('claims') or [])),
        x_label=str(s.get('x_label', '')), compose=compose)


def resolve_study(arg: str, studies_dir: Path) -> Path:
    """A study given as a name (``sim1``) or a path to its YAML file."""
    for candidate in (Path(arg), studies_dir / arg, studies_dir / f'{arg}.yaml'):
        if candidate.is_file():
            return candidate
    known = sorted(p.stem for p in studies_dir.glob('*.yaml'))
    raise StudyError(f'{arg}: no such study (known in {studies_dir}: {", ".join(known)})')
