"""Argument checks used by every package's math.

One convention: a bad value raises ``ValueError`` whose message names the argument, the
rule and the offending value, so a node can pass it on as a refusal reason. A value of
the wrong type raises ``WrongTypeError``, which is a ``ValueError`` and a ``TypeError``.
"""
from __future__ import annotations

import math
import numbers

import numpy as np


class WrongTypeError(ValueError, TypeError):
    """A value of the wrong type (a string where a number belongs, a bool, None)."""


def real_float(name: str, value) -> float:
    """``value`` as a float; it must be a real number (not bool; 0-d arrays are fine)."""
    if type(value) is float:      # the common case, checked first: it runs every period
        return value
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise WrongTypeError(f'{name} must be a real number, got '
                             f'{type(value).__name__} {value!r}')
    return float(value)


def finite_float(name: str, value) -> float:
    """``value`` as a float; it must be a real number and finite."""
    if type(value) is not float:
        value = real_float(name, value)
    if not math.isfinite(value):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    return value


def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high] (a scalar np.clip, without numpy's overhead;
    the same result for finite numbers)."""
    return min(max(value, low), high)


def positive_float(name: str, value) -> float:
    """``value`` as a float; it must be finite and > 0."""
    value = real_float(name, value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return value


def non_negative_float(name: str, value) -> float:
    """``value`` as a float; it must be finite and >= 0."""
    value = finite_float(name, value)
    if value < 0.0:
        raise ValueError(f'{name} must be >= 0, got {value!r}')
    return value


def float_in_range(name: str, value, low: float, high: float,
                   low_open: bool = False, high_open: bool = False) -> float:
    """Finite and inside the interval written in the message, e.g. (0, 1]."""
    value = finite_float(name, value)
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f'{name} must be in {interval}, got {value!r}')
    return value


def ordered_pair(name: str, pair) -> tuple:
    """A (low, high) pair of finite floats with low < high."""
    try:
        low, high = pair
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a (min, max) pair, got {pair!r}') from None
    low = finite_float(f'{name}[0]', low)
    high = finite_float(f'{name}[1]', high)
    if not low < high:
        raise ValueError(f'{name} must satisfy min < max, got ({low!r}, {high!r})')
    return low, high


def float_pair(name: str, value) -> tuple:
    """Two finite floats, e.g. an (x, y) point [m]."""
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f'{name} must be a pair of numbers, got {value!r}') from None
    if len(items) != 2:
        raise ValueError(f'{name} must be a pair of numbers, got {value!r}')
    return tuple(finite_float(f'{name}[{i}]', v) for i, v in enumerate(items))


def one_of(name: str, value, options):
    """One of a fixed set of values (strings, usually)."""
    if value not in options:
        raise ValueError(f'{name} must be one of {sorted(options)}, got {value!r}')
    return value


def finite_array(name: str, value, shape=None) -> np.ndarray:
    """``value`` as a float array, all entries finite, of ``shape`` if given."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise WrongTypeError(f'{name} must be numeric (array-like of numbers), got '
                             f'{type(value).__name__} {value!r}') from None
    if shape is not None and array.shape != tuple(shape):
        raise ValueError(f'{name} must have shape {tuple(shape)}, got shape {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be finite (no NaN or inf), got {value!r}')
    return array


def all_finite(*values: float) -> bool:
    """True if every value is a finite number (a message field check)."""
    return all(math.isfinite(v) for v in values)
