"""Every bad input is a clear ValueError at the boundary (V1, M15), and inputs at the edges of what
validation accepts run to a correct, finite end: extreme penalties, underflowing probabilities,
huge counters, many empty tables."""

import math
import warnings

import gymnasium
import numpy as np
import pytest

import policies
import restaurant_marl
from restaurant_marl import ENV_ID, NOOP, BeliefModel, Coordinator, RestaurantConfig, TableModel, save_gif
from policies.base import PrecisionWarning


# -- the library's boundary: only ValueError, naming what is wrong ------------------------------------
@pytest.mark.parametrize("build,message", [
    (lambda: RestaurantConfig(grid=np.array(11)), "RestaurantConfig.grid="),
    (lambda: RestaurantConfig(robot_start=np.array(0)), "RestaurantConfig.robot_start="),
    (lambda: RestaurantConfig(penalty_bases=np.array(2.0)), "RestaurantConfig.penalty_bases="),
    (lambda: RestaurantConfig(initial_satisfaction=np.array([0.5])[0:0]), "RestaurantConfig.initial_satisfaction="),
    (lambda: RestaurantConfig(p_up=10**400), "RestaurantConfig.p_up="),
    (lambda: RestaurantConfig(illegal_reward=-(10**400)), "RestaurantConfig.illegal_reward="),
    (lambda: RestaurantConfig(level_drop=np.array(["once"])), "RestaurantConfig.level_drop="),
    (lambda: RestaurantConfig(illegal_action=["raise"]), "RestaurantConfig.illegal_action="),
    (lambda: RestaurantConfig().replace(foo=1), "unknown RestaurantConfig field"),
    (lambda: RestaurantConfig.from_mapping(None), "from_mapping needs a mapping"),
    (lambda: Coordinator("config"), "Coordinator.config="),
    (lambda: BeliefModel(3), "BeliefModel.config="),
    (lambda: TableModel(None), "TableModel.config="),
    (lambda: policies.make(["mtp"]), "unknown policy"),
    (lambda: policies.make("mtp", discount=10**400), "mtp.discount="),
    (lambda: save_gif([np.zeros((4, 4, 3), np.uint8)], "/tmp/never.gif", fps="4"), "fps="),
    (lambda: restaurant_marl.RobotEnv(include_belief="no"), "RobotEnv.include_belief="),
    (lambda: restaurant_marl.raw_env(include_belief=1), "raw_env.include_belief="),
    (lambda: restaurant_marl.RobotEnv(obs_mode=np.array("flat")), "RobotEnv.obs_mode="),
    (lambda: restaurant_marl.env(render_mode=np.array("ansi")), "render_mode="),
])
def test_V1_bad_values_of_any_type_are_a_value_error_naming_the_field(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_V1_messages_show_a_huge_value_shortened():
    with pytest.raises(ValueError) as err:
        RestaurantConfig(n_tables=10**400)
    assert len(str(err.value)) < 300 and "characters" in str(err.value)


def test_V1_numpy_int_grids_do_not_overflow_their_cell_count():
    assert RestaurantConfig(grid=(np.int16(200), np.int16(200))).grid == (200, 200)
    assert RestaurantConfig(grid=(np.int32(2**31 - 1), np.int32(2))).grid == (2**31 - 1, 2)


@pytest.mark.parametrize("seed", [-1, 1.5, True, [1, 2], "0"])
def test_E2_every_adapter_refuses_a_seed_that_is_not_a_non_negative_int(seed):
    for reset in (lambda: Coordinator().reset(seed=seed), lambda: restaurant_marl.env().reset(seed=seed),
                  lambda: restaurant_marl.parallel_env().reset(seed=seed),
                  lambda: gymnasium.make(ENV_ID).reset(seed=seed)):
        with pytest.raises(ValueError, match="seed="):
            reset()


def test_E2_numpy_seeds_replay_like_python_ints():
    a = gymnasium.make(ENV_ID, enable_ask=True).reset(seed=np.int64(7))[0]["observation"]
    b = gymnasium.make(ENV_ID, enable_ask=True).reset(seed=7)[0]["observation"]
    assert np.array_equal(a, b)


def test_M15_a_float_action_is_not_named_as_an_action():
    with pytest.raises(ValueError, match=r"illegal action 1\.5: action 1\.5 is not an int"):
        Coordinator().step(1.5)


def test_parallel_step_refuses_what_is_not_a_dict_of_live_agents():
    env = restaurant_marl.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="must be a dict"):
        env.step(None)
    with pytest.raises(ValueError, match=r"\['robbot'\], which are not live agents"):
        env.step({"robbot": 0})


def test_flat_observations_refuse_values_float32_would_round():
    with pytest.raises(ValueError, match="obs_mode='flat' is invalid.*2\\*\\*24"):
        restaurant_marl.RobotEnv(grid=(2**25, 2), n_tables=1, obs_mode="flat")
    assert restaurant_marl.RobotEnv(grid=(2**25, 2), n_tables=1).reset(seed=0)[0]["observation"][0] == 0


def test_a_policy_acts_first_on_an_episode_s_first_observation():
    cfg = RestaurantConfig()
    env = restaurant_marl.RobotEnv(config=cfg)
    obs, info = env.reset(seed=0)
    obs, *_ = env.step(1)
    with pytest.raises(ValueError, match="starts from an episode's first observation"):
        policies.make("fcfs", cfg).act(obs, info)
    with pytest.raises(ValueError, match="vector of integers"):
        policies.make("fcfs", cfg).act({"observation": np.full(26, np.nan)}, {})
    with pytest.raises(ValueError, match="under 'observation'"):
        policies.make("fcfs", cfg).act({"obs": obs["observation"]}, {})


# -- the edges of what validation accepts ---------------------------------------------------------------
@pytest.mark.parametrize("base", [100.0, 1e5])
def test_mtp_brackets_the_optimum_when_penalties_dwarf_its_gains(base):
    """sum_i W_i is far larger than the value it is subtracted from: mtp reports its rounding as a
    bracket around its value, containing exhaustive's exact optimum, and warns."""
    cfg = RestaurantConfig(penalty_bases=(base,) * 3)
    c = Coordinator(cfg, seed=0)
    c.step(9)  # GOTO(2): the other tables wait, their penalties grow
    b = c.belief_state()
    exact = policies.make("exhaustive", cfg, horizon=8).plan(b).value
    with pytest.warns(PrecisionWarning, match="optimal only within the bracket"):
        result = policies.make("mtp", cfg, horizon=8).plan(b)
    assert result.lower <= exact <= result.upper and result.lower < result.upper


def test_mtp_with_default_penalties_is_exact_and_silent():
    c = Coordinator(RestaurantConfig(), seed=0)
    c.step(9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = policies.make("mtp", RestaurantConfig(), horizon=8).plan(c.belief_state())
    assert result.lower == result.value == result.upper



@pytest.mark.parametrize("kwargs,fields", [({"discount": 1e-200}, {}), ({}, {"arrival_prob": 1e-200, "n_tables": 2})])
def test_M7_M14_underflowing_discounts_and_probabilities_plan(kwargs, fields):
    cfg = RestaurantConfig(**fields)
    c = Coordinator(cfg, seed=0)
    for a in (1, 2, 2):  # GOTO(0), SERVE(0), SERVE(0): table 0 is cleaned soon, so arrivals matter
        c.step(a)
    for name in ("mtp", "exhaustive"):
        result = policies.make(name, cfg, horizon=4, **kwargs).plan(c.belief_state())
        assert math.isfinite(result.value)


@pytest.mark.parametrize("fields,horizon", [({"time_max": 2**31 - 1, "n_tables": 1}, None),
                                            ({"time_max": 2**31 - 1, "n_tables": 1}, 10**6),
                                            ({"n_tables": 60}, 20)])
def test_adaptive_keeps_its_budget_on_huge_counters_and_long_targets(fields, horizon):
    cfg = RestaurantConfig(**fields)
    result = policies.make("mtp-adaptive", cfg, horizon=horizon, time_budget=0.1).plan(Coordinator(cfg).belief_state())
    assert result.seconds < 1.5 and not math.isnan(result.lower) and not math.isnan(result.upper)


def test_table_caches_stay_bounded_in_a_long_run(monkeypatch):
    monkeypatch.setattr(restaurant_marl.table, "_CACHE_LIMIT", 50)
    c = Coordinator(RestaurantConfig(time_max=10**6, n_tables=2), seed=0)
    for _ in range(300):
        c.step(NOOP)  # every tick a new tq: a new observed state
    assert len(c.table_model._cache) <= 50


def test_summary_statistics_of_returns_near_the_float_range_are_finite():
    from policies.lab.stats import summary
    s = summary([1e300, -1e300, 5e299])
    assert all(math.isfinite(v) for v in (s["mean"], s["std"], *s["ci95"]))
    assert math.isnan(summary([3.0])["std"])  # undefined for one value: null in results.json
