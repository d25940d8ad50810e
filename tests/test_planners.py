"""Planners: exactness against the literal M7 recursion, MTP against exhaustive, baselines' rules."""

import math

import numpy as np
import pytest

import brute_force
import policies
from restaurant_marl import NOOP, Coordinator, Kind, RestaurantConfig, encode_action
from restaurant_marl.gym_env import RobotEnv
from policies.base import best_action
from policies.rollout import rollout_value


def mid_episode_beliefs(cfg, count, seed):
    """Beliefs met in random play (biased to act), one every few decisions."""
    rng = np.random.default_rng(seed)
    c = Coordinator(cfg, seed=seed)
    found = []
    while len(found) < count:
        if c.done:
            c.reset()
        legal = np.flatnonzero(c.action_mask())
        c.step(int(rng.choice(legal[1:])) if len(legal) > 1 and rng.random() < 0.8 else 0)
        if rng.random() < 0.3:
            found.append(c.belief_state())
    return found


CASES = [  # (config, horizons, beliefs)
    (RestaurantConfig(n_tables=1), (1, 2, 3, 4), 6),
    (RestaurantConfig(n_tables=2, enable_ask=True), (1, 2, 3, 4), 5),
    (RestaurantConfig(n_tables=3, goto_accrues_wait_penalty=True), (2, 3, 4), 4),
    (RestaurantConfig(n_tables=3, enable_ask=True, goto_accrues_wait_penalty=True, time_max=7), (2, 3), 4),
    (RestaurantConfig(n_tables=4), (2, 3, 4), 3),
    (RestaurantConfig(n_tables=4, enable_ask=True, initial_satisfaction=(0, 0, 0.2, 0.3, 0.3, 0.2)), (2, 3), 2),
]
IDS = ["N1", "N2-ask", "N3-accrue", "N3-ask-accrue-odd", "N4", "N4-ask"]


def close(a, b):
    return abs(a - b) <= 1e-9 * max(1.0, abs(b))


@pytest.mark.parametrize("cfg,horizons,count", CASES, ids=IDS)
def test_M7_exhaustive_and_mtp_equal_the_brute_force(cfg, horizons, count):
    model = policies.make("random", cfg).model
    for k, belief in enumerate(mid_episode_beliefs(cfg, count, seed=k_seed(cfg))):
        for h in horizons:
            truth = brute_force.value(model, belief, h, 0.95)
            ex = policies.make("exhaustive", cfg, horizon=h).plan(belief)
            mtp = policies.make("mtp", cfg, horizon=h).plan(belief)
            assert close(ex.value, truth), (k, h, ex.value, truth)
            assert close(mtp.value, truth), (k, h, mtp.value, truth)
            assert mtp.action == ex.action, (k, h, mtp.q_values, ex.q_values)
            q_truth = {a: brute_force.q_value(model, belief, a, h, 0.95) for a in model.legal_actions(belief)}
            assert ex.action == best_action({a: q for a, q in q_truth.items() if q is not None})


def k_seed(cfg):
    return cfg.n_tables * 7 + int(cfg.enable_ask) * 3 + int(cfg.goto_accrues_wait_penalty)


def test_M7_discount_one_and_arrivals_exact():
    cfg = RestaurantConfig(n_tables=2, arrival_prob=0.3, time_max=6)
    model = policies.make("random", cfg).model
    for belief in mid_episode_beliefs(cfg, 4, seed=5):
        for gamma in (1.0, 0.9):
            truth = brute_force.value(model, belief, 3, gamma)
            mtp = policies.make("mtp", cfg, horizon=3, discount=gamma).plan(belief)
            ex = policies.make("exhaustive", cfg, horizon=3, discount=gamma).plan(belief)
            assert close(mtp.value, truth) and close(ex.value, truth) and mtp.action == ex.action


def test_M7_discount_one_ties_keep_mtp_exact():
    """With discount 1 equal-valued plans tie to the last bit, and ``delta + (cut - delta)`` can
    round a few ulps above ``cut``: a node asked for its exact gain must still return it. Found
    by ``benchmarks/exactness_stress.py --seed 33``, where mtp fell back to NOOP (-60.44)
    instead of SERVE at the robot's table (-27.52)."""
    cfg = RestaurantConfig(n_tables=5, goto_accrues_wait_penalty=True)
    belief = mid_episode_beliefs(cfg, 1, seed=647278)[0]
    model = policies.make("random", cfg).model
    truth = brute_force.value(model, belief, 5, 1.0)
    mtp = policies.make("mtp", cfg, horizon=5, discount=1.0).plan(belief)
    ex = policies.make("exhaustive", cfg, horizon=5, discount=1.0).plan(belief)
    assert close(mtp.value, truth) and close(ex.value, truth), (mtp.value, ex.value, truth)
    assert mtp.action == ex.action == encode_action(cfg, Kind.SERVE, 1)


def test_mtp_expands_fewer_nodes_than_exhaustive_at_n6():
    cfg = RestaurantConfig(n_tables=6)
    belief = mid_episode_beliefs(cfg, 1, seed=3)[0]
    ex = policies.make("exhaustive", cfg, horizon=3).plan(belief)
    mtp = policies.make("mtp", cfg, horizon=3).plan(belief)
    assert close(mtp.value, ex.value) and mtp.action == ex.action
    assert mtp.nodes < ex.nodes


# -- baselines -------------------------------------------------------------------------------
def test_fcfs_goes_to_the_longest_waiting_table_then_serves():
    cfg = RestaurantConfig()
    c = Coordinator(cfg, seed=0)
    fcfs = policies.make("fcfs", cfg)
    c.step(encode_action(cfg, Kind.GOTO, 1))  # every table waits 2 ticks; robot at table 1
    c.step(encode_action(cfg, Kind.SERVE, 1))  # table 1's tq resets: tables 0 and 2 waited longest
    assert fcfs.act_belief(c.belief_state()) == encode_action(cfg, Kind.GOTO, 0)
    c.step(encode_action(cfg, Kind.GOTO, 0))
    assert fcfs.act_belief(c.belief_state()) == encode_action(cfg, Kind.SERVE, 0)


def test_fcfs_says_food_not_ready_and_noops_when_nothing_pends():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),))
    c = Coordinator(cfg, seed=0)
    fcfs = policies.make("fcfs", cfg)
    for a in (encode_action(cfg, Kind.GOTO, 0), encode_action(cfg, Kind.SERVE, 0), encode_action(cfg, Kind.SERVE, 0)):
        c.step(a)
    assert fcfs.act_belief(c.belief_state()) == encode_action(cfg, Kind.FOOD_NOT_READY, 0)
    while c.table_state(0)["request"] != 5:
        c.step(fcfs.act_belief(c.belief_state()))
    assert c.table_state(0)["water"] == 1 and fcfs.act_belief(c.belief_state()) == NOOP  # drinking: not pending


def test_greedy_takes_the_best_next_decision():
    cfg = RestaurantConfig()
    greedy = policies.make("greedy", cfg)
    c = Coordinator(cfg, seed=0)
    c.step(encode_action(cfg, Kind.GOTO, 0))
    b = c.belief_state()
    model = greedy.model
    q = {a: sum(0.95 ** k * r for k, r in enumerate(model.step(b, a).tick_rewards)) for a in model.legal_actions(b)}
    assert greedy.act_belief(b) == max(q, key=lambda a: (q[a], -a)) == encode_action(cfg, Kind.SERVE, 0)


def test_random_policy_is_legal_and_seeded():
    cfg = RestaurantConfig(enable_ask=True)
    b = mid_episode_beliefs(cfg, 1, seed=2)[0]
    p, q = policies.make("random", cfg, seed=3), policies.make("random", cfg, seed=3)
    picks = [p.act_belief(b) for _ in range(50)]
    assert picks == [q.act_belief(b) for _ in range(50)]
    mask = p.model.action_mask(b)
    assert all(mask[a] for a in picks) and len(set(picks)) > 1


# -- the policy interface -------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["fcfs", "greedy", "mtp"])
def test_act_tracks_the_exact_belief_from_observations(name):
    import restaurant_marl
    cfg = RestaurantConfig(n_tables=2, enable_ask=True, arrival_prob=0.2, max_ticks=60)
    env = restaurant_marl.RobotEnv(config=cfg)
    policy = policies.make(name, cfg, **({"horizon": 2} if name == "mtp" else {}))
    obs, info = env.reset(seed=4)
    policy.reset()
    done = False
    while not done:
        action = policy.act(obs, info)
        assert policy.tracker.belief == env.coordinator.belief_state()
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc


def test_make_refuses_unknown_names_and_parameters():
    with pytest.raises(ValueError, match="available: random, fcfs"):
        policies.make("dijkstra")
    with pytest.raises(ValueError, match="no parameter.*depth"):
        policies.make("mtp", depth=3)
    with pytest.raises(ValueError, match="horizon"):
        policies.make("mtp", horizon=0)
    assert policies.available()["mtp"]["parameters"]["horizon"] == policies.MTPPlanner.default_horizon


# -- mtp-adaptive ---------------------------------------------------------------------------------
@pytest.mark.parametrize("cfg", [RestaurantConfig(n_tables=2), RestaurantConfig(n_tables=3, enable_ask=True),
                                 RestaurantConfig(n_tables=3, goto_accrues_wait_penalty=True)],
                         ids=["N2", "N3-ask", "N3-accrue"])
def test_adaptive_bounds_bracket_the_value_and_separation_gives_the_optimal_action(cfg):
    """Its values are real policies' (at most the optimum's Q), its upper bounds at least the
    optimum's, the bracket holds the optimal value, and a separated action is optimal."""
    for belief in mid_episode_beliefs(cfg, 4, seed=11):
        for target in (3, 5):
            ex = policies.make("exhaustive", cfg, horizon=target).plan(belief)
            for candidates in (1, 3):
                ad = policies.make("mtp-adaptive", cfg, horizon=target, base_horizon=2, candidates=candidates,
                                   time_budget=60).plan(belief)
                tol = 1e-9 * max(1.0, abs(ex.value))
                assert ad.lower <= ex.value + tol and ex.value <= ad.upper + tol, (candidates, ad, ex.value)
                assert set(ad.q_upper) == set(ex.q_values)  # every first action bounded
                for a, q in ex.q_values.items():
                    assert q <= ad.q_upper[a] + tol
                    assert a not in ad.q_values or ad.q_values[a] <= q + tol
                assert len(ad.q_values) == min(candidates, len(ex.q_values))
                if all(ad.lower >= u for a, u in ad.q_upper.items() if a != ad.action):
                    assert ad.action == ex.action


@pytest.mark.parametrize("cfg", [RestaurantConfig(n_tables=3), RestaurantConfig(n_tables=3, enable_ask=True)],
                         ids=["N3", "N3-ask"])
def test_adaptive_is_never_worse_than_its_base_policy(cfg):
    """Rollout policy improvement: the base policy's own first action is rolled out, so the value
    acted on is at least the base policy's exact value from the belief."""
    for belief in mid_episode_beliefs(cfg, 5, seed=17):
        ad = policies.make("mtp-adaptive", cfg, horizon=24, base_horizon=3, time_budget=None)
        result = ad.plan(belief)
        base = rollout_value(ad.model, ad.base.act_belief, belief, 24, ad.discount, ad.tables)
        assert result.q_values[ad.base_plan(belief)[0]] == pytest.approx(base, rel=1e-12, abs=1e-12)
        assert result.value >= base - 1e-9 * max(1.0, abs(base))


def test_M7_adaptive_counts_to_the_episode_end_in_an_episode():
    """horizon=None counts the ticks left: max_ticks less the ticks its actions took (tracker)."""
    cfg = RestaurantConfig(n_tables=2, max_ticks=30)
    env = RobotEnv(config=cfg)
    obs, info = env.reset(seed=3)
    planner = policies.make("mtp-adaptive", cfg, base_horizon=2, time_budget=None)
    planner.reset()
    seen = []
    while True:
        action = planner.act(obs, info)  # updates the tracker to this observation first
        left = cfg.max_ticks - planner.tracker.tick
        assert action == planner.plan(planner.tracker.belief, horizon=max(1, left)).action
        seen.append(left)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert seen[0] == 30 and seen == sorted(seen, reverse=True) and len(set(seen)) == len(seen)
    with pytest.raises(ValueError, match=r"mtp-adaptive\.candidates=0"):
        policies.make("mtp-adaptive", cfg, candidates=0)


def test_act_reads_flat_observations_too():
    import restaurant_marl
    cfg = RestaurantConfig(n_tables=2, enable_ask=True)
    actions = {}
    for mode in ("dict", "flat"):
        env = restaurant_marl.RobotEnv(config=cfg, obs_mode=mode, include_belief=True)
        policy = policies.make("greedy", cfg)
        obs, info = env.reset(seed=3)
        policy.reset()
        taken, done = [], False
        while not done:
            taken.append(policy.act(obs, info))
            obs, _, term, trunc, info = env.step(taken[-1])
            done = term or trunc
        actions[mode] = taken
    assert actions["dict"] == actions["flat"] and len(actions["dict"]) > 5


@pytest.mark.parametrize("cfg", [RestaurantConfig(n_tables=5), RestaurantConfig(n_tables=4, enable_ask=True),
                                 RestaurantConfig(n_tables=3, arrival_prob=0.2, time_max=6),
                                 RestaurantConfig(n_tables=5, goto_accrues_wait_penalty=True)],
                         ids=["N5", "N4-ask", "N3-arrivals", "N5-accrue"])
def test_mtp_bounds_are_admissible(cfg):
    """The bounds MTP prunes with are never below what they bound: each first action's first bound
    its exact Q-gain; the quick and the refined bound the exact gain, at the root and after every
    first action (docs/planners.md, steps 3-4)."""
    from policies.mtp import GainSearch
    planner = policies.make("mtp", cfg, horizon=4)
    checked = 0
    for belief in mid_episode_beliefs(cfg, 6, seed=21):
        for h in (2, 3, 4):
            search = GainSearch(planner, belief, target=h, depth=h)
            nodes = [(0, belief.robot, {})]
            first = search.bounds.first_bounds(0, belief.robot, {})
            for a in planner.model.legal_actions(belief):
                if first(a) is None:  # does not fit in h ticks
                    continue
                move = search.move(0, belief.robot, {}, a)
                nodes += [(move.ticks, c.robot, c.touched) for c in move.children]
                q = move.delta + planner.discount ** move.ticks * sum(
                    c.p * search.gain(move.ticks, c.robot, c.touched) for c in move.children)
                assert first(a) >= q - 1e-9 * max(1.0, abs(q))  # the bound an action enters with
                assert move.bound >= q - 1e-9 * max(1.0, abs(q))  # the quick bound of the move
            for t, robot, touched in nodes:
                exact = search.gain(t, robot, touched)
                tolerance = 1e-9 * max(1.0, abs(exact))
                assert search.bounds.gain_bound(t, robot, touched) >= exact - tolerance
                assert search.bounds.quick_bound(t, robot, touched) >= exact - tolerance
                checked += exact > 0
    assert checked > 20  # the bounds were tested where there is something to gain


@pytest.mark.parametrize("cfg", [RestaurantConfig(n_tables=5), RestaurantConfig(n_tables=4, enable_ask=True)],
                         ids=["N5", "N4-ask"])
def test_mtp_node_above_its_floor_is_exact_and_below_it_is_bounded(cfg):
    """A node asked to beat a floor returns its exact gain when the gain is above the floor, and
    otherwise an upper bound no higher than the floor, memo or not (docs/planners.md, step 4)."""
    from policies.mtp import GainSearch
    planner = policies.make("mtp", cfg, horizon=4)
    cut_short = 0
    for belief in mid_episode_beliefs(cfg, 5, seed=8):
        exact_search = GainSearch(planner, belief, target=4, depth=4)
        exact = exact_search.gain(0, belief.robot, {})
        shared = GainSearch(planner, belief, target=4, depth=4)  # one memo across the floors
        for offset in (5.0, 1.0, 1e-6, -1e-6, -1.0, 0.5, -5.0, -math.inf):
            floor = exact + offset
            for search in (shared, GainSearch(planner, belief, target=4, depth=4)):
                value, known = search.gain_above(0, belief.robot, {}, floor)
                if known:
                    assert value == pytest.approx(exact, rel=1e-12, abs=1e-12)
                else:
                    assert exact <= floor and exact - 1e-9 <= value <= floor
                    cut_short += 1
    assert cut_short > 5  # floors above the gain did stop searches early


@pytest.mark.parametrize("cfg", [RestaurantConfig(n_tables=4), RestaurantConfig(n_tables=3, enable_ask=True),
                                 RestaurantConfig(n_tables=3, arrival_prob=0.2, time_max=6)],
                         ids=["N4", "N3-ask", "N3-arrivals"])
def test_mtp_memo_kept_across_decisions_never_changes_a_plan(cfg):
    """One planner over many beliefs and horizons (its single-table memo kept, then trimmed) plans
    exactly as a fresh planner per decision: same action, value and Q-values."""
    kept = policies.make("mtp", cfg)
    adaptive = policies.make("mtp-adaptive", cfg, horizon=6, time_budget=None, base_horizon=3)
    for k, belief in enumerate(mid_episode_beliefs(cfg, 8, seed=13)):
        h = 2 + k % 3
        if k == 5:
            kept.tables.trim(limit=0)  # forgetting changes nothing either
        fresh = policies.make("mtp", cfg).plan(belief, horizon=h)
        again = kept.plan(belief, horizon=h)
        assert (again.action, again.value, again.q_values) == (fresh.action, fresh.value, fresh.q_values)
        fresh_a = policies.make("mtp-adaptive", cfg, horizon=6, time_budget=None, base_horizon=3).plan(belief)
        again_a = adaptive.plan(belief)
        assert (again_a.action, again_a.lower, again_a.upper) == (fresh_a.action, fresh_a.lower, fresh_a.upper)
    assert len(kept.tables) > 0
