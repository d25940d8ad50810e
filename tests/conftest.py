"""Shared fixtures: small configs the rule tests replay exactly."""

import os

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # render_mode="human" without a screen
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from restaurant_marl import RestaurantConfig


@pytest.fixture
def default_config() -> RestaurantConfig:
    return RestaurantConfig()


@pytest.fixture
def one_table() -> RestaurantConfig:
    """N = 1 at (3, 4): time_max = 5 (odd), a 2-tick GOTO of distance 7 from the door."""
    return RestaurantConfig(n_tables=1, table_positions=((3, 4),))


@pytest.fixture
def registry():
    """A test's registrations are undone after it: REGISTRY is the package's one dict."""
    import policies

    saved = dict(policies.REGISTRY)
    yield policies.REGISTRY
    policies.REGISTRY.clear()
    policies.REGISTRY.update(saved)
