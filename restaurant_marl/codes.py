"""The model's named codes, defined once: table requests (M2, M9), action kinds (M4), table ticks.

``Kind`` is what the robot chooses for a table (the M4 index order); ``Tick`` is what one tick
does to a table (M8-M11): the robot's action on it, NOOP for every other table, TRAVEL while
the robot walks to it. ``tick_of`` maps one to the other by name, never by value.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Request", "Kind", "Tick", "tick_of"]


class Request(IntEnum):
    """A table's request (M2), advanced by SERVE in this order (M9); EMPTY: nobody seated."""

    EMPTY = 0
    WANT_MENU = 1
    READY_TO_ORDER = 2
    WANT_FOOD = 3
    WANT_DRINKS = 4
    WANT_BILL = 5
    CASH_READY = 6
    CASH_COLLECTED = 7
    NEEDS_CLEANING = 8


class Kind(IntEnum):
    """Per-table action kinds, in index order (M4)."""

    GOTO = 0
    SERVE = 1
    FOOD_NOT_READY = 2
    BE_BACK = 3
    ASK = 4


class Tick(IntEnum):
    """What one tick does to a table. TRAVEL: the robot is on its way here (GOTO, M11)."""

    NOOP = 0
    SERVE = 1
    FOOD_NOT_READY = 2
    BE_BACK = 3
    ASK = 4
    TRAVEL = 5


_TICK_OF_KIND = {
    Kind.GOTO: Tick.TRAVEL,
    Kind.SERVE: Tick.SERVE,
    Kind.FOOD_NOT_READY: Tick.FOOD_NOT_READY,
    Kind.BE_BACK: Tick.BE_BACK,
    Kind.ASK: Tick.ASK,
}


def tick_of(kind: Kind | None) -> Tick:
    """The tick a robot action kind gives its target table (``None``, NOOP, gives NOOP)."""
    return Tick.NOOP if kind is None else _TICK_OF_KIND[kind]
