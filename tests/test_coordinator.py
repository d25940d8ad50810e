"""The coordinator: exact episode traces and the joint rules M1-M7, M12-M15, E1-E2."""

import numpy as np
import pytest

from restaurant_marl import (NOOP, Coordinator, IllegalActionError, Kind, RestaurantConfig,
                             action_name, decode_action, encode_action)
from restaurant_marl.belief import propagate
from restaurant_marl.robot import goto_duration
from restaurant_marl.table import Tick

GOTO, SERVE, FNR, BE_BACK, ASK = Kind


def serve_or_noop(c: Coordinator, table: int = 0) -> int:
    a = encode_action(c.config, SERVE, table)
    return a if c.action_mask()[a] else NOOP


# -- exact traces ------------------------------------------------------------------------
def test_M10_M11_sixteen_noop_ticks_of_a_fresh_restaurant(default_config):
    c = Coordinator(default_config, seed=0)
    rewards, sats = [], []
    for _ in range(16):
        r = c.step(NOOP)
        assert r.ticks == 1 and r.tick_rewards == (r.reward,)
        rewards.append(r.table_rewards)
        sats.append([c.table_state(i)["sat"] for i in range(3)])
    per_table = [0.0] * 8 + [-(1.4 ** 8), -(1.4 ** 9), -(1.4 ** 10)] + [-(1.7 ** 10)] * 3 + [-1024.0] * 2
    assert [r[0] for r in rewards] == per_table
    assert all(r[0] == r[1] == r[2] for r in rewards)
    assert [s[0] for s in sats] == [5, 5, 4, 4, 4, 3, 3, 3, 2, 2, 2, 1, 1, 1, 0, 0]
    assert [c.table_state(i)["tq"] for i in range(3)] == [15, 15, 15]
    assert np.array_equal(c.belief(0), [1, 0, 0, 0, 0, 0])


FULL_SERVICE = [  # (action, request, food, water, cook, hand, ts, tq, reward) for p_up = 0
    ("goto", 1, 0, 0, 0, 1, 0, 2, -7 / 3),
    ("serve", 2, 0, 0, 0, 1, 0, 0, 15.0),
    ("serve", 3, 0, 0, 0, 1, 0, 0, 15.0),
    ("noop", 3, 0, 0, 0, 1, 0, 1, -1.0),
    ("noop", 3, 0, 0, 1, 1, 0, 2, -1.7),
    ("noop", 3, 0, 0, 1, 1, 0, 3, -4.0),
    ("noop", 3, 0, 0, 2, 1, 0, 4, -8.0),
    ("serve", 4, 1, 0, 2, 1, 0, 0, 30.0),
    ("serve", 5, 1, 1, 2, 1, 0, 0, 30.0),
    ("noop", 5, 1, 1, 2, 1, 1, 0, 0.0),
    ("noop", 5, 2, 2, 2, 1, 2, 0, 0.0),
    ("noop", 5, 2, 2, 2, 1, 3, 0, 0.0),
    ("noop", 5, 3, 3, 2, 1, 4, 0, 0.0),
    ("serve", 6, 3, 3, 2, 1, 4, 0, 30.0),
    ("serve", 7, 3, 3, 2, 1, 4, 0, 30.0),
    ("serve", 8, 3, 3, 2, 0, 4, 0, 30.0),
    ("serve", 0, 0, 0, 0, 0, 0, 0, 30.0),
]


def test_M6_to_M11_E1_full_service_of_one_table_exact(one_table):
    """N = 1, time_max 5 (odd; q = 6 > time_max while waiting for food), no luck (p_up = 0)."""
    c = Coordinator(one_table.replace(p_up=0.0, p_up_very_unsatisfied=0.0), seed=0)
    for step, (what, request, food, water, cook, hand, ts, tq, reward) in enumerate(FULL_SERVICE):
        action = encode_action(c.config, GOTO, 0) if what == "goto" else serve_or_noop(c)
        assert action_name(c.config, action).lower().startswith(what), step
        r = c.step(action)
        s = c.table_state(0)
        assert (s["request"], s["food"], s["water"], s["cook"], s["hand"], s["ts"], s["tq"]) == \
            (request, food, water, cook, hand, ts, tq), step
        assert r.reward == pytest.approx(reward, abs=1e-12), step
        assert r.terminated == (step == len(FULL_SERVICE) - 1)
    assert c.tick == 18 and c.done
    assert [c.table_state(0)["sat"]] == [0]


def test_B3_full_service_observed_trace_is_the_same_with_luck(one_table):
    """Observed variables never depend on sat: the default p_up gives the same observed trace."""
    c = Coordinator(one_table, seed=5)
    for what, request, food, water, cook, hand, ts, tq, _ in FULL_SERVICE:
        c.step(encode_action(c.config, GOTO, 0) if what == "goto" else serve_or_noop(c))
        s = c.table_state(0)
        assert (s["request"], s["food"], s["water"], s["cook"], s["hand"], s["ts"], s["tq"]) == \
            (request, food, water, cook, hand, ts, tq)


# -- M1-M7 -----------------------------------------------------------------------------
def test_M1_M3_reset_state(default_config):
    c = Coordinator(default_config, seed=3)
    assert c.robot_position == (0, 0) and c.tick == 0
    for i in range(3):
        assert dict(c.table_state(i)) == dict(sat=5, food=0, water=0, cook=0, request=1, hand=1,
                                              ts=0, tr=0, tq=0)
        assert np.array_equal(c.belief(i), [0, 0, 0, 0, 0, 1])


def test_M3_initial_satisfaction_distribution_is_sampled_seeded():
    """3000 parties; tolerance 0.04 is over 4 standard errors of a 0.5 share."""
    cfg = RestaurantConfig(n_tables=30, initial_satisfaction=(0, 0, 0, 0.5, 0.5, 0))
    sats = []
    for seed in range(100):
        c = Coordinator(cfg, seed=seed)
        sats += [c.table_state(i)["sat"] for i in range(30)]
        assert np.allclose(c.belief(0), cfg.initial_sat_distribution)
    assert set(sats) == {3, 4} and abs(np.mean(np.array(sats) == 3) - 0.5) < 0.04


def test_M4_index_scheme_round_trips():
    for ask in (False, True):
        cfg = RestaurantConfig(n_tables=4, enable_ask=ask)
        k = 5 if ask else 4
        for table in range(4):
            for kind in list(Kind)[:k]:
                a = encode_action(cfg, kind, table)
                assert a == 1 + table * k + int(kind)
                assert decode_action(cfg, a) == (kind, table)
        assert decode_action(cfg, NOOP) == (None, None)
    with pytest.raises(ValueError, match="enable_ask"):
        encode_action(RestaurantConfig(), ASK, 0)


def test_M5_mask_at_the_door_and_at_a_table(default_config):
    c = Coordinator(default_config, seed=0)
    assert [action_name(default_config, a) for a in np.flatnonzero(c.action_mask())] == \
        ["NOOP", "GOTO(0)", "GOTO(1)", "GOTO(2)"]
    assert c.action_mask().dtype == np.int8 and c.action_mask().shape == (13,)
    c.step(encode_action(default_config, GOTO, 1))
    assert [action_name(default_config, a) for a in np.flatnonzero(c.action_mask())] == \
        ["NOOP", "GOTO(0)", "SERVE(1)", "BE_BACK(1)", "GOTO(2)"]


def test_M5_food_not_ready_and_ask_legality():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), enable_ask=True,
                           p_up=0.0, p_up_very_unsatisfied=0.0)
    c = Coordinator(cfg, seed=0)
    c.step(encode_action(cfg, GOTO, 0))
    c.step(encode_action(cfg, SERVE, 0))
    c.step(encode_action(cfg, SERVE, 0))  # request 3, cook 0
    names = [action_name(cfg, a) for a in np.flatnonzero(c.action_mask())]
    assert names == ["NOOP", "FOOD_NOT_READY(0)", "BE_BACK(0)", "ASK(0)"]


@pytest.mark.parametrize("dist,ticks", [(1, 1), (6, 1), (7, 2), (13, 2), (14, 3), (20, 3)])
def test_M6_goto_duration_integer_ceiling(default_config, dist, ticks):
    target = (min(dist, 10), max(0, dist - 10))
    assert goto_duration(default_config, (0, 0), target) == ticks


def test_M6_M7_goto_ticks_and_other_tables_live_under_noop(default_config):
    moving, idle = Coordinator(default_config, seed=1), Coordinator(default_config, seed=1)
    r = moving.step(encode_action(default_config, GOTO, 2))  # (0,0) -> (5,9): dist 14, 3 ticks
    for _ in range(3):
        idle.step(NOOP)
    assert r.ticks == 3 and len(r.tick_rewards) == 3 and moving.tick == 3
    assert moving.robot_position == (5, 9)
    for i in (0, 1):
        assert dict(moving.table_state(i)) == dict(idle.table_state(i))
    assert r.table_rewards[2] == pytest.approx(-14 / 3)
    assert r.tick_rewards[0] == pytest.approx(-14 / 3)  # GOTO's cost is in the first tick (M7)
    assert r.reward == pytest.approx(sum(r.table_rewards)) == pytest.approx(sum(r.tick_rewards))


def test_M11_goto_accrues_wait_penalty_flag():
    cfg = RestaurantConfig(n_tables=1, table_positions=((10, 10),), time_max=2, level_drop="each")
    plain = Coordinator(cfg, seed=0).step(1)
    accrue = Coordinator(cfg.replace(goto_accrues_wait_penalty=True), seed=0).step(1)
    assert plain.tick_rewards == (-20 / 3, 0.0, 0.0)
    # sat 5 -> 3 -> 0 -> 0 (floor(5 tq / 2) levels); penalties -(2 ** t) with t the pre-tick tq
    assert accrue.tick_rewards == (-20 / 3, -2.0, -4.0)


# -- M12-M15 ---------------------------------------------------------------------------
def test_M12_observations_hide_sat(default_config):
    c = Coordinator(default_config, seed=0)
    assert all(len(o) == 8 for o in c.observations())
    assert c.belief_state().tables[0].obs == c.observations()[0]


def test_M13_ask_reading_and_bayes_posterior():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), enable_ask=True,
                           initial_satisfaction=(0, 0, 0, 0.5, 0.5, 0))
    c = Coordinator(cfg, seed=11)
    c.step(encode_action(cfg, GOTO, 0))
    before = c.belief_state().tables[0]
    r = c.step(encode_action(cfg, ASK, 0))
    prior = np.array(propagate(before, c.table_model.transition(before.obs, Tick.ASK)).sat)
    assert np.allclose(prior, [0, 0.5, 0.5, 0, 0, 0])  # time_max 5: GOTO and ASK ticks each drop sat
    assert 0 <= r.reading <= 5 and c.readings == (r.reading,)
    like = np.array([c.table_model.reading_likelihood(r.reading, s) for s in range(6)])
    expected = prior * like / (prior * like).sum()
    assert np.allclose(c.belief(0), expected, atol=1e-12)
    assert c.step(NOOP).reading == -1 and c.readings == (-1,)


def test_M15_raise_names_action_reason_and_legal_actions_and_leaves_state(default_config):
    c = Coordinator(default_config, seed=0)
    before = (c.tick, c.robot_position, c.table_states().tolist(), c.belief_state())
    with pytest.raises(IllegalActionError, match=r"SERVE\(0\).*not at table 0.*Legal actions: 0=NOOP"):
        c.step(encode_action(default_config, SERVE, 0))
    with pytest.raises(IllegalActionError, match="out of range"):
        c.step(99)
    with pytest.raises(IllegalActionError, match="not an int"):
        c.step("serve")
    with pytest.raises(ValueError, match="illegal action"):  # M15: a ValueError, for callers that catch those
        c.step(True)
    assert (c.tick, c.robot_position, c.table_states().tolist(), c.belief_state()) == before


def test_M15_penalize_acts_as_noop_plus_penalty(default_config):
    cfg = default_config.replace(illegal_action="penalize", illegal_reward=-7.0)
    bad, good = Coordinator(cfg, seed=4), Coordinator(cfg, seed=4)
    r = bad.step(encode_action(cfg, SERVE, 2))
    g = good.step(NOOP)
    assert r.illegal and not g.illegal and r.action == NOOP
    assert r.reward == g.reward - 7.0 and r.tick_rewards == (g.tick_rewards[0] - 7.0,)
    assert r.table_rewards == g.table_rewards
    assert bad.table_states().tolist() == good.table_states().tolist()
    assert bad.step(-3).illegal


# -- episodes --------------------------------------------------------------------------
def test_E1_truncation_at_max_ticks():
    c = Coordinator(RestaurantConfig(max_ticks=5), seed=0)
    results = [c.step(NOOP) for _ in range(5)]
    assert [r.truncated for r in results] == [False] * 4 + [True]
    assert not any(r.terminated for r in results)
    with pytest.raises(RuntimeError, match="reset"):
        c.step(NOOP)


def test_M14_arrivals_seat_new_parties_and_reset_the_belief():
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), arrival_prob=1.0,
                           p_up=0.0, p_up_very_unsatisfied=0.0)
    c = Coordinator(cfg, seed=0)
    c.step(encode_action(cfg, GOTO, 0))
    for what, *_ in FULL_SERVICE[1:]:
        r = c.step(serve_or_noop(c))
    assert not r.terminated  # arrivals on: the episode never terminates (E1)
    assert c.table_state(0)["request"] == 1 and c.table_state(0)["sat"] == 5
    assert np.array_equal(c.belief(0), cfg.initial_sat_distribution)


def test_M14_arrival_rate_seeded():
    """Empty tables reseat at rate 0.2 per tick: over 4000 table-ticks, tolerance 0.03 (> 4.7 s.e.)."""
    cfg = RestaurantConfig(n_tables=1, table_positions=((1, 0),), arrival_prob=0.2,
                           p_up=0.0, p_up_very_unsatisfied=0.0, max_ticks=10**6)
    c = Coordinator(cfg, seed=2)
    c.step(encode_action(cfg, GOTO, 0))
    seated = waited = 0
    while waited < 4000:
        if c.table_state(0)["request"] == 0:
            waited += 1
            c.step(NOOP)
            seated += c.table_state(0)["request"] == 1
        else:
            c.step(serve_or_noop(c))
    assert abs(seated / waited - 0.2) < 0.03


def play(cfg, seed, decisions=200):
    c = Coordinator(cfg, seed=seed)
    rng = np.random.default_rng(seed + 1000)
    trace = []
    for _ in range(decisions):
        if c.done:
            break
        a = int(rng.choice(np.flatnonzero(c.action_mask())))
        r = c.step(a)
        trace.append((a, r, c.table_states().tolist(), c.belief_state()))
    return trace


@pytest.mark.parametrize("cfg", [RestaurantConfig(), RestaurantConfig(enable_ask=True, arrival_prob=0.1)])
def test_E2_same_config_and_seed_same_trajectory(cfg):
    assert play(cfg, 9) == play(cfg, 9)
    assert play(cfg, 9) != play(cfg, 10)


def seeded_episode(c: Coordinator) -> list:
    """A whole episode of a fixed rule (the lowest legal action but NOOP): the seed alone decides
    the initial sats (M3), every M8 rise, ASK reading (M13) and arrival (M14)."""
    trace = []
    while not c.done:
        legal = np.flatnonzero(c.action_mask())
        r = c.step(int(legal[1]) if len(legal) > 1 else NOOP)
        trace.append((r.reward, r.reading, c.table_states().tolist()))
    return trace


def test_E2_reset_with_seed_replays_and_reset_without_carries_on():
    cfg = RestaurantConfig(enable_ask=True, arrival_prob=0.05, initial_satisfaction=(0, 0, 0.2, 0.3, 0.3, 0.2),
                           max_ticks=120)
    c = Coordinator(cfg, seed=0)
    first = seeded_episode(c)
    c.reset()  # no seed: the generator carries on into a new episode
    carried = seeded_episode(c)
    c.reset(seed=0)
    assert seeded_episode(c) == first
    c.reset(seed=1)
    assert seeded_episode(c) != first
    again = Coordinator(cfg, seed=0)
    seeded_episode(again)
    again.reset()
    assert seeded_episode(again) == carried != first
