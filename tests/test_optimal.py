"""optimal: the exact optimum of the whole episode without ASK and arrivals, against brute force."""

import pytest

import policies
from restaurant_marl import BeliefModel, Coordinator, RestaurantConfig
from restaurant_marl.gym_env import RobotEnv

from test_planners import mid_episode_beliefs


@pytest.mark.parametrize("fields,field", [({"enable_ask": True}, "enable_ask"), ({"arrival_prob": 0.1}, "arrival_prob"),
                                          ({"max_ticks": 101}, "max_ticks")])
def test_optimal_refuses_what_it_cannot_solve_with_the_reason(fields, field):
    with pytest.raises(ValueError, match=rf"optimal\.config\.{field}=.*allowed"):
        policies.make("optimal", RestaurantConfig(**fields))


@pytest.mark.parametrize("n", [1, 2, 3])
def test_optimal_equals_the_exhaustive_optimum(n):
    cfg = RestaurantConfig(n_tables=n, max_ticks=60)
    for belief in mid_episode_beliefs(cfg, 3, seed=21):
        for h in (2, 4, 5):
            ex = policies.make("exhaustive", cfg, horizon=h).plan(belief)
            opt = policies.make("optimal", cfg).plan(belief, horizon=h)
            assert opt.value == pytest.approx(ex.value, rel=1e-9, abs=1e-9)
            assert opt.action == ex.action


def test_B3_optimal_plays_the_whole_episode_optimally():
    """A short episode: the first plan's value is the exhaustive optimum of all max_ticks, and in
    the env every decision is the optimal plan of the ticks left."""
    cfg = RestaurantConfig(n_tables=2, max_ticks=8)
    first = BeliefModel(cfg).initial_belief()
    ex = policies.make("exhaustive", cfg, horizon=8).plan(first)
    opt = policies.make("optimal", cfg)
    assert opt.plan(first).value == pytest.approx(ex.value, rel=1e-9)
    env = RobotEnv(config=cfg)
    obs, info = env.reset(seed=4)
    opt.reset()
    decisions = 0
    while True:
        action = opt.act(obs, info)
        left = cfg.max_ticks - opt.tracker.tick
        assert action == policies.make("optimal", cfg).plan(opt.tracker.belief, horizon=left).action
        obs, _, terminated, truncated, info = env.step(action)
        decisions += 1
        if terminated or truncated:
            break
    assert decisions >= 3


def test_optimal_after_the_episode_end_waits():
    """Past the ticks its search covers no action fits: NOOP, as mtp answers, not an error."""
    cfg = RestaurantConfig(n_tables=1, max_ticks=6)
    c, opt = Coordinator(cfg, seed=0), policies.make("optimal", cfg)
    while not c.step(opt.act_belief(c.belief_state())).truncated:
        pass
    assert opt.act_belief(c.belief_state()) == 0
