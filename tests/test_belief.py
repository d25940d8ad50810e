"""Beliefs (B1-B3) and the belief-side model the planners use."""

import itertools

import numpy as np
import pytest

from restaurant_marl import (NOOP, BeliefModel, Coordinator, Kind, RestaurantConfig, TableModel, Tick,
                             encode_action)
from restaurant_marl.table import NEW_PARTY


def exact_marginal(model: TableModel, state, ticks):
    """Enumerate joint (state) distributions with tick_distribution: P(sat) after the ticks."""
    dist = {state: 1.0}
    for tick in ticks:
        nxt = {}
        for s, p in dist.items():
            for q, s2, _ in model.tick_distribution(s, tick):
                nxt[s2] = nxt.get(s2, 0.0) + p * q
        dist = nxt
    out = np.zeros(model.n_sat)
    for s, p in dist.items():
        out[s[0]] += p
    return out


def test_B1_belief_equals_exact_enumeration_of_the_hidden_chain():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), initial_satisfaction=3)
    c = Coordinator(cfg, seed=0)
    ticks = [Tick.TRAVEL, Tick.SERVE, Tick.BE_BACK, Tick.SERVE, Tick.FOOD_NOT_READY, Tick.NOOP,
             Tick.BE_BACK]
    actions = [encode_action(cfg, Kind.GOTO, 0), 2, 4, 2, 3, NOOP, 4]
    for a in actions:
        c.step(a)
    expected = exact_marginal(c.table_model, (3,) + NEW_PARTY, ticks)
    assert np.allclose(c.belief(0), expected, rtol=0, atol=1e-12)


def test_B1_belief_matches_the_empirical_sat_distribution_seeded():
    """2000 seeds of the same observed trajectory; tolerance 0.035 is over 3.5 s.e. (<= 0.0112)."""
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), initial_satisfaction=2)
    actions = [encode_action(cfg, Kind.GOTO, 0), 2, 4, 2, 3, 3, 3]
    sats, belief = [], None
    for seed in range(2000):
        c = Coordinator(cfg, seed=seed)
        for a in actions:
            c.step(a)
        sats.append(c.table_state(0)["sat"])
        belief = c.belief(0) if belief is None else belief
        assert np.array_equal(c.belief(0), belief)  # B3: the same for every seed
    freq = np.bincount(sats, minlength=6) / len(sats)
    assert np.abs(freq - belief).max() < 0.035


def test_B2_B3_belief_model_step_without_ask_has_one_outcome(default_config):
    bm = BeliefModel(default_config)
    step = bm.step(bm.initial_belief(), encode_action(default_config, Kind.GOTO, 1))
    assert step.ticks == 2 and len(step.outcomes) == 1  # dist 10: 2 ticks
    p, z, b = step.outcomes[0]
    assert (p, z) == (1.0, -1) and b.robot == (8, 2)


def test_belief_model_step_matches_the_coordinator_on_its_branch():
    """For every decision of random play (ASK and arrivals on), the coordinator's next belief is
    one of the model's outcomes, the outcome probabilities sum to 1, and rewards agree in mean."""
    cfg = RestaurantConfig(n_tables=2, enable_ask=True, arrival_prob=0.3, time_max=6)
    bm = BeliefModel(cfg)
    rng = np.random.default_rng(0)
    c = Coordinator(cfg, seed=1)
    for _ in range(400):
        if c.done:
            c.reset()
        b = c.belief_state()
        legal = np.flatnonzero(c.action_mask())
        assert legal.tolist() == bm.legal_actions(b)
        a = int(rng.choice(legal))
        step = bm.step(b, a)
        r = c.step(a)
        assert step.ticks == r.ticks
        assert sum(p for p, _, _ in step.outcomes) == pytest.approx(1.0, abs=1e-12)
        got = c.belief_state()
        match = [o for o in step.outcomes if o[1] == r.reading and o[2].robot == got.robot
                 and all(t.obs == g.obs for t, g in zip(o[2].tables, got.tables))]
        assert len(match) == 1
        for t, g in zip(match[0][2].tables, got.tables):
            assert np.allclose(t.sat, g.sat, rtol=0, atol=1e-12)


def test_belief_model_expected_tick_rewards_equal_the_mean_seeded():
    """A fixed plan from one belief, 4000 seeds: mean tick rewards within 4 s.e. of the model's."""
    cfg = RestaurantConfig(n_tables=2, initial_satisfaction=(0.2, 0.2, 0.2, 0.2, 0.1, 0.1), time_max=6)
    bm = BeliefModel(cfg)
    plan = [encode_action(cfg, Kind.GOTO, 0), encode_action(cfg, Kind.SERVE, 0),
            encode_action(cfg, Kind.BE_BACK, 0)]
    b, expected = bm.initial_belief(), []
    for a in plan:
        step = bm.step(b, a)
        expected += step.tick_rewards
        b = step.outcomes[0][2]
    samples = []
    for seed in range(4000):
        c = Coordinator(cfg, seed=seed)
        samples.append(list(itertools.chain.from_iterable(c.step(a).tick_rewards for a in plan)))
    samples = np.array(samples)
    se = samples.std(axis=0) / np.sqrt(len(samples)) + 1e-12
    assert np.all(np.abs(samples.mean(axis=0) - expected) <= 4 * se + 1e-9)


def test_M13_ask_outcomes_are_readings_with_bayes_posteriors():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), enable_ask=True,
                           initial_satisfaction=(0, 0, 0.5, 0.5, 0, 0), time_max=15)
    bm = BeliefModel(cfg)
    b = bm.step(bm.initial_belief(), encode_action(cfg, Kind.GOTO, 0)).outcomes[0][2]
    step = bm.step(b, encode_action(cfg, Kind.ASK, 0))
    readings = {z: (p, post) for p, z, post in step.outcomes}
    assert sorted(readings) == [1, 2, 3, 4]
    # after the ASK tick sat is 2 or 3 w.p. 1/2 (no drop at tq 1 -> 2 for time_max 15)
    assert readings[2][0] == pytest.approx(0.5 * 0.8 + 0.5 * 0.1)
    assert readings[1][0] == pytest.approx(0.5 * 0.1)
    assert readings[1][1].tables[0].sat == pytest.approx((0, 0, 1, 0, 0, 0))
    assert readings[3][1].tables[0].sat == pytest.approx((0, 0, 1 / 9, 8 / 9, 0, 0))


def test_M14_belief_model_branches_on_arrivals():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), arrival_prob=0.25)
    bm = BeliefModel(cfg)
    out = bm.table_outcome(bm.new_party()._replace(obs=(3, 3, 2, 8, 0, 4, 0, 0)),
                           Tick.SERVE, 1)
    assert [(p, b.obs) for p, _, b in out.branches] == [(0.75, (0,) * 8), (0.25, NEW_PARTY)]


def test_B2_the_filter_is_table_by_table_where_arrivals_multiply_joint_outcomes():
    """24 empty tables with arrivals: 2^24 joint outcomes of one NOOP, but the robot's filter
    (BeliefTracker.update) explains its observation table by table."""
    from restaurant_marl.table import EMPTY
    from restaurant_marl.tracker import BeliefTracker
    cfg = RestaurantConfig(n_tables=24, arrival_prob=0.001)
    bm = BeliefModel(cfg)
    empty = bm.new_party()._replace(obs=EMPTY)
    tracker = BeliefTracker(cfg, bm)
    tracker.belief = tracker.belief.__class__(cfg.robot_start, (empty,) * 24)
    seated = [EMPTY] * 24
    seated[5] = NEW_PARTY  # a party sat down at table 5 only
    after = tracker.update(NOOP, cfg.robot_start, seated)
    assert after.tables[5] == bm.new_party() and all(after.tables[i] == empty for i in range(24) if i != 5)
    with pytest.raises(ValueError, match="table 3's observation"):
        tracker.update(NOOP, cfg.robot_start, [EMPTY] * 3 + [(1, 0, 0, 4, 1, 0, 0, 0)] + [EMPTY] * 20)
