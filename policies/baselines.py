"""Baselines: uniformly random, first-come-first-served (the paper's foil), and greedy."""

from __future__ import annotations

import numpy as np

from restaurant_marl import NOOP, BeliefState, Kind, Request, encode_action
from restaurant_marl.table import REQUEST, TQ, is_waiting
from restaurant_marl.validate import check_real

from .base import Policy, best_action, discounted

__all__ = ["RandomPolicy", "FCFSPolicy", "GreedyPolicy"]


class RandomPolicy(Policy):
    """Uniform over the legal actions (M5), from a seeded generator."""

    name = "random"

    def act_belief(self, belief: BeliefState) -> int:
        legal = np.flatnonzero(self.model.action_mask(belief))
        return int(legal[self.rng.integers(len(legal))])


class FCFSPolicy(Policy):
    """First come, first served: attend the pending table that has waited longest.

    Pending: waiting (hand up, not eating or drinking) or needing cleaning. Walk there; serve
    if the request can be served, else the communication action that fits (FOOD_NOT_READY,
    then BE_BACK); NOOP when nothing is pending. Ties go to the lowest table index.
    """

    name = "fcfs"

    def act_belief(self, belief: BeliefState) -> int:
        cfg = self.config
        pending = [(tb.obs[TQ], -i) for i, tb in enumerate(belief.tables)
                   if is_waiting(tb.obs) or tb.obs[REQUEST] == Request.NEEDS_CLEANING]
        if not pending:
            return NOOP
        table = -max(pending)[1]
        mask = self.model.action_mask(belief)
        if belief.robot != cfg.table_positions[table]:
            return encode_action(cfg, Kind.GOTO, table)
        for kind in (Kind.SERVE, Kind.FOOD_NOT_READY, Kind.BE_BACK):
            action = encode_action(cfg, kind, table)
            if mask[action]:
                return action
        return NOOP


class GreedyPolicy(Policy):
    """The action with the best expected discounted reward of the next decision alone (M7)."""

    name = "greedy"

    def __init__(self, config, discount: float = 0.95, seed: int | None = None) -> None:
        self.discount = check_real(self.name, "discount", discount, 0.0, 1.0, "a number in (0, 1]", low_open=True)
        super().__init__(config, seed)

    def act_belief(self, belief: BeliefState) -> int:
        q = {}
        for a in self.model.legal_actions(belief):
            rewards = self.model.step(belief, a).tick_rewards
            q[a] = discounted(rewards, self.discount)
        return best_action(q)
