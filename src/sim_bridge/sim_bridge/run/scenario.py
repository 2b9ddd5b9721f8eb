"""Scenario files: what a launch starts, for how long, and what happens when (pure).

A scenario is a directory (or its ``scenario.yaml``) holding::

    scenario:
      description: Simulation 1 of the paper ...
      duration: 120.0            # [s] of simulation time
      mode: cm_dynamics          # default inner-loop mode (launch --mode overrides)
      params: params.yaml        # ROS 2 params file for every node, next to this file
      robots:
        r1: {role: leader}       # runs leader_planner
        r2: {role: follower}     # runs virtual_robot
      events:                    # carried out through the parameter services
        - {time: 60.0, robot: r2, set: {rho: 5.0, phi_deg: -90}}
        - {time: 30.0, formation: column}   # a named formation of config/formations.yaml
      supervision:               # optional: what a death does (launch --supervision overrides)
        policy: respawn          # fail | respawn
        respawn_delay: 1.0       # [s wall]
        respawn_limit: 3         # restarts per process

``load_scenario`` checks all of it and raises ScenarioError naming the file and the field.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import yaml

from formation_base.interfaces import INNER_LOOP_MODES, ROLES
from formation_kinematics.formation_cli import (FormationError, load_named_formations,
                                                normalize_formation_entry)
from sim_bridge.run.supervision import SupervisionError, SupervisionPolicy, policy_from_mapping


class ScenarioError(ValueError):
    """The scenario is unusable; the message names the file and the field."""


@dataclass(frozen=True)
class Event:
    time: float                                   # [s] simulation time
    changes: Dict[str, Dict[str, object]]         # robot -> {leader, rho, phi [rad]}
    label: str


@dataclass
class Scenario:
    name: str
    path: Path                # the scenario.yaml
    params_file: Path
    duration: float           # [s]
    mode: str
    robots: Dict[str, str]    # name -> role, in launch order
    events: List[Event] = field(default_factory=list)
    description: str = ''
    supervision: Optional[SupervisionPolicy] = None   # None: the launch's default

    @property
    def leader(self) -> str:
        return next(r for r, role in self.robots.items() if role == 'leader')

    @property
    def followers(self) -> List[str]:
        return [r for r, role in self.robots.items() if role == 'follower']

    def node_parameter(self, node: str, name: str, default=None):
        """A parameter as the params file sets it for ``node`` (e.g. ``/r2/virtual_robot``,
        or ``/**``), else ``default``."""
        data = yaml.safe_load(self.params_file.read_text()) or {}
        for key in (node, node.lstrip('/'), '/**'):
            section = (data.get(key) or {}).get('ros__parameters') or {}
            if name in section:
                return section[name]
        return default

    def initial_leader(self, robot: str) -> str:
        """Whom a follower follows at t = 0 ('' for the formation leader)."""
        if self.robots[robot] == 'leader':
            return ''
        return str(self.node_parameter(f'/{robot}/virtual_robot', 'leader', self.leader))

    def plant_parameter(self, name: str):
        """A plant parameter as the params file sets it (``/plant`` or ``/**``), else the
        plant's default: the single source of facts such as the control period."""
        value = self.node_parameter('/plant', name)
        return self.plant_default(name) if value is None else value

    @staticmethod
    def plant_default(name: str):
        """The plant's default for one of its own parameters."""
        from sim_bridge.plant.config import global_param_specs   # no rclpy needed
        return next(spec.default for spec in global_param_specs() if spec.name == name)


def resolve_scenario_path(arg: str, config_dir: Path) -> Path:
    """A scenario given as a name (``sim1_circle``), a directory or a YAML file."""
    candidates = [Path(arg), config_dir / arg]
    for c in candidates:
        if c.is_dir() and (c / 'scenario.yaml').is_file():
            return c / 'scenario.yaml'
        if c.is_file():
            return c
    known = sorted(p.parent.name for p in config_dir.glob('*/scenario.yaml'))
    raise ScenarioError(f'{arg}: no such scenario (known in {config_dir}: '
                        f"{', '.join(known) or 'none'})")


def _require(mapping, key, where, kinds, default=None):
    if key not in mapping:
        if default is not None:
            return default
        raise ScenarioError(f'{where}: missing required field {key!r}')
    value = mapping[key]
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise ScenarioError(f'{where}.{key}: expected {kinds}, got {value!r}')
    return value


def load_scenario(path: Path, formations_file: Optional[Path] = None) -> Scenario:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f'{path}: no such file') from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get('scenario'), dict):
        raise ScenarioError(f'{path}: expected a top-level mapping "scenario:"')
    s = data['scenario']
    where = f'{path}: scenario'
    known = {'description', 'duration', 'mode', 'params', 'robots', 'events', 'supervision'}
    unknown = set(s) - known
    if unknown:
        raise ScenarioError(f'{where}: unknown field(s) {sorted(unknown)} '
                            f'(known: {sorted(known)})')
    duration = float(_require(s, 'duration', where, (int, float)))
    if not math.isfinite(duration) or duration <= 0:
        raise ScenarioError(f'{where}.duration: must be a finite number > 0, got {duration}')
    mode = _require(s, 'mode', where, str, default='cm_dynamics')
    if mode not in INNER_LOOP_MODES:
        raise ScenarioError(f"{where}.mode: must be one of {', '.join(INNER_LOOP_MODES)}, "
                            f'got {mode!r}')
    params_file = path.parent / _require(s, 'params', where, str)
    if not params_file.is_file():
        raise ScenarioError(f'{where}.params: {params_file} does not exist')
    try:
        yaml.safe_load(params_file.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{params_file}: not valid YAML: {exc}') from None
    robots_raw = _require(s, 'robots', where, dict)
    robots: Dict[str, str] = {}
    for name, spec in robots_raw.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise ScenarioError(f'{where}.robots: {name!r} is not a valid robot name '
                                '(letters, digits, underscore)')
        role = spec.get('role') if isinstance(spec, dict) else None
        if role not in ROLES:
            raise ScenarioError(f"{where}.robots.{name}.role: must be one of {ROLES}, "
                                f'got {role!r}')
        robots[name] = role
    leaders = [r for r, role in robots.items() if role == 'leader']
    if len(leaders) != 1:
        raise ScenarioError(f'{where}.robots: exactly one leader needed, found {leaders}')
    events = _load_events(s.get('events') or [], where, robots, duration, formations_file)
    supervision = None
    if s.get('supervision') is not None:
        try:
            supervision = policy_from_mapping(s['supervision'], f'{where}.supervision')
        except SupervisionError as exc:
            raise ScenarioError(str(exc)) from None
    return Scenario(name=path.parent.name, path=path, params_file=params_file,
                    duration=duration, mode=mode, robots=robots, events=events,
                    description=str(s.get('description', '')).strip(),
                    supervision=supervision)


def _load_events(raw, where, robots, duration, formations_file) -> List[Event]:
    if not isinstance(raw, list):
        raise ScenarioError(f'{where}.events: expected a list')
    events = []
    formations = None
    for i, ev in enumerate(raw):
        w = f'{where}.events[{i}]'
        if not isinstance(ev, dict):
            raise ScenarioError(f'{w}: expected a mapping')
        t = float(_require(ev, 'time', w, (int, float)))
        if not 0.0 <= t < duration:
            raise ScenarioError(f'{w}.time: must be in [0, duration={duration:g}), got {t:g}')
        try:
            if 'formation' in ev:
                if formations is None:
                    if formations_file is None:
                        raise ScenarioError(f'{w}: named formations need a formations file')
                    formations = load_named_formations(formations_file)
                name = ev['formation']
                if name not in formations:
                    raise ScenarioError(f"{w}.formation: unknown formation {name!r} "
                                        f"(known: {', '.join(sorted(formations))})")
                changes, label = formations[name], f'formation {name}'
            else:
                robot = _require(ev, 'robot', w, str)
                changes = {robot: normalize_formation_entry(_require(ev, 'set', w, dict),
                                                            f'{w}.set')}
                label = f'{robot} ' + ', '.join(f'{k}={v}' for k, v in ev['set'].items())
        except FormationError as exc:
            raise ScenarioError(str(exc)) from None
        for robot, change in changes.items():
            if robots.get(robot) != 'follower':
                raise ScenarioError(f'{w}: {robot!r} is not a follower of this scenario '
                                    f'(followers: {[r for r in robots if robots[r] == "follower"]})')
            leader = change.get('leader')
            if leader is not None and leader not in robots:
                raise ScenarioError(f'{w}: leader {leader!r} is not a robot of this scenario')
        events.append(Event(time=t, changes=changes, label=label))
    return sorted(events, key=lambda e: e.time)


def event_times(scenario: Scenario) -> Tuple[float, ...]:
    return tuple(e.time for e in scenario.events)
