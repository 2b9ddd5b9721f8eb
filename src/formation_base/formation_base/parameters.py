"""Parameter specifications and the one configuration error (pure: no rclpy).

A ``ParameterSpec`` says what one declared parameter is: its default (which fixes its
type), a description, and the rules its values obey (range, choices, length, a custom
check). Every node declares its parameters from specs through
``formation_base.ros_parameters.DeclaredParameters``; scenario and plant configuration
code checks values against the same specs without ROS.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Tuple

KINDS = ('double', 'integer', 'string', 'bool', 'double_array', 'integer_array',
         'string_array', 'any')


class ConfigError(ValueError):
    """A parameter or configuration field breaks a rule.

    ``param`` names it (a parameter name or config key), ``rule`` says what is wrong;
    the message is ``"<param>: <rule>"``.
    """

    def __init__(self, param: str, rule: str):
        super().__init__(f'{param}: {rule}')
        self.param = param
        self.rule = rule


def _is_int(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def kind_of(value) -> str:
    """The parameter kind a default value implies (an empty list needs ``kind=``)."""
    if isinstance(value, bool):
        return 'bool'
    if _is_int(value):
        return 'integer'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    if isinstance(value, (list, tuple)) and value:
        return {'bool': 'any', 'integer': 'integer_array', 'double': 'double_array',
                'string': 'string_array'}.get(kind_of(value[0]), 'any')
    raise ValueError(f'cannot infer a parameter kind from {value!r}: give kind=')


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter: default, description, and the rules its values obey.

    kind: one of KINDS, inferred from the default unless given ('any' = dynamically
    typed, checked by ``check`` alone). range: inclusive bounds for numbers and for each
    element of a number array. choices: allowed values. length: exact array length.
    read_only: fixed while the node runs (set at start-up only). check(value) returns
    None when fine, or the reason the value is refused.
    """

    name: str
    default: Any
    description: str
    range: Optional[Tuple[float, float]] = None
    choices: Optional[Tuple[Any, ...]] = None
    length: Optional[int] = None
    read_only: bool = False
    kind: Optional[str] = None
    check: Optional[Callable[[Any], Optional[str]]] = field(default=None, compare=False)

    def __post_init__(self):
        if self.kind is None:
            object.__setattr__(self, 'kind', kind_of(self.default))
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: unknown parameter kind {self.kind!r}')

    @property
    def is_array(self) -> bool:
        return self.kind.endswith('_array')

    def full_description(self) -> str:
        text = self.description
        if self.choices:
            text += f" (one of: {', '.join(str(c) for c in self.choices)})"
        return text

    def constraints(self) -> str:
        """The rules in words, for the descriptor's additional_constraints."""
        rules = []
        if self.range is not None:
            rules.append(f'in [{self.range[0]:g}, {self.range[1]:g}]')
        if self.choices:
            rules.append(f'one of {list(self.choices)}')
        if self.length is not None:
            rules.append(f'{self.length} elements')
        if self.read_only:
            rules.append('fixed while running')
        return '; '.join(rules)

    def coerce(self, value):
        """An integer given for a double (or an integer array for a double array) is
        that double: what a person typing ``5`` sends. Other values pass unchanged."""
        if self.kind == 'double' and _is_int(value):
            return float(value)
        if self.kind == 'double_array' and isinstance(value, (list, tuple)) \
                and all(_is_int(v) for v in value):
            return [float(v) for v in value]
        return value

    def problem(self, value) -> Optional[str]:
        """Why ``value`` is not acceptable for this parameter, or None."""
        try:
            self.normalized(value)
        except ConfigError as err:
            return str(err)
        return None

    def normalized(self, value):
        """``value`` checked and in its canonical form (floats, lists); else ConfigError."""
        name, kind = self.name, self.kind
        value = self.coerce(value)
        if kind == 'double':
            if not _is_number(value):
                raise ConfigError(name, f'must be a number, got {value!r}')
            value = float(value)
            numbers_to_check = [value]
        elif kind == 'integer':
            if not _is_int(value):
                raise ConfigError(name, f'must be an integer, got {value!r}')
            value = int(value)
            numbers_to_check = [value]
        elif kind == 'string':
            if not isinstance(value, str):
                raise ConfigError(name, f'must be a string, got {value!r}')
            numbers_to_check = []
        elif kind == 'bool':
            if not isinstance(value, bool):
                raise ConfigError(name, f'must be true or false, got {value!r}')
            numbers_to_check = []
        elif kind in ('double_array', 'integer_array', 'string_array'):
            element_ok = {'double_array': _is_number, 'integer_array': _is_int,
                          'string_array': lambda v: isinstance(v, str)}[kind]
            if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') \
                    or not all(element_ok(v) for v in value):
                raise ConfigError(name, f"must be a list of {kind.split('_')[0]}s, "
                                        f'got {value!r}')
            value = [float(v) for v in value] if kind == 'double_array' else list(value)
            if self.length is not None and len(value) != self.length:
                raise ConfigError(name, f'must have {self.length} elements, '
                                        f'got {len(value)}')
            numbers_to_check = value if kind != 'string_array' else []
        else:   # 'any': the custom check decides
            numbers_to_check = []
        for v in numbers_to_check:
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(name, f'must be a finite number, got {v!r}')
            if self.range is not None and not self.range[0] <= v <= self.range[1]:
                raise ConfigError(name, f'must be in [{self.range[0]:g}, '
                                        f'{self.range[1]:g}], got {v:g}')
        if self.choices is not None and value not in self.choices:
            raise ConfigError(name, f"must be one of "
                                    f"{', '.join(str(c) for c in self.choices)}; got {value!r}")
        if self.check is not None:
            reason = self.check(value)
            if reason:
                raise ConfigError(name, reason[len(name) + 2:]
                                  if reason.startswith(f'{name}: ') else reason)
        return value
