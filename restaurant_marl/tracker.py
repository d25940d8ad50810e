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
    """Exact joint belief of the robot, updated from its own action and observation; ``tick``
    counts the ticks its actions have taken (M6), as the coordinator's clock does."""

    def __init__(self, config: RestaurantConfig, model: BeliefModel | None = None) -> None:
        self.config = config
        self.model = model or BeliefModel(config)
        self.reset()

    def reset(self) -> BeliefState:
        self.belief = self.model.initial_belief()
        self.tick = 0
        return self.belief

    def is_start(self, vector: Sequence[int]) -> bool:
        """Whether the robot's observation vector is an episode's first: the robot at its start,
        every table a new party (M3), no ASK reading."""
        robot, tables, readings = parse_robot_observation(self.config, vector)
        start = self.model.initial_belief()
        return (robot == start.robot and all(z < 0 for z in readings)
                and all(tuple(o) == tb.obs for o, tb in zip(tables, start.tables)))

    def update(self, action: int, robot: tuple[int, int], observations: Sequence[tuple[int, ...]],
               reading: int = -1) -> BeliefState:
        """The successor consistent with the observation (``BeliefModel.filter``); ``ValueError`` if none is."""
        belief = self.model.filter(self.belief, action, robot, observations, reading)
        self.tick += self.model.duration(self.belief, action)
        self.belief = belief
        return self.belief

    def update_from_vector(self, action: int, vector: Sequence[int]) -> BeliefState:
        """Update from the env's robot observation vector."""
        robot, tables, readings = parse_robot_observation(self.config, vector)
        reading = next((z for z in readings if z >= 0), -1)
        return self.update(action, robot, tables, reading)
