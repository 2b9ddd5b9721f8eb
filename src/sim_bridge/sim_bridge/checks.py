"""Input checks shared by the plant's modules: a bad value raises ValueError naming it."""
import math
import numbers


def finite_real(value, what: str) -> float:
    """A finite float from ``value``, or ValueError naming ``what`` and the rule."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{what} must be a real number, got {value!r}')
    result = float(value)
    if not math.isfinite(result):
        raise ValueError(f'{what} must be finite, got {value!r}')
    return result
