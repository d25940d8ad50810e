"""optimal: the exact optimum of the whole episode, where it can be had; the quality yardstick.

Without ASK and arrivals the belief follows the actions deterministically (B3): an episode is a
deterministic search over action sequences with expected rewards, to ``max_ticks``. This is
MTP's exact branch and bound (:mod:`policies.mtp`, its gain bounds as the admissible
heuristic) with the target and the depth both the episode's remaining ticks. One search serves
the whole episode: each decision expands the node the previous one led to, and the memo of the
first decision's search already holds most of what it needs. Configs it cannot solve are
refused at construction: ASK readings and arrivals branch the belief, and ``max_ticks`` beyond
``max_target`` (100, as for every exact search) recurses too deep. Within that it is exact but
may not finish: docs/planners.md reports for which N and ticks it does. docs/planners.md reports for which N it finishes.
"""

from __future__ import annotations

from restaurant_marl import NOOP, BeliefState
from restaurant_marl.validate import check_int, fail

from .base import MAX_HORIZON, best_action
from .mtp import GainSearch, MTPPlanner

__all__ = ["OptimalPlanner"]

Node = tuple[int, tuple[int, int], dict]


class OptimalPlanner(MTPPlanner):
    """The optimal policy of M7 over the rest of the episode (module docstring); no time budget.
    ``plan(belief, horizon)`` is MTP's exact plan over ``horizon`` ticks (up to ``max_target``)."""

    name = "optimal"
    max_target = MAX_HORIZON  # ticks: the search recurses a few frames per decision, like every exact search

    def __init__(self, config, discount: float = 0.95, relax_cap: int = 6, seed: int | None = None) -> None:
        if config.enable_ask:
            fail(self.name, "config.enable_ask", True, "False: ASK readings branch the belief, so the episode is "
                 "no longer one deterministic search (use mtp-adaptive)")
        if config.arrival_prob > 0:
            fail(self.name, "config.arrival_prob", config.arrival_prob, "0: arrivals branch the belief, so the "
                 "episode is no longer one deterministic search (use mtp-adaptive)")
        if config.max_ticks > self.max_target:
            fail(self.name, "config.max_ticks", config.max_ticks, f"at most {self.max_target}: the exact search "
                 "recurses once per decision")
        super().__init__(config, config.max_ticks, discount, None, relax_cap, seed)

    def _check_horizon(self, horizon, name: str = "horizon") -> int:
        return check_int(self.name, name, horizon, 1, self.max_target, f"an int in [1, {self.max_target}] (ticks)")

    @classmethod
    def default_horizon_for(cls, config) -> int:
        return config.max_ticks

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._episode: tuple[GainSearch, Node, BeliefState] | None = None

    def act_belief(self, belief: BeliefState) -> int:
        """The optimal action to the episode's end, continuing the episode's search when the
        belief is the one it predicted (always, but for a belief built by hand)."""
        left = max(1, self.config.max_ticks - self.tracker.tick)
        if self._episode is None or self._episode[2] != belief:
            search = GainSearch(self, belief, target=left, depth=left, tables=self.tables)
            self._episode = (search, (0, belief.robot, {}), belief)
        search, (tick, robot, touched), _ = self._episode
        exact, _, _ = search._expand(tick, robot, touched, root=True)
        if not exact:  # no action fits in what is left of the episode
            return NOOP
        action = best_action(exact)
        child = search.move(tick, robot, touched, action).children[0]
        node = (tick + self.layout.duration(robot, action), child.robot, child.touched)
        tables = tuple(search.bounds.belief(i, node[0], child.touched) for i in range(self.config.n_tables))
        self._episode = (search, node, BeliefState(child.robot, tables))
        return action
