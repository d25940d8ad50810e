"""The robot's action index scheme (M4) and the illegal-action error (M15).

Index 0 is NOOP; table ``i``'s action of kind ``k`` is ``1 + i * K + k`` with
``K = config.n_kinds`` and kinds ordered GOTO, SERVE, FOOD_NOT_READY, BE_BACK
(, ASK when ``enable_ask``). The scheme is public and stable.
"""

from __future__ import annotations

import numpy as np

from .codes import Kind, Request
from .config import RestaurantConfig
from .table import REQUEST, TableModel
from .validate import is_int

__all__ = [
    "Kind", "NOOP", "IllegalActionError", "encode_action", "decode_action", "action_name",
    "action_mask", "illegal_reason", "as_action",
]

NOOP = 0


class IllegalActionError(ValueError):
    """An illegal or out-of-range action under ``illegal_action="raise"`` (M15)."""


def encode_action(config: RestaurantConfig, kind: Kind | int | None, table: int | None = None) -> int:
    """Action index of ``kind`` on ``table``; ``kind=None`` is NOOP (M4)."""
    if kind is None:
        return NOOP
    kind = Kind(kind)
    if kind >= config.n_kinds:
        raise ValueError(f"action kind {kind.name} needs enable_ask=True")
    if not is_int(table) or not 0 <= table < config.n_tables:
        raise ValueError(f"table={table!r} is invalid: allowed an int in [0, {config.n_tables - 1}]")
    return 1 + table * config.n_kinds + int(kind)


def decode_action(config: RestaurantConfig, action: int) -> tuple[Kind | None, int | None]:
    """``(kind, table)`` of an action index; ``(None, None)`` for NOOP (M4)."""
    if not is_int(action) or not 0 <= action < config.n_actions:
        raise IllegalActionError(f"action={action!r} is out of range: allowed 0 .. {config.n_actions - 1}")
    action = int(action)
    if action == NOOP:
        return None, None
    table, kind = divmod(action - 1, config.n_kinds)
    return Kind(kind), table


def action_name(config: RestaurantConfig, action: int) -> str:
    """A readable name such as ``"SERVE(2)"`` or ``"NOOP"``."""
    kind, table = decode_action(config, action)
    return "NOOP" if kind is None else f"{kind.name}({table})"


def action_mask(config: RestaurantConfig, robot, observations, model: TableModel | None = None) -> np.ndarray:
    """The legal actions (M5) as an ``np.int8`` vector of length ``n_actions``.

    Pass the caller's ``TableModel`` to reuse its per-table legality cache.
    """
    model = model or TableModel(config)
    robot = tuple(robot)
    row = [True]
    for obs, cell in zip(observations, config.table_positions):
        row.extend(model.legal_kinds(obs, robot == cell))
    return np.array(row, dtype=np.int8)


def as_action(action) -> int | None:
    """``action`` as an int: Python's, NumPy's, or a 0-d integer array (what ``Discrete.contains``
    accepts and single-env predictors return); None for anything else."""
    if is_int(action):
        return int(action)
    if isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer):
        return int(action)
    return None


def illegal_reason(config: RestaurantConfig, robot, observations, action,
                   model: TableModel | None = None) -> str | None:
    """Why ``action`` is illegal here (M5, M15), or ``None`` when it is legal."""
    given, action = action, as_action(action)
    if action is None:
        return f"action {given!r} is not an int"
    if not 0 <= action < config.n_actions:
        return f"action {action} is out of range 0 .. {config.n_actions - 1}"
    if action == NOOP:
        return None
    table, kind = divmod(action - 1, config.n_kinds)
    here = tuple(robot) == config.table_positions[table]
    legal = (model.legal_kinds(observations[table], here)[kind] if model is not None
             else TableModel.legal(observations[table], kind, here))
    if legal:
        return None
    kind, obs = Kind(kind), observations[table]
    if kind == Kind.GOTO:
        return "the robot is already at that table" if here else "the table is empty"
    if not here:
        return f"the robot is at {tuple(robot)}, not at table {table}'s cell {config.table_positions[table]}"
    if kind == Kind.SERVE:
        return (f"request {Request(obs[REQUEST]).name} cannot be served now "
                "(M9: WANT_FOOD needs cook 2, WANT_BILL needs food 3 and water 3)")
    if kind == Kind.FOOD_NOT_READY:
        return "FOOD_NOT_READY needs request WANT_FOOD and cook < 2"
    return f"{kind.name} needs a raised hand (hand = 1)"


def raise_illegal(config: RestaurantConfig, action, reason: str, mask: np.ndarray) -> None:
    """Raise the M15 error: the action, the reason and the legal actions."""
    name = action_name(config, action) if is_int(action) and 0 <= action < config.n_actions else repr(action)
    legal = ", ".join(f"{a}={action_name(config, a)}" for a in np.flatnonzero(mask))
    raise IllegalActionError(f"illegal action {name}: {reason}. Legal actions: {legal}")
