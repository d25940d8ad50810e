"""What counts as an int, a real number or a flag at the library's boundary, and the one error form.

NumPy scalars are numbers (``np.int64(3)``, ``np.float32(0.9)``); bools are not, although
Python counts ``True`` as an int. Every refusal names the owner, the field, the value and what
is allowed, so a bad argument is found where it was given, never deep inside a step.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

__all__ = ["is_int", "is_real", "is_flag", "is_sized", "fail", "check_int", "check_real", "check_flag",
           "check_choice", "check_seed"]


def is_int(value: Any) -> bool:
    """An integer, Python's or NumPy's, but not a bool."""
    if type(value) is int:  # the common case, fast
        return True
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def is_real(value: Any) -> bool:
    """A finite real number, Python's or NumPy's, but not a bool."""
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int beyond the float range
        return False


def is_flag(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def is_sized(value: Any) -> bool:
    """A tuple, a list or an array of at least one dimension (not a string, not a 0-d array)."""
    return isinstance(value, (tuple, list)) or (isinstance(value, np.ndarray) and value.ndim >= 1)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:100] + f"... ({len(text)} characters)"


def fail(owner: str, name: str, value: Any, allowed: str) -> None:
    """Raise the library's ``ValueError`` for a bad argument."""
    raise ValueError(f"{owner}.{name}={_shown(value)} is invalid: allowed {allowed}")


def check_int(owner: str, name: str, value: Any, low: int, high: int | None = None,
              allowed: str | None = None) -> int:
    """``value`` as a Python int in ``[low, high]`` (``high=None``: no upper limit)."""
    if not is_int(value) or value < low or (high is not None and value > high):
        fail(owner, name, value, allowed or (f"an int >= {low}" if high is None else f"an int in [{low}, {high}]"))
    return int(value)


def check_real(owner: str, name: str, value: Any, low: float = -math.inf, high: float = math.inf,
               allowed: str | None = None, low_open: bool = False) -> float:
    """``value`` as a finite Python float in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    ok = is_real(value) and (value > low if low_open else value >= low) and value <= high
    if not ok:
        fail(owner, name, value, allowed or f"a number in {'(' if low_open else '['}{low}, {high}]")
    return float(value)


def check_flag(owner: str, name: str, value: Any) -> bool:
    if not is_flag(value):
        fail(owner, name, value, "True or False")
    return bool(value)


def check_seed(owner: str, seed: Any) -> int | None:
    """A generator's seed: None or an int >= 0 (NumPy's too), as a Python int (E2)."""
    return None if seed is None else check_int(owner, "seed", seed, 0, allowed="None or an int >= 0")


def check_choice(owner: str, name: str, value: Any, choices: tuple) -> Any:
    """``value`` if it is one of ``choices`` (compared only when it is of a choice's type)."""
    if not any(type(value) is type(c) and value == c for c in choices):
        fail(owner, name, value, f"one of {choices}")
    return value
