"""The robot's own belief filter: exact beliefs from its actions and observations alone (B1, M12).

A real robot has no coordinator to ask; it starts from the initial belief and, after each
action, keeps the successor of :meth:`BeliefModel.step` that matches what it observed (every
table's observed variables, its cell, the ASK reading). Policies use it to plan from the
observations an env hands them.
"""

from __future__ import annotations

from typing import Sequence

from .belief import BeliefModel, BeliefState
from .config import RestaurantConfig
from .observation import parse_robot_observation

__all__ = ["BeliefTracker"]


class BeliefTracker:
    """Exact joint belief of the robot, updated from its own action and observation."""

    def __init__(self, config: RestaurantConfig, model: BeliefModel | None = None) -> None:
        self.config = config
        self.model = model or BeliefModel(config)
        self.reset()

    def reset(self) -> BeliefState:
        self.belief = self.model.initial_belief()
        return self.belief

    def update(self, action: int, robot: tuple[int, int], observations: Sequence[tuple[int, ...]],
               reading: int = -1) -> BeliefState:
        """The successor consistent with the observation; ``ValueError`` if none is."""
        step = self.model.step(self.belief, action)
        observed = tuple(tuple(o) for o in observations)
        for _, z, nxt in step.outcomes:
            if z == reading and nxt.robot == tuple(robot) and all(
                    tb.obs == o for tb, o in zip(nxt.tables, observed)):
                self.belief = nxt
                return nxt
        raise ValueError(f"observation after action {action} matches no successor of the belief: "
                         f"robot {robot}, tables {observed}, reading {reading}")

    def update_from_vector(self, action: int, vector: Sequence[int]) -> BeliefState:
        """Update from the env's robot observation vector."""
        robot, tables, readings = parse_robot_observation(self.config, vector)
        reading = next((z for z in readings if z >= 0), -1)
        return self.update(action, robot, tables, reading)
