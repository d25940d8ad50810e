"""whittle and the single-table Q-values behind its index (policies.single_table, policies.whittle)."""

import numpy as np
import pytest

import policies
from restaurant_marl import BeliefModel, BeliefState, Coordinator, RestaurantConfig, decode_action
from restaurant_marl.table import NEW_PARTY
from policies.layout import Layout
from policies.single_table import HERE, TableMDP, TableStates
from policies.whittle import PRICES, _crossing

PRICES_SMALL = np.array([0.0, 1.0, 4.0, 16.0])


@pytest.fixture(scope="module")
def cfg():
    return RestaurantConfig(n_tables=3)


def test_M5_M11_first_move_values_agree_with_the_induction(cfg):
    """Here: the best first move is the value of values() (same induction, one step by hand)."""
    states = TableStates(cfg)
    mdp = TableMDP(states, Layout(cfg).cheapest_trips(), 0.95)
    q = mdp.action_values(PRICES_SMALL, 12, ((2, -1.5),))
    v = mdp.values(PRICES_SMALL, 12).value
    best = np.maximum(q.stay, q.local.max(axis=0))
    assert np.allclose(best, v[:, HERE], rtol=1e-12, atol=1e-12)
    assert np.all(q.go[0][:, ~states.seated] == -np.inf)  # M5: no GOTO to an empty table
    # never acting is one continuation of staying and of waiting, so neither is worth less
    assert np.all(q.stay >= q.alone - 1e-9) and np.all(q.wait[0] >= q.alone - 1e-9)
    # a higher price on the robot's time never makes its trip worth more
    seated = q.go[0][:, states.seated]
    assert np.all(np.diff(seated, axis=0) <= 1e-9) and np.any(np.diff(seated, axis=0) < -1e-6)


def test_a_depth_limited_chunk_is_exact_within_its_reach(cfg):
    """States within depth - horizon ticks of the root get the global induction's values."""
    trips = ((1, -1.0), (3, -3.5))
    full = TableStates(cfg)
    a = TableMDP(full, Layout(cfg).cheapest_trips(), 0.95).action_values(PRICES_SMALL, 10, trips)
    local = TableStates(cfg, roots=(NEW_PARTY,), depth=10 + 6)
    b = TableMDP(local, Layout(cfg).cheapest_trips(), 0.95).action_values(PRICES_SMALL, 10, trips)
    near = [(full.index[o], j) for j, o in enumerate(local.obs) if local.depth[j] <= 6]
    assert len(near) > 20 and local.n < full.n
    for field in ("local", "stay", "wait", "go", "alone"):
        x, y = getattr(a, field), getattr(b, field)
        for i, j in near:
            assert np.array_equal(x[..., i, :], y[..., j, :]), field


def test_crossing_is_linear_between_grid_points():
    diff = np.zeros(len(PRICES))
    diff[:3] = (3.0, 1.0, -1.0)  # crosses 0 halfway between PRICES[1] and PRICES[2]
    diff[3:] = -2.0
    assert _crossing(diff) == pytest.approx((PRICES[1] + PRICES[2]) / 2, rel=1e-15)
    assert _crossing(np.full(len(PRICES), -2.5)) == -2.5  # never pays: its loss at price 0
    assert _crossing(np.full(len(PRICES), 7.0)) == PRICES[-1] + 7.0


def test_whittle_acts_legally_and_deterministically(cfg):
    model = BeliefModel(cfg)
    runs = []
    for _ in range(2):
        p, c, actions = policies.make("whittle", cfg), Coordinator(cfg, seed=5), []
        while not c.done:
            b = c.belief_state()
            a = p.act_belief(b)
            assert model.action_mask(b)[a]
            actions.append(a)
            c.step(a)
        runs.append(actions)
    assert runs[0] == runs[1] and len(set(runs[0])) > 3


def test_whittle_attends_the_highest_index(cfg):
    p, c = policies.make("whittle", cfg), Coordinator(cfg, seed=2)
    for _ in range(25):
        b = c.belief_state()
        idx = p.table_indices(b)
        a = p.act_belief(b)
        _, table = decode_action(cfg, a)
        if table is not None:
            assert idx[table] == max(idx)
        c.step(a)


def test_whittle_passive_noop_is_the_one_tick_comparison(cfg):
    """passive="noop" compares attending with one NOOP tick: at the first belief, where a robot of
    the table's own could as well come a tick later, attending pays less than under "alone"."""
    b = BeliefModel(cfg).initial_belief()
    alone = policies.make("whittle", cfg).table_indices(b)
    noop = policies.make("whittle", cfg, passive="noop").table_indices(b)
    assert all(n < a for n, a in zip(noop, alone))


def test_whittle_scales_to_many_tables():
    cfg = RestaurantConfig(n_tables=100)
    p, c = policies.make("whittle", cfg), Coordinator(cfg, seed=0)
    for _ in range(5):
        c.step(p.act_belief(c.belief_state()))
    assert p.indices.chunks <= 5  # the tables share one model: one chunk serves them all


@pytest.mark.parametrize("kwargs,field", [({"horizon": 0}, "horizon"), ({"horizon": 101}, "horizon"),
                                          ({"reach": -1}, "reach"), ({"discount": 0}, "discount"),
                                          ({"horizon": 2.0}, "horizon"), ({"passive": "never"}, "passive")])
def test_whittle_arguments_are_validated(cfg, kwargs, field):
    with pytest.raises(ValueError, match=rf"whittle\.{field}=.*allowed"):
        policies.make("whittle", cfg, **kwargs)


def test_whittle_plans_from_a_hand_built_belief_anywhere_on_the_grid(cfg):
    """A robot on a cell no table or door is on: its trips join the index (chunks recomputed)."""
    p = policies.make("whittle", cfg)
    first = BeliefModel(cfg).initial_belief()
    p.act_belief(first)
    moved = BeliefState((5, 5), first.tables)
    action = p.act_belief(moved)
    assert BeliefModel(cfg).action_mask(moved)[action]
    with pytest.raises(ValueError, match="belief"):
        p.act_belief(BeliefState(first.robot, first.tables[:2]))
