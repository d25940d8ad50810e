"""RestaurantConfig: spec defaults, derived fields, layouts, and refusal of bad values."""

import dataclasses

import numpy as np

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
def test_V1_bad_config_is_refused_with_the_field_named(field, value):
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


# -- hardening: sizes, overflow, NumPy scalars ------------------------------------------------
def _listed_spread_layout(n, grid, start):
    """The layout by listing every free cell (the definition), for small grids only."""
    width, height = grid
    free = [(x, y) for y in range(height) for x in range(width) if (x, y) != start]
    return tuple(free[((2 * k + 1) * len(free)) // (2 * n)] for k in range(n))


@pytest.mark.parametrize("grid,start", [((11, 11), (0, 0)), ((3, 7), (2, 6)), ((5, 4), (1, 2)), ((1, 9), (0, 4))])
def test_spread_layout_equals_the_listing_definition(grid, start):
    for n in range(1, grid[0] * grid[1]):
        assert spread_layout(n, grid, start) == _listed_spread_layout(n, grid, start)


def test_V1_a_huge_grid_costs_only_what_the_tables_use():
    c = RestaurantConfig(grid=(100_000, 100_000), n_tables=4)  # listing the cells would take 10^10 tuples
    assert len(c.table_positions) == 4 and c.dist_max == 199_998
    assert c.table_positions == spread_layout(4, (100_000, 100_000), (0, 0))


@pytest.mark.parametrize("field,value,allowed", [
    ("sat_max", 20_000, r"\[1, 1000\]"),
    ("n_tables", 20_000, "at most 10000"),
    ("grid", (2**31, 2), "2147483647"),
    ("time_max", 3_000_000_000, r"\[1, 2147483647\]"),
    ("time_max", 3e9, "an int"),
    ("max_ticks", 2**63, "2\\*\\*62"),
])
def test_V1_sizes_beyond_the_spaces_or_memory_are_refused(field, value, allowed):
    with pytest.raises(ValueError, match=rf"RestaurantConfig\.{field}=.*allowed.*{allowed}"):
        RestaurantConfig(**{field: value})


def test_V1_largest_sat_max_builds_tables_linear_in_sat_max():
    from restaurant_marl import Coordinator, TableModel
    cfg = RestaurantConfig(sat_max=1000, enable_ask=True)
    model = TableModel(cfg)
    assert all(len(model.readings(s)) <= 3 for s in range(1001))  # M13: at most three readings
    c = Coordinator(cfg, seed=0)
    for _ in range(5):
        r = c.step(0)
    assert c.belief(0).sum() == pytest.approx(1.0) and np.isfinite(r.reward)


@pytest.mark.parametrize("fields,named", [
    ({"penalty_bases": (1e300, 1.7, 1.4)}, "penalty_bases"),
    ({"time_max": 2000, "penalty_time_cap": 2000}, "penalty_time_cap"),
    ({"penalty_bases": (1e29,), "penalty_time_cap": 10, "max_ticks": 10**12}, "max_ticks"),
])
def test_V1_M11_rewards_that_would_overflow_are_refused(fields, named):
    with pytest.raises(ValueError, match=rf"RestaurantConfig\.{named}=.*allowed.*finite"):
        RestaurantConfig(**fields)


@pytest.mark.parametrize("fields", [
    {"penalty_bases": (1e30,), "time_max": 9, "penalty_time_cap": 9},
    {"penalty_bases": (2.0, 1.7, 1.4), "time_max": 900, "penalty_time_cap": 900, "n_tables": 1},
])
def test_V1_M11_every_reward_of_an_accepted_extreme_config_is_finite(fields):
    """The largest penalties validation lets through: a whole NOOP episode's return stays finite."""
    from restaurant_marl import Coordinator
    cfg = RestaurantConfig(**fields)
    c = Coordinator(cfg, seed=0)
    total = 0.0
    while not c.done:
        r = c.step(0)
        assert all(np.isfinite(x) for x in r.tick_rewards)
        total += r.reward
    assert np.isfinite(total) and total < -1e100


def test_V1_numpy_scalars_are_numbers_and_are_stored_as_python_values():
    c = RestaurantConfig(n_tables=np.int64(2), grid=(np.int32(7), np.int64(5)), robot_start=(np.int8(0), 0),
                         table_positions=np.array([[1, 1], [3, 4]]), sat_max=np.int16(4),
                         initial_satisfaction=np.int64(3), p_up=np.float32(0.5), penalty_bases=np.array([2.0, 1.5]),
                         penalty_time_cap=np.uint8(9), enable_ask=np.bool_(True), max_ticks=np.int64(40))
    plain = RestaurantConfig(n_tables=2, grid=(7, 5), table_positions=((1, 1), (3, 4)), sat_max=4,
                             initial_satisfaction=3, p_up=0.5, penalty_bases=(2.0, 1.5), penalty_time_cap=9,
                             enable_ask=True, max_ticks=40)
    assert c == plain and hash(c) == hash(plain)
    assert type(c.n_tables) is int and type(c.p_up) is float and type(c.enable_ask) is bool
    assert all(type(v) is int for cell in c.table_positions for v in cell)
    dist = RestaurantConfig(initial_satisfaction=np.array([0, 0, 0, 0.5, 0.25, 0.25], dtype=np.float32))
    assert dist.initial_sat_distribution == (0.0, 0.0, 0.0, 0.5, 0.25, 0.25)


@pytest.mark.parametrize("field,value", [
    ("p_up", True), ("illegal_reward", False), ("penalty_bases", (True, 1.5)), ("initial_satisfaction", True),
    ("time_max", np.bool_(True)), ("initial_satisfaction", "000001"), ("initial_satisfaction", "abcdef"),
    ("initial_satisfaction", b"\x00" * 6), ("table_positions", "ab"), ("grid", "ab"),
])
def test_V1_bools_and_strings_are_not_numbers(field, value):
    with pytest.raises(ValueError, match=rf"RestaurantConfig\.{field}=.*allowed"):
        RestaurantConfig(**{field: value})


def test_to_dict_round_trips_through_from_mapping():
    c = RestaurantConfig(n_tables=2, enable_ask=True, initial_satisfaction=(0, 0, 0, 0.5, 0.5, 0))
    assert RestaurantConfig.from_mapping(c.to_dict()) == c
