"""RestaurantConfig: spec defaults, derived fields, layouts, and refusal of bad values."""

import dataclasses

import pytest

from restaurant_marl import RestaurantConfig
from restaurant_marl.config import spread_layout


def test_defaults_match_the_spec_table(default_config):
    c = default_config
    assert (c.n_tables, c.grid, c.robot_start, c.sat_max) == (3, (11, 11), (0, 0), 5)
    assert c.table_positions == ((2, 3), (8, 2), (5, 9))
    assert c.time_max == 15 and c.max_ticks == 180
    assert c.initial_satisfaction == 5
    assert c.initial_sat_distribution == (0, 0, 0, 0, 0, 1)
    assert (c.p_up_very_unsatisfied, c.p_up) == (0.3, 0.6)
    assert c.penalty_bases == (2.0, 1.7, 1.4) and c.penalty_time_cap == 10
    assert not c.goto_accrues_wait_penalty and not c.enable_ask and c.arrival_prob == 0.0
    assert c.ask_accuracy == 0.8 and c.illegal_action == "raise" and c.illegal_reward == -10.0


def test_n_actions_follows_M4():
    assert RestaurantConfig().n_actions == 1 + 3 * 4
    assert RestaurantConfig(enable_ask=True).n_actions == 1 + 3 * 5
    assert RestaurantConfig(n_tables=7).n_actions == 29


def test_derived_defaults_follow_n_tables_and_sat_max():
    c = RestaurantConfig(n_tables=4, sat_max=3)
    assert c.time_max == 12 and c.max_ticks == 144 and c.initial_satisfaction == 3


def test_config_is_immutable_and_hashable(default_config):
    with pytest.raises(dataclasses.FrozenInstanceError):
        default_config.n_tables = 4
    assert hash(default_config) == hash(RestaurantConfig())


@pytest.mark.parametrize("n", [1, 2, 4, 10, 50, 120])
def test_spread_layout_is_distinct_in_grid_and_deterministic(n):
    c = RestaurantConfig(n_tables=n)
    cells = c.table_positions
    assert len(cells) == n == len(set(cells))
    assert all(0 <= x < 11 and 0 <= y < 11 for x, y in cells)
    assert (0, 0) not in cells
    assert cells == spread_layout(n, (11, 11), (0, 0))


def test_replace_rederives_defaults_but_keeps_explicit_values():
    c = RestaurantConfig().replace(n_tables=4)
    assert c.time_max == 20 and len(c.table_positions) == 4
    explicit = RestaurantConfig(time_max=7).replace(n_tables=2)
    assert explicit.time_max == 7


def test_from_mapping_accepts_lists_and_refuses_unknown_keys():
    c = RestaurantConfig.from_mapping({"n_tables": 2, "table_positions": [[1, 1], [3, 3]]})
    assert c.table_positions == ((1, 1), (3, 3))
    with pytest.raises(ValueError, match="n_table.*valid fields"):
        RestaurantConfig.from_mapping({"n_table": 2})


BAD = [
    ("n_tables", 0), ("n_tables", 121), ("n_tables", 2.5), ("n_tables", True),
    ("grid", (0, 5)), ("grid", (1, 1)), ("grid", "11x11"),
    ("robot_start", (11, 0)), ("robot_start", (-1, 0)),
    ("table_positions", ((1, 1), (1, 1), (2, 2))), ("table_positions", ((1, 1),)),
    ("table_positions", ((0, 0), (1, 1), (2, 2))), ("table_positions", ((1, 1), (2, 2), (20, 2))),
    ("sat_max", 0), ("time_max", 0), ("time_max", 1.5),
    ("initial_satisfaction", 6), ("initial_satisfaction", (0.5, 0.5)),
    ("initial_satisfaction", (0.5, 0.6, 0, 0, 0, 0)), ("initial_satisfaction", (-0.1, 1.1, 0, 0, 0, 0)),
    ("p_up_very_unsatisfied", 1.5), ("p_up", -0.1), ("p_up", float("nan")),
    ("penalty_bases", ()), ("penalty_bases", (2.0, -1.0, 1.0)),
    ("penalty_time_cap", -1), ("goto_accrues_wait_penalty", 1), ("enable_ask", "yes"),
    ("ask_accuracy", 2.0), ("arrival_prob", -0.5), ("max_ticks", 0),
    ("illegal_action", "ignore"), ("illegal_reward", float("inf")), ("level_drop", "twice"),
]


@pytest.mark.parametrize("field,value", BAD, ids=[f"{f}={v!r}" for f, v in BAD])
def test_bad_config_is_refused_with_the_field_named(field, value):
    with pytest.raises(ValueError) as err:
        RestaurantConfig(**{field: value})
    message = str(err.value)
    assert f"RestaurantConfig.{field}=" in message and "allowed" in message


def test_time_max_one_needs_level_drop_each():
    with pytest.raises(ValueError, match="time_max"):
        RestaurantConfig(n_tables=1, sat_max=1)
    assert RestaurantConfig(n_tables=1, sat_max=1, level_drop="each").time_max == 1


def test_probability_vector_initial_satisfaction_is_normalised():
    c = RestaurantConfig(initial_satisfaction=(0, 0, 0, 0.5, 0.25, 0.25))
    assert c.initial_sat_distribution == (0.0, 0.0, 0.0, 0.5, 0.25, 0.25)
