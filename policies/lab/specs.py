"""Policy specs: ``name[:key=value[:key=value...]]``, a policy with its own parameters.

``mtp:horizon=6`` is MTP planning 6 ticks ahead. A value is read by ``ast.literal_eval`` when it
is a number, ``True``/``False``, ``None`` or a quoted string, and taken as a plain string
otherwise; values cannot hold ``:`` or ``,`` (the separators). The spec's text, as given, labels
its results everywhere, so two specs of one policy are two rows.
"""

from __future__ import annotations

import ast
from typing import Any, NamedTuple

__all__ = ["PolicySpec", "parse_spec", "parse_specs"]

_SCALARS = (bool, int, float, str, type(None))


class PolicySpec(NamedTuple):
    """A parsed spec: ``label`` its text (the results' key), ``name`` the policy's registered name,
    ``params`` its own keyword arguments in the order given."""

    label: str
    name: str
    params: tuple[tuple[str, Any], ...] = ()


def parse_spec(text: str) -> PolicySpec:
    """One spec; a malformed one is a ``ValueError`` naming it."""
    label = text.strip()
    name, *items = (part.strip() for part in label.split(":"))
    if not name:
        raise ValueError(f"policy spec {label!r} has an empty name")
    params: dict[str, Any] = {}
    for item in items:
        key, equals, value = (part.strip() for part in item.partition("="))
        if equals and key.isidentifier() and not value:
            raise ValueError(f"policy spec {label!r}: {key}= has no value")
        if not equals or not key.isidentifier():
            raise ValueError(f"policy spec {label!r}: {item!r} is not key=value (a parameter name, '=', a value)")
        if key in params:
            raise ValueError(f"policy spec {label!r} gives {key} more than once")
        params[key] = _value(label, key, value)
    return PolicySpec(label, name, tuple(params.items()))


def _value(label: str, key: str, text: str) -> Any:
    """``text`` as a Python scalar when it reads as one, else the string itself."""
    try:
        value = ast.literal_eval(text)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return text
    if not isinstance(value, _SCALARS):
        raise ValueError(f"policy spec {label!r}: {key}={text} is not a number, True/False, None or a string")
    return value


def parse_specs(text: str) -> list[PolicySpec]:
    """Comma-separated specs, each once: an empty one or a repeat is a typo, not a request. Specs
    that differ only in spacing or in their parameters' order are repeats too."""
    items = text.split(",")
    if not any(item.strip() for item in items):
        raise ValueError("--policies needs at least one name")
    if any(not item.strip() for item in items):
        raise ValueError(f"--policies {text!r} has an empty name (two commas, or one at an end)")
    specs = [parse_spec(item) for item in items]
    seen: dict[tuple, str] = {}
    for spec in specs:
        key = (spec.name, tuple(sorted((k, repr(v)) for k, v in spec.params)))
        if key in seen:
            same = spec.label if seen[key] == spec.label else f"{seen[key]} and {spec.label}"
            raise ValueError(f"--policies {text!r} names {same} more than once")
        seen[key] = spec.label
    return specs
