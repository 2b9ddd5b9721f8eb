"""Argument checks shared by the cm_dynamics classes.

Every check raises ValueError naming the parameter, the rule and the offending value,
so a bad configuration is rejected before any state is touched.
"""
import math
import numbers


def real(name, value):
    """Return ``value`` as a finite float; reject bools, non-numbers, NaN and inf."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{name} must be a real number, got {value!r} ({type(value).__name__})')
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return value


def positive(name, value):
    """Finite and > 0."""
    value = real(name, value)
    if value <= 0.0:
        raise ValueError(f'{name} must be > 0, got {value!r}')
    return value


def non_negative(name, value):
    """Finite and >= 0."""
    value = real(name, value)
    if value < 0.0:
        raise ValueError(f'{name} must be >= 0, got {value!r}')
    return value


def in_range(name, value, low, high, low_open=False, high_open=False):
    """Finite and inside the interval written in the message, e.g. (0, 1]."""
    value = real(name, value)
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f'{name} must be in {interval}, got {value!r}')
    return value


def ordered_pair(name, pair):
    """A (low, high) pair of finite floats with low < high."""
    try:
        low, high = pair
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a (min, max) pair, got {pair!r}') from None
    low = real(f'{name}[0]', low)
    high = real(f'{name}[1]', high)
    if not low < high:
        raise ValueError(f'{name} must satisfy min < max, got ({low!r}, {high!r})')
    return low, high


def choice(name, value, options):
    """One of a fixed set of strings."""
    if value not in options:
        raise ValueError(f'{name} must be one of {sorted(options)}, got {value!r}')
    return value
