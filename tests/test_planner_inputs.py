"""What the planners and policies are given: validated at the boundary, budgets that are kept,
horizons that can finish, and clear advice when a policy is used on the wrong episode."""

import math

import numpy as np
import pytest

import policies
import restaurant_marl
from restaurant_marl import NOOP, BeliefModel, Coordinator, RestaurantConfig
from policies.base import MAX_HORIZON

PLANNERS = ["exhaustive", "mtp", "mtp-adaptive"]


@pytest.fixture
def belief():
    c = Coordinator(RestaurantConfig(), seed=0)
    c.step(1)  # GOTO(0): the tables are mid-request
    return c.belief_state()


# -- constructor and plan() arguments ---------------------------------------------------------
@pytest.mark.parametrize("name", PLANNERS)
@pytest.mark.parametrize("kwargs,field", [
    ({"horizon": 2.5}, "horizon"), ({"horizon": 0}, "horizon"), ({"horizon": -1}, "horizon"),
    ({"horizon": True}, "horizon"), ({"discount": True}, "discount"), ({"discount": 0.0}, "discount"),
    ({"discount": "0.9"}, "discount"), ({"time_budget": "1"}, "time_budget"), ({"time_budget": 0}, "time_budget"),
    ({"time_budget": math.nan}, "time_budget"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"),
])
def test_bad_planner_arguments_name_the_field(name, kwargs, field):
    with pytest.raises(ValueError, match=rf"{name}\.{field}=.*allowed"):
        policies.make(name, RestaurantConfig(), **kwargs)


@pytest.mark.parametrize("name", ["mtp", "mtp-adaptive"])
@pytest.mark.parametrize("relax_cap", [-1, 33, 2.0, "6", None])
def test_relax_cap_is_validated(name, relax_cap):
    with pytest.raises(ValueError, match=rf"{name}\.relax_cap=.*allowed an int in \[0, 32\]"):
        policies.make(name, RestaurantConfig(), relax_cap=relax_cap)


def test_numpy_scalars_are_accepted_by_planners(belief):
    cfg = RestaurantConfig()
    plain = policies.make("mtp", cfg, horizon=4, discount=0.5).plan(belief)
    numpy = policies.make("mtp", cfg, horizon=np.int64(4), discount=np.float32(0.5), relax_cap=np.int8(6),
                          time_budget=np.float64(30)).plan(belief, horizon=np.int32(4))
    assert (numpy.action, numpy.value) == (plain.action, plain.value)


@pytest.mark.parametrize("name", PLANNERS)
@pytest.mark.parametrize("horizon", [2.5, 0, -1, "3"])
def test_plan_validates_its_horizon(name, horizon, belief):
    planner = policies.make(name, RestaurantConfig(), horizon=2)
    with pytest.raises(ValueError, match=rf"{name}\.horizon=.*allowed"):
        planner.plan(belief, horizon=horizon)


def _with_table(belief, i, **changes):
    tables = list(belief.tables)
    tables[i] = tables[i]._replace(**changes)
    return belief.__class__(belief.robot, tuple(tables))


@pytest.mark.parametrize("name", PLANNERS)
def test_plan_refuses_beliefs_that_are_not_distributions_B1(name, belief):
    planner = policies.make(name, RestaurantConfig(), horizon=2)
    bad = {
        "NaN": (_with_table(belief, 1, sat=(math.nan, 0, 0, 0, 0, 1.0)), "not a finite probability"),
        "sum": (_with_table(belief, 0, sat=(0, 0, 0, 0, 0.5, 0.4)), "sums to"),
        "negative": (_with_table(belief, 0, sat=(-0.5, 0, 0, 0, 0.5, 1.0)), "not a finite probability"),
        "length": (_with_table(belief, 2, sat=(0.5, 0.5)), "sat_max"),
        "obs": (_with_table(belief, 0, obs=(0, 0, 0, 9, 1, 0, 0, 0)), "obs="),
        "tables": (belief.__class__(belief.robot, belief.tables[:2]), "n_tables = 3"),
        "robot": (belief.__class__((11, 0), belief.tables), "belief.robot"),
        "type": ("a belief", "BeliefState"),
    }
    for what, (b, message) in bad.items():
        with pytest.raises(ValueError, match=message):
            planner.plan(b)


def test_a_belief_of_another_config_is_refused_with_its_table_count():
    b = BeliefModel(RestaurantConfig(n_tables=2)).initial_belief()
    with pytest.raises(ValueError, match="2 entries but the config has n_tables = 3"):
        policies.make("mtp", RestaurantConfig()).plan(b)


# -- budgets --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", PLANNERS)
def test_a_timed_out_plan_is_legal_and_its_value_a_real_plans(name, belief):
    """A budget far too small: a legal action, timed_out, and value = lower the value of a real plan
    (a lower bound on the optimum), never NaN."""
    cfg = RestaurantConfig()
    planner = policies.make(name, cfg, horizon=6, time_budget=1e-6)
    result = planner.plan(belief)
    exact = policies.make("mtp", cfg, horizon=6).plan(belief)
    assert result.timed_out
    assert planner.model.action_mask(belief)[result.action]
    assert math.isfinite(result.value) and result.value == result.lower <= exact.value + 1e-9
    assert not math.isnan(result.upper) and result.upper >= exact.value - 1e-9
    if name != "mtp-adaptive":
        assert result.value >= planner.tables.leave_alone(belief, 6) - 1e-9  # at least: leave all alone


def _mid_episode(cfg, actions=(1, 2, 5)):
    c = Coordinator(cfg, seed=1)
    for a in actions:  # GOTO(0), SERVE(0), GOTO(1)
        c.step(a)
    return c.belief_state()


def test_exhaustive_stops_when_its_budget_runs_out():
    cfg = RestaurantConfig(n_tables=8)
    result = policies.make("exhaustive", cfg, horizon=6, time_budget=0.05).plan(_mid_episode(cfg))
    assert result.timed_out and result.seconds < 1.0 and math.isfinite(result.value)


@pytest.mark.parametrize("budget", [0.002, 0.01, 0.05])
def test_mtp_timeout_reports_values_of_real_plans(budget):
    """Whatever the search finished by the deadline: values at most the optimum, at least the
    value of leaving every table alone."""
    cfg = RestaurantConfig(n_tables=3)
    b = _mid_episode(cfg)
    planner = policies.make("mtp", cfg, horizon=12, time_budget=budget)
    result = planner.plan(b)
    optimum = policies.make("mtp", cfg, horizon=12).plan(b).value
    tolerance = 1e-9 * abs(optimum)
    assert all(q <= optimum + tolerance for q in result.q_values.values())
    assert planner.tables.leave_alone(b, 12) - tolerance <= result.value <= optimum + tolerance
    assert result.timed_out or result.value == pytest.approx(optimum, rel=1e-12)


# -- horizons that can finish ------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["exhaustive", "mtp"])
def test_horizons_beyond_what_recursion_allows_are_refused(name):
    for budget in (None, 1.0):
        with pytest.raises(ValueError, match=rf"{name}\.horizon=2000 is invalid: allowed an int in \[1, {MAX_HORIZON}\]"):
            policies.make(name, RestaurantConfig(), horizon=2000, time_budget=budget)


def test_mtp_without_a_budget_refuses_a_horizon_it_cannot_finish(belief):
    with pytest.raises(ValueError, match=r"mtp\.horizon=40 .*without a time_budget"):
        policies.make("mtp", RestaurantConfig(), horizon=40)
    planner = policies.make("mtp", RestaurantConfig(), horizon=40, time_budget=0.2)
    result = planner.plan(belief)
    assert result.timed_out and result.seconds < 2 and math.isfinite(result.value)
    with pytest.raises(ValueError, match="without a time_budget"):
        policies.make("mtp", RestaurantConfig(), horizon=4).plan(belief, horizon=40)


def test_adaptive_takes_long_targets_but_searches_only_its_base_horizon(belief):
    planner = policies.make("mtp-adaptive", RestaurantConfig(), horizon=2000, time_budget=5)
    result = planner.plan(belief)
    assert math.isfinite(result.lower) and math.isfinite(result.upper) and result.lower <= result.upper
    with pytest.raises(ValueError, match=r"mtp-adaptive\.horizon=2000000 "):
        policies.make("mtp-adaptive", RestaurantConfig(), horizon=2 * 10**6)
    with pytest.raises(ValueError, match=r"mtp-adaptive\.base_horizon=30 .*allowed None or an int in \[1, 16\]"):
        policies.make("mtp-adaptive", RestaurantConfig(), base_horizon=30)


# -- policies on the wrong episode --------------------------------------------------------------------
def _play(env, policy, seed, decisions=8):
    obs, info = env.reset(seed=seed)
    for _ in range(decisions):
        obs, _, term, trunc, info = env.step(policy.act(obs, info))
        if term or trunc:
            break
    return obs, info


@pytest.mark.parametrize("name", ["fcfs", "mtp"])
def test_a_policy_reused_without_reset_says_to_reset(name):
    cfg = RestaurantConfig()
    env = restaurant_marl.RobotEnv(config=cfg)
    policy = policies.make(name, cfg, **({"horizon": 3} if name == "mtp" else {}))
    _play(env, policy, seed=0)
    obs, info = env.reset(seed=1)
    with pytest.raises(ValueError, match=r"policy\.reset\(\) at the start of every episode"):
        policy.act(obs, info)
    policy.reset()
    assert policy.act(obs, info) in np.flatnonzero(info["action_mask"])


@pytest.mark.parametrize("mode", ["dict", "flat"])
def test_a_policy_built_for_another_config_says_so(mode):
    env = restaurant_marl.RobotEnv(n_tables=2, obs_mode=mode)
    obs, info = env.reset(seed=0)
    policy = policies.make("fcfs", RestaurantConfig())
    with pytest.raises(ValueError, match="build the policy with the env's config"):
        policy.act(obs, info)


def test_noop_fallback_when_nothing_finished_is_leave_alone():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),))
    b = BeliefModel(cfg).initial_belief()
    planner = policies.make("exhaustive", cfg, horizon=3, time_budget=1e-9)
    result = planner.plan(b)
    assert result.timed_out and result.action == NOOP and result.q_values == {}
    assert result.value == pytest.approx(planner.tables.leave_alone(b, 3))


@pytest.mark.parametrize("budget", [0.01, 0.03, 0.1, 0.3])
def test_adaptive_answers_whenever_its_budget_runs_out(budget):
    """Rollouts stop anywhere, before or after the first finished: a legal action and a real
    plan's value, finite with a budget that can value leaving the tables alone."""
    cfg = RestaurantConfig(n_tables=3)
    planner = policies.make("mtp-adaptive", cfg, time_budget=budget)
    for belief in (BeliefModel(cfg).initial_belief(), _mid_episode(cfg)):
        result = planner.plan(belief)
        assert planner.model.action_mask(belief)[result.action]
        assert not math.isnan(result.value) and result.value == result.lower <= result.upper
        assert math.isfinite(result.value) or budget < 0.1


def test_adaptive_follows_its_base_when_only_the_values_time_out():
    """A target too long to value in the budget (huge counters): the base MTP still decided, so
    mtp-adaptive plays its action (value -inf, unknown), not NOOP."""
    cfg = RestaurantConfig(time_max=100_000)
    belief = BeliefModel(cfg).initial_belief()
    planner = policies.make("mtp-adaptive", cfg, time_budget=0.2)
    result = planner.plan(belief)
    assert result.timed_out and result.action == planner.base_plan(belief)[0] != NOOP
    assert not math.isnan(result.value) and result.lower <= result.upper
