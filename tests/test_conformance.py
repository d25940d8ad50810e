"""Random play of thousands of decisions, every one checked against an independent reading of the
spec (``spec_oracle``): masks (M5), durations (M6), states and rewards (M7-M11, M14) and exact
beliefs (B1, M13), over configs that switch on every option."""

import itertools

import numpy as np
import pytest

import spec_oracle as oracle
from restaurant_marl import Coordinator, Kind, RestaurantConfig, decode_action
from restaurant_marl.table import OBS_FIELDS

CONFIGS = {
    "default": RestaurantConfig(),
    "ask": RestaurantConfig(enable_ask=True, ask_accuracy=0.7),
    "arrivals": RestaurantConfig(arrival_prob=0.15, max_ticks=400),
    "goto-accrues": RestaurantConfig(goto_accrues_wait_penalty=True, n_tables=4),
    "one-table": RestaurantConfig(n_tables=1),
    "odd-time-max": RestaurantConfig(time_max=7, n_tables=2, enable_ask=True,
                                     initial_satisfaction=(0.1, 0.1, 0.2, 0.2, 0.2, 0.2)),
    "each-level": RestaurantConfig(n_tables=1, level_drop="each", arrival_prob=0.3, enable_ask=True),
    "penalize": RestaurantConfig(illegal_action="penalize", n_tables=2, sat_max=3),
}
RANGES = dict(food=(0, 3), water=(0, 3), cook=(0, 2), request=(0, 8), hand=(0, 1))


def oracle_mask(cfg, robot, states):
    mask = [1]
    for i, s in enumerate(states):
        here = tuple(robot) == cfg.table_positions[i]
        serveable = s["request"] != 0 and (s["request"] != 3 or s["cook"] == 2) and \
            (s["request"] != 5 or (s["food"] == 3 and s["water"] == 3))
        kinds = [not here and s["request"] != 0, here and serveable,
                 here and s["request"] == 3 and s["cook"] < 2, here and s["hand"] == 1]
        if cfg.enable_ask:
            kinds.append(here and s["hand"] == 1)
        mask += [int(k) for k in kinds]
    return mask


def branches(cfg, state, action, ticks, first_bonus):
    """Every (end state, per-tick rewards) the spec allows for one table."""
    out = [(state, [])]
    for k in range(ticks):
        nxt = []
        for s, rewards in out:
            for sat1 in oracle.m8_support(cfg, s, action):
                s2, r = oracle.tick(cfg, s, action, sat1)
                r += first_bonus if k == 0 else 0.0
                nxt.append((s2, rewards + [r]))
                if s2["request"] == 0 and cfg.arrival_prob > 0:
                    for sat0, p in enumerate(cfg.initial_sat_distribution):
                        if p > 0:
                            party = dict({key: 0 for key in OBS_FIELDS}, request=1, hand=1, sat=sat0)
                            nxt.append((party, rewards + [r]))
        out = nxt
    return out


def check_decision(c: Coordinator, action: int):
    cfg = c.config
    states = [dict(c.table_state(i)) for i in range(cfg.n_tables)]
    beliefs = [c.belief(i) for i in range(cfg.n_tables)]
    robot = c.robot_position
    assert c.action_mask().tolist() == oracle_mask(cfg, robot, states)
    legal = bool(c.action_mask()[action]) if 0 <= action < cfg.n_actions else False
    r = c.step(action)
    kind, target = decode_action(cfg, r.action)
    assert r.illegal == (not legal)
    dist = 0 if kind != Kind.GOTO else sum(abs(a - b) for a, b in zip(robot, cfg.table_positions[target]))
    ticks = 1 if kind != Kind.GOTO else min(3, max(1, -(-3 * dist // cfg.dist_max)))
    assert r.ticks == ticks == len(r.tick_rewards)
    names = {Kind.GOTO: "TRAVEL", Kind.SERVE: "SERVE", Kind.FOOD_NOT_READY: "FNR",
             Kind.BE_BACK: "BE_BACK", Kind.ASK: "ASK"}
    per_tick = np.zeros(ticks)
    for i, pre in enumerate(states):
        act = names[kind] if i == target else "NOOP"
        bonus = -dist / 3 if (i == target and kind == Kind.GOTO) else 0.0
        post = dict(c.table_state(i))
        matches = [rw for s2, rw in branches(cfg, pre, act, ticks, bonus) if s2 == post]
        assert matches, (i, pre, act, post)
        assert len({tuple(m) for m in matches}) == 1
        per_tick += matches[0]
        assert np.isclose(r.table_rewards[i], sum(matches[0]), rtol=0, atol=1e-9)
        for key, (lo, hi) in RANGES.items():  # M2
            assert lo <= post[key] <= hi
        assert 0 <= post["sat"] <= cfg.sat_max
        assert all(0 <= post[k] <= cfg.time_max for k in ("ts", "tr", "tq"))
        assert (post["hand"] == 1) == (post["request"] not in (0, 8))
        if post["request"] == 0:
            assert all(post[k] == 0 for k in OBS_FIELDS)
        # B1: the belief is the exact filter
        obs = {k: pre[k] for k in OBS_FIELDS}
        b = beliefs[i]
        for _ in range(ticks):
            b_next = oracle.belief_tick(cfg, obs, b, act)
            obs = {k: v for k, v in oracle.tick(cfg, dict(obs, sat=0), act, None)[0].items() if k != "sat"}
            b = b_next
        if obs["request"] == 0 and post["request"] == 1:  # M14: a new party, a fresh belief
            b = np.array(cfg.initial_sat_distribution)
        if i == target and kind == Kind.ASK:
            b = oracle.ask_posterior(cfg, b, r.reading)
        got = c.belief(i)
        assert np.allclose(got, b, rtol=0, atol=1e-9), (i, got, b)
        assert abs(got.sum() - 1) < 1e-9 and got[post["sat"]] > 0
    penalty = cfg.illegal_reward if r.illegal else 0.0
    per_tick[0] += penalty
    assert np.allclose(r.tick_rewards, per_tick, rtol=0, atol=1e-9)
    assert np.isclose(r.reward, sum(r.table_rewards) + penalty, rtol=1e-12, atol=1e-9)
    assert np.isclose(r.reward, sum(r.tick_rewards), rtol=1e-12, atol=1e-9)
    if kind == Kind.ASK:
        assert 0 <= r.reading <= cfg.sat_max
        assert abs(r.reading - c.table_state(target)["sat"]) <= 1
    else:
        assert r.reading == -1
    empty = all(c.table_state(i)["request"] == 0 for i in range(cfg.n_tables))
    assert r.terminated == (empty and cfg.arrival_prob == 0)  # E1
    assert r.truncated == (not r.terminated and c.tick >= cfg.max_ticks)
    return r


@pytest.mark.parametrize("name", list(CONFIGS))
def test_random_play_never_leaves_the_spec(name):
    cfg = CONFIGS[name]
    rng = np.random.default_rng(list(CONFIGS).index(name))
    c = Coordinator(cfg, seed=17)
    decisions = 0
    for episode in itertools.count():
        c.reset(seed=episode)
        while not c.done:
            legal = np.flatnonzero(c.action_mask())
            # prefer acting over NOOP so episodes progress; penalize mode also tries illegal actions
            if cfg.illegal_action == "penalize" and rng.random() < 0.1:
                action = int(rng.integers(-2, cfg.n_actions + 2))
            else:
                action = int(rng.choice(legal[1:])) if len(legal) > 1 and rng.random() < 0.9 else 0
            check_decision(c, action)
            decisions += 1
        if decisions >= 1500:
            break
    assert decisions >= 1500
