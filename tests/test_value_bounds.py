"""value_bounds: a real policy's exact value below, the Lagrangian relaxation above, the optimum in
between (M7, B1-B3); and the single-table MDP it rests on."""

import math

import numpy as np
import pytest

import brute_force
import policies
from policies.lab.evaluate import evaluate
from policies.single_table import TableMDP, TableStates
from policies.value_bounds import LagrangianBound, value_bounds
from restaurant_marl import BeliefModel, Coordinator, RestaurantConfig
from test_planners import mid_episode_beliefs

CASES = [  # (config, horizons, beliefs)
    (RestaurantConfig(n_tables=1), (1, 3, 6), 4),
    (RestaurantConfig(n_tables=2), (2, 4, 6), 4),
    (RestaurantConfig(n_tables=2, enable_ask=True), (2, 4), 3),
    (RestaurantConfig(n_tables=3, goto_accrues_wait_penalty=True), (3, 5), 3),
    (RestaurantConfig(n_tables=2, arrival_prob=0.3, time_max=6), (2, 4), 3),
    (RestaurantConfig(n_tables=3, penalty_bases=(3.0,), initial_satisfaction=(0, 0.2, 0.2, 0.2, 0.2, 0.2)), (4,), 3),
]
IDS = ["N1", "N2", "N2-ask", "N3-accrue", "N2-arrivals", "N3-one-base-spread"]


@pytest.mark.parametrize("cfg,horizons,count", CASES, ids=IDS)
def test_M7_bounds_bracket_the_exact_optimum(cfg, horizons, count):
    bound = LagrangianBound(cfg)
    model = BeliefModel(cfg)
    for belief in mid_episode_beliefs(cfg, count, seed=cfg.n_tables + 5):
        for h in horizons:
            optimum = brute_force.value(model, belief, h, 0.95) if h <= 4 else \
                policies.make("mtp", cfg, horizon=h).plan(belief).value
            b = value_bounds(cfg, belief, horizon=h, bound=bound)
            tolerance = 1e-9 * max(1.0, abs(optimum))
            assert b.lower - tolerance <= optimum <= b.upper + tolerance, (h, b, optimum)
            assert b.gap >= -2 * tolerance and b.horizon == h  # tight at h = 1, but for rounding


def test_lower_is_the_exact_value_of_a_real_policy():
    """Without ASK and arrivals the belief follows the actions (B3), so a policy's value is one
    rollout: the lower bound is the best of leaving the tables alone, FCFS and MTP, exactly."""
    cfg = RestaurantConfig(n_tables=2)
    belief = mid_episode_beliefs(cfg, 1, seed=4)[0]
    b = value_bounds(cfg, belief, horizon=30)
    model = policies.make("random", cfg).model
    from policies.rollout import rollout_value
    from policies.table_values import TableValues
    tables = TableValues(model, 0.95)
    values = [tables.leave_alone(belief, 30),
              rollout_value(model, policies.make("fcfs", cfg).act_belief, belief, 30, 0.95, tables),
              rollout_value(model, policies.make("mtp", cfg).act_belief, belief, 30, 0.95, tables)]
    assert b.lower == max(values)


def test_the_exact_single_table_optimum_lies_under_the_bound_over_long_horizons():
    """One table, 20 ticks: MTP's exact optimum, the bound within a few units of it."""
    cfg = RestaurantConfig(n_tables=1)
    belief = Coordinator(cfg, seed=0).belief_state()
    optimum = policies.make("mtp", cfg, horizon=16).plan(belief).value
    b = value_bounds(cfg, belief, horizon=16)
    assert b.lower <= optimum + 1e-9 <= b.upper + 1e-9 and b.upper - optimum < 2.0


@pytest.mark.slow
def test_upper_bounds_every_policy_s_mean_return_over_episodes():
    """At the first belief of an episode, upper bounds the expected discounted return of every
    policy: the mean of 30 paired episodes of fcfs and mtp lies below it (their 95% CIs' lower
    ends do, with room), and lower is at most the best of them within its CI."""
    cfg = RestaurantConfig(n_tables=2)
    b = value_bounds(cfg, Coordinator(cfg, seed=0).belief_state())
    results = evaluate(cfg, ["fcfs", "mtp"], episodes=30, workers=2)
    for name in ("fcfs", "mtp"):
        returns = np.array([r.discounted_return for r in results if r.policy == name])
        half = 2.05 * returns.std(ddof=1) / math.sqrt(len(returns))
        assert returns.mean() - half <= b.upper
    mtp = np.array([r.discounted_return for r in results if r.policy == "mtp"])
    assert b.lower <= mtp.mean() + 2.05 * mtp.std(ddof=1) / math.sqrt(len(mtp)) + 1e-9


def test_value_bounds_validates_its_arguments():
    cfg = RestaurantConfig()
    belief = Coordinator(cfg).belief_state()
    with pytest.raises(ValueError, match=r"value_bounds\.horizon=0"):
        value_bounds(cfg, belief, horizon=0)
    with pytest.raises(ValueError, match=r"value_bounds\.discount=1\.5"):
        value_bounds(cfg, belief, discount=1.5)
    with pytest.raises(ValueError, match="n_tables = 3"):
        value_bounds(cfg, BeliefModel(RestaurantConfig(n_tables=2)).initial_belief())


def test_single_table_values_fall_with_the_price_and_the_first_arrival_wait():
    """A higher price never helps (every use of the robot costs more); a longer first-arrival wait
    only removes options; a robot that may leave does at least as well as one that may not."""
    cfg = RestaurantConfig()
    states = TableStates(cfg)
    prices = np.array([0.0, 1.0, 5.0, 50.0])
    values = TableMDP(states, ((1, -1.0), (2, -2.0)), 0.95).values(prices, 12).value
    assert np.all(np.diff(values, axis=0) <= 1e-9)  # price up, value down
    assert np.all(np.diff(values[:, 1:], axis=1) <= 1e-9)  # wait 0 >= wait 1 >= wait 2 >= wait 3
    staying = TableMDP(states, ((1, -1.0), (2, -2.0)), 0.95, can_leave=False).values(prices, 12).value
    assert np.all(values >= staying - 1e-9) and np.any(values > staying + 1e-6)
