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

__all__ = ["is_int", "is_real", "is_flag", "fail", "check_int", "check_real", "check_flag"]


def is_int(value: Any) -> bool:
    """An integer, Python's or NumPy's, but not a bool."""
    if type(value) is int:  # the common case, fast
        return True
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def is_real(value: Any) -> bool:
    """A finite real number, Python's or NumPy's, but not a bool."""
    return (isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
            and math.isfinite(float(value)))


def is_flag(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def fail(owner: str, name: str, value: Any, allowed: str) -> None:
    """Raise the library's ``ValueError`` for a bad argument."""
    raise ValueError(f"{owner}.{name}={value!r} is invalid: allowed {allowed}")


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
