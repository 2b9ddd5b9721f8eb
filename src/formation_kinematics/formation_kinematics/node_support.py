"""What every event-driven node of the formation stack shares (rclpy side, kept small).

- Declared parameters with descriptors, ranges and a validation callback that rejects a bad
  value with a reason naming the parameter and the rule; an integer sent for a double
  parameter (what a person typing ``5`` sends) is accepted as that double.
- Stamps as exact integer nanoseconds, and a pairer that matches inputs by stamp so that a
  node answers the inputs stamped t_k with exactly one output stamped t_k.
- ``run_node``: a ``main()`` that exits 0 on Ctrl-C, SIGTERM and external shutdown, and
  non-zero with a readable message when the node's configuration is invalid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# State and command topics: reliable, keep-last 10 (docs/interfaces.md). Outputs are
# published transient-local, so a listener that matches a moment late (a recorder, a
# monitor under load) still gets the first messages; subscriptions stay volatile, which
# matches both kinds of publisher.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE)
# Deep writer history: with keep-last, a reliable writer drops samples a slow reader
# (the recorder on a loaded machine) has not acknowledged once its history is full.
OUTPUT_DEPTH = 100
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=OUTPUT_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


class ConfigurationError(ValueError):
    """A node's parameters are invalid at start-up: the message names the parameter."""


# --------------------------------------------------------------------------- stamps
def stamp_to_ns(stamp: TimeMsg) -> int:
    """Exact stamp in integer nanoseconds (no float rounding)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> TimeMsg:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nanosec)


class StampPairer:
    """Matches messages of several inputs by header stamp.

    ``add(input, stamp_ns, msg)`` returns a dict {input: msg} once every input has a
    message with that stamp, exactly once per stamp; stamps at or before the last
    completed one are ignored (duplicates, re-publications, late arrivals), and partial
    sets older than a completed stamp are dropped.
    """

    def __init__(self, inputs: Sequence[str]):
        self._inputs = tuple(inputs)
        self._pending: Dict[int, Dict[str, Any]] = {}
        self.last_completed_ns: Optional[int] = None

    def add(self, name: str, stamp_ns: int, msg: Any) -> Optional[Dict[str, Any]]:
        if name not in self._inputs:
            raise KeyError(f'unknown input {name!r}; inputs are {self._inputs}')
        if self.last_completed_ns is not None and stamp_ns <= self.last_completed_ns:
            return None
        slot = self._pending.setdefault(stamp_ns, {})
        slot[name] = msg
        if len(slot) < len(self._inputs):
            if len(self._pending) > 100:  # an input stopped: do not grow without bound
                del self._pending[min(self._pending)]
            return None
        self.last_completed_ns = stamp_ns
        for old in [s for s in self._pending if s <= stamp_ns]:
            del self._pending[old]
        return slot

    def reset(self) -> None:
        self._pending.clear()
        self.last_completed_ns = None


def all_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


# ----------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter: default, description, and the rule its values obey."""

    name: str
    default: Any
    description: str
    range: Optional[Tuple[float, float]] = None     # inclusive bounds for numbers
    choices: Optional[Tuple[str, ...]] = None       # allowed values for strings
    read_only: bool = False
    check: Optional[Callable[[Any], Optional[str]]] = field(default=None, compare=False)
    # ``check(value)`` returns None when fine, or the reason the value is refused.

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        d = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.range is not None and isinstance(self.default, float):
            d.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        elif self.range is not None and isinstance(self.default, int) \
                and not isinstance(self.default, bool):
            d.integer_range = [IntegerRange(
                from_value=int(self.range[0]), to_value=int(self.range[1]), step=1)]
        return d

    def problem(self, value: Any) -> Optional[str]:
        """Why ``value`` is not acceptable for this parameter, or None."""
        if isinstance(self.default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{self.name} must be a number, got {value!r}'
            if not math.isfinite(value):
                return f'{self.name} must be a finite number, got {value!r}'
            if self.range is not None and not self.range[0] <= value <= self.range[1]:
                return (f'{self.name} must be in [{self.range[0]:g}, {self.range[1]:g}], '
                        f'got {value:g}')
        elif isinstance(self.default, list) and self.default \
                and isinstance(self.default[0], float):
            if any(not math.isfinite(v) for v in value):
                return f'{self.name} must hold finite numbers, got {list(value)!r}'
        if self.choices is not None and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}; got {value!r}"
        if self.check is not None:
            return self.check(value)
        return None


def _coerce_integers(specs: Dict[str, ParameterSpec], params: List[Parameter]) -> List[Parameter]:
    """Turn an INTEGER sent for a DOUBLE (or double array) parameter into that double."""
    out = []
    for p in params:
        spec = specs.get(p.name)
        if spec is not None and isinstance(spec.default, float) \
                and p.type_ == Parameter.Type.INTEGER:
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        elif spec is not None and isinstance(spec.default, list) and spec.default \
                and isinstance(spec.default[0], float) \
                and p.type_ == Parameter.Type.INTEGER_ARRAY:
            p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
        out.append(p)
    return out


class DeclaredParameters:
    """Declares a node's parameters from specs and guards every later change.

    ``on_change(changes: dict) -> Optional[str]`` is the node's own cross-parameter check
    (called with the whole atomic set of new values, the others at their current value);
    it returns the reason for refusing, or None. Accepted values are applied by
    ``on_applied(changes)`` after rclpy has stored them.
    """

    def __init__(self, node, specs: Iterable[ParameterSpec],
                 on_change: Optional[Callable[[Dict[str, Any]], Optional[str]]] = None,
                 on_applied: Optional[Callable[[Dict[str, Any]], None]] = None):
        self._node = node
        self.specs: Dict[str, ParameterSpec] = {}
        self._on_change = on_change
        self._on_applied = on_applied
        self.values: Dict[str, Any] = {}
        self.extend(specs)
        node.add_pre_set_parameters_callback(lambda ps: _coerce_integers(self.specs, ps))
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    def extend(self, specs: Iterable[ParameterSpec]) -> None:
        """Declare more parameters (e.g. ones whose set depends on a declared value)."""
        specs = list(specs)
        for spec in specs:
            self.specs[spec.name] = spec
            self.values[spec.name] = self._declare(spec)
        problems = [p for p in (s.problem(self.values[s.name]) for s in specs) if p]
        if not problems and self._on_change is not None:
            reason = self._on_change(dict(self.values))
            if reason:
                problems.append(reason)
        if problems:
            raise ConfigurationError('; '.join(problems))

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _declare(self, spec: ParameterSpec) -> Any:
        try:
            return self._node.declare_parameter(spec.name, spec.default,
                                                spec.descriptor()).value
        except InvalidParameterTypeException as exc:
            # A params file or -p gave 5 for a double: rclpy refuses at declaration,
            # before any callback runs, so convert the override here.
            override = self._node._parameter_overrides.get(spec.name)  # no public getter
            if override is not None and isinstance(spec.default, float) \
                    and isinstance(override.value, int) and not isinstance(override.value, bool):
                value = float(override.value)
                self._node.declare_parameter(spec.name, value, spec.descriptor(),
                                             ignore_override=True)
                return value
            raise ConfigurationError(f'{spec.name}: {exc}') from exc
        except InvalidParameterValueException as exc:
            raise ConfigurationError(f'{spec.name}: {exc}') from exc

    def _validate(self, params: List[Parameter]) -> SetParametersResult:
        changes = {}
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None:
                continue  # e.g. use_sim_time: rclpy validates its own
            reason = spec.problem(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            changes[p.name] = p.value
        if changes and self._on_change is not None:
            reason = self._on_change({**self.values, **changes})
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _applied(self, params: List[Parameter]) -> None:
        changes = {p.name: p.value for p in params if p.name in self.specs}
        if not changes:
            return
        self.values.update(changes)
        if self._on_applied is not None:
            self._on_applied(changes)


# ------------------------------------------------------------------------------ main
def run_node(node_factory: Callable[[], Any], args: Optional[List[str]] = None) -> int:
    """Spin one node until Ctrl-C, SIGTERM or external shutdown; return the exit code.

    A ConfigurationError raised while constructing the node is logged as one readable
    line and gives exit code 2, so a launch script can report what is wrong. A signal that
    arrives while the node is still being built is a clean stop too (exit 0).
    """
    rclpy.init(args=args)
    executor = SingleThreadedExecutor()
    node = None
    code = 0
    try:
        node = node_factory()
        executor.add_node(node)
        executor.spin()
    except ConfigurationError as exc:
        rclpy.logging.get_logger('config').error(f'invalid configuration: {exc}')
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # rclpy's signal handler shut the context down mid-construction: a clean stop.
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
