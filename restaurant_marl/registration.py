"""Registers ``restaurant_marl/WaitingTables-v0`` with Gymnasium (robot env) and PettingZoo (AEC, parallel)."""

from __future__ import annotations

ENV_ID = "restaurant_marl/WaitingTables-v0"


def register_envs() -> None:
    """Idempotent: importing the package twice registers once."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="restaurant_marl.gym_env:RobotEnv",
                           vector_entry_point="restaurant_marl.vector:WaitingTablesVectorEnv")
    try:
        import pettingzoo
        from pettingzoo import aec_registry, parallel_registry
    except ImportError:  # PettingZoo without a registry (< 1.27): env() still works
        return
    if ENV_ID not in aec_registry:
        pettingzoo.register("aec", ENV_ID, entry_point="restaurant_marl.aec_env:env")
    if ENV_ID not in parallel_registry:
        pettingzoo.register("parallel", ENV_ID, entry_point="restaurant_marl.parallel_env:parallel_env")
