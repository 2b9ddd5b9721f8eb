"""Input checks shared by the kinematics modules.

Wrong types raise TypeError, wrong values raise ValueError; every message names the
argument, the rule and the offending value, so a node can pass it on as a reject reason.
"""
from __future__ import annotations

import math
import numbers

import numpy as np


def real_float(name: str, value) -> float:
    """``value`` as a float; it must be a real number (not bool; 0-d arrays are fine)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f'{name} must be a real number, got {type(value).__name__} {value!r}')
    return float(value)


def finite_float(name: str, value) -> float:
    """``value`` as a float; it must be a real number and finite."""
    value = real_float(name, value)
    if not math.isfinite(value):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    return value


def positive_float(name: str, value) -> float:
    """``value`` as a float; it must be finite and > 0."""
    value = real_float(name, value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return value


def finite_array(name: str, value, shape=None) -> np.ndarray:
    """``value`` as a float array, all entries finite, of ``shape`` if given."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f'{name} must be numeric (array-like of numbers), got '
                        f'{type(value).__name__} {value!r}') from None
    if shape is not None and array.shape != tuple(shape):
        raise ValueError(f'{name} must have shape {tuple(shape)}, got shape {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be finite (no NaN or inf), got {value!r}')
    return array
