"""Declaring a node's parameters from specs, and guarding every later change (rclpy).

What every node of the stack gets from ``DeclaredParameters``:
- descriptors with description, type, range, choices and read-only flag, so
  ``ros2 param describe`` tells a person the rules;
- an integer sent for a double parameter (what a person typing ``5`` sends) accepted as
  that double, at start-up (params file, ``-p``) and at run time;
- every change checked against its spec and the node's own cross-parameter rule, and
  refused with a reason that names the parameter; a refused change changes nothing;
- every refusal logged (throttled per parameter and kind of fault), also those rclpy
  makes itself (an undeclared name, a read-only parameter, a value of the wrong type).
"""
from __future__ import annotations

from typing import Any, Callable, Dict, Iterable, List, Optional

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.parameter import Parameter

from formation_base.input_checks import Refusal, RefusalLog
from formation_base.parameters import ConfigError, ParameterSpec

_TYPES = {
    'double': (Parameter.Type.DOUBLE, ParameterType.PARAMETER_DOUBLE),
    'integer': (Parameter.Type.INTEGER, ParameterType.PARAMETER_INTEGER),
    'string': (Parameter.Type.STRING, ParameterType.PARAMETER_STRING),
    'bool': (Parameter.Type.BOOL, ParameterType.PARAMETER_BOOL),
    'double_array': (Parameter.Type.DOUBLE_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY),
    'integer_array': (Parameter.Type.INTEGER_ARRAY, ParameterType.PARAMETER_INTEGER_ARRAY),
    'string_array': (Parameter.Type.STRING_ARRAY, ParameterType.PARAMETER_STRING_ARRAY),
}


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ROS descriptor of a spec: description, type, range, constraints, read-only."""
    d = ParameterDescriptor(name=spec.name, description=spec.full_description(),
                            read_only=spec.read_only,
                            additional_constraints=spec.constraints())
    if spec.kind == 'any':
        d.dynamic_typing = True
    else:
        d.type = _TYPES[spec.kind][1]
    numeric = spec.kind
    if spec.kind == 'any':
        numeric = 'integer' if isinstance(spec.default, int) and \
            not isinstance(spec.default, bool) else 'double'
    if spec.range is not None and numeric in ('double', 'double_array'):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.range[0]), to_value=float(spec.range[1]), step=0.0)]
    elif spec.range is not None and numeric in ('integer', 'integer_array'):
        d.integer_range = [IntegerRange(from_value=int(spec.range[0]),
                                        to_value=int(spec.range[1]), step=1)]
    return d


def _split_reason(reason: str, names) -> tuple:
    """(parameter, rule) of a refusal reason that starts with a parameter's name."""
    for name in sorted(names, key=len, reverse=True):
        if reason.startswith(f'{name}: '):
            return name, reason[len(name) + 2:]
    return 'parameters', reason


class DeclaredParameters:
    """Declares a node's parameters from specs and guards every later change.

    ``on_change(values: dict) -> Optional[str]`` is the node's own cross-parameter check,
    called with every value as it would be after the (atomic) change; it returns the
    reason for refusing, or None. Accepted values are stored in ``values`` and passed to
    ``on_applied(changes)`` after rclpy has stored them. Start-up problems raise
    ConfigError naming the parameter.
    """

    def __init__(self, node, specs: Iterable[ParameterSpec],
                 on_change: Optional[Callable[[Dict[str, Any]], Optional[str]]] = None,
                 on_applied: Optional[Callable[[Dict[str, Any]], None]] = None):
        self._node = node
        self.specs: Dict[str, ParameterSpec] = {}
        self._on_change = on_change
        self._on_applied = on_applied
        self.values: Dict[str, Any] = {}
        self._declaring = False   # rclpy runs the set callbacks on declaration too
        self.refusals = RefusalLog(node.get_logger().warn)
        self.extend(specs)
        node.add_pre_set_parameters_callback(self._coerce)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    def extend(self, specs: Iterable[ParameterSpec], check_together: bool = True) -> None:
        """Declare more parameters (e.g. ones whose set depends on a declared value)."""
        specs = list(specs)
        self._declaring = True
        try:
            for spec in specs:
                self.specs[spec.name] = spec
                self.values[spec.name] = self._declare(spec)
        finally:
            self._declaring = False
        if check_together and self._on_change is not None:
            reason = self._on_change(dict(self.values))
            if reason:
                raise ConfigError(*_split_reason(reason, self.specs))

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _declare(self, spec: ParameterSpec) -> Any:
        # rclpy refuses an override of the wrong type at declaration, before any callback
        # runs: coerce it here (an integer for a double), check it, then declare.
        override = self._node._parameter_overrides.get(spec.name)  # no public getter
        try:
            if override is not None and override.type_ != Parameter.Type.NOT_SET:
                value = spec.normalized(override.value)
                param = self._node.declare_parameter(spec.name, value, descriptor(spec),
                                                     ignore_override=True)
            elif spec.is_array and not spec.default:
                param = self._node.declare_parameter(spec.name, _TYPES[spec.kind][0],
                                                     descriptor(spec))
            else:
                param = self._node.declare_parameter(spec.name, spec.normalized(spec.default),
                                                     descriptor(spec))
            value = param.value
        except ParameterUninitializedException:
            value = list(spec.default)
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise ConfigError(spec.name, str(exc)) from None
        if value is None:
            value = spec.default
        return spec.normalized(list(value) if spec.is_array else value)

    def _coerce(self, params: List[Parameter]) -> List[Parameter]:
        if self._declaring:
            return params
        out = []
        for p in params:
            spec = self.specs.get(p.name)
            if spec is not None:
                value = spec.coerce(p.value)
                if value is not p.value:
                    p = Parameter(p.name, value=value)
            self._log_problem(p)
            out.append(p)
        return out

    def _log_problem(self, param: Parameter) -> None:
        """Log why ``param`` will be refused, if it will: this pre-set callback sees every
        request, also those rclpy refuses before the on-set callback runs."""
        name = param.name
        if not self._node.has_parameter(name):
            self.refusals.refuse('parameters', Refusal(
                'undeclared', f'{name!r} is not a parameter of this node'))
            return
        d = self._node.describe_parameter(name)
        source = f'parameter {name}'
        if d.read_only:
            self.refusals.refuse(source, Refusal('read-only', 'fixed while the node runs'))
        elif not d.dynamic_typing and param.type_ == Parameter.Type.NOT_SET:
            self.refusals.refuse(source, Refusal('type', 'a declared parameter cannot be '
                                                         'unset'))
        elif not d.dynamic_typing and param.type_.value != d.type:
            self.refusals.refuse(source, Refusal('type', f'must be of type '
                                                         f'{Parameter.Type(d.type).name}, got '
                                                         f'{param.type_.name}'))
        elif name in self.specs:
            problem = self.specs[name].problem(param.value)
            if problem:
                self.refusals.refuse(source, Refusal('value', problem))

    def _validate(self, params: List[Parameter]) -> SetParametersResult:
        if self._declaring:
            return SetParametersResult(successful=True)   # checked by _declare
        changes = {}
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None and not self._node.has_parameter(p.name):
                # rclpy lets an empty name through its undeclared check (it tests the
                # names' truth): it would declare a parameter ''
                return SetParametersResult(successful=False,
                                           reason=f'{p.name!r} is not a parameter of this node')
            if spec is None:
                continue  # e.g. use_sim_time: rclpy validates its own
            try:
                changes[p.name] = spec.normalized(p.value)
            except ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
        if changes and self._on_change is not None:
            try:
                reason = self._on_change({**self.values, **changes})
            except Exception as exc:   # a value no rule foresaw must not kill the node
                reason = f'{", ".join(changes)}: cannot be used ({type(exc).__name__}: {exc})'
            if reason:
                name, _rule = _split_reason(reason, self.specs)
                self.refusals.refuse(f'parameter {name}', Refusal('rule', reason))
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _applied(self, params: List[Parameter]) -> None:
        if self._declaring:
            return
        changes = {p.name: self.specs[p.name].normalized(p.value)
                   for p in params if p.name in self.specs}
        if not changes:
            return
        self.values.update(changes)
        if self._on_applied is not None:
            self._on_applied(changes)
