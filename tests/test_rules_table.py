"""One table's rules, M8-M11 and M13, on hand-built states: exact values per rule."""

import numpy as np
import pytest

from restaurant_marl import RestaurantConfig, TableModel, Tick
from restaurant_marl.table import EMPTY, NEW_PARTY, can_serve

# observed tuple: (food, water, cook, request, hand, ts, tr, tq)


def obs(food=0, water=0, cook=0, request=1, hand=1, ts=0, tr=0, tq=0):
    return (food, water, cook, request, hand, ts, tr, tq)


@pytest.fixture
def model(default_config):
    return TableModel(default_config)


# -- M8 -------------------------------------------------------------------------------
def test_M8_serve_moves_sat_up_by_the_spec_probabilities(model):
    tr = model.transition(obs(request=1, tq=4), Tick.SERVE)
    assert tr.up and tr.drop == 0
    assert tr.moves[0] == ((0, 0.7), (1, 0.3))
    assert tr.moves[3] == ((3, pytest.approx(0.4)), (4, 0.6))
    assert tr.moves[5] == ((5, 1.0),)


@pytest.mark.parametrize("tick", [Tick.FOOD_NOT_READY, Tick.BE_BACK])
def test_M8_communication_raises_sat_too(model, tick):
    tr = model.transition(obs(request=3, tq=0), tick)
    assert tr.up


@pytest.mark.parametrize("tick", [Tick.NOOP, Tick.ASK, Tick.TRAVEL])
def test_M8_noop_ask_and_travel_never_raise_sat(model, tick):
    assert not model.transition(obs(request=2, tq=0), tick).up


def test_M8_needs_a_raised_hand(model):
    assert not model.transition(obs(request=8, hand=0), Tick.SERVE).up


def test_M8_sampled_rates_match_the_probabilities_seeded():
    """20 000 draws each; tolerance 0.015 is over 4.5 standard errors (<= 0.0035)."""
    model = TableModel(RestaurantConfig())
    tr = model.transition(obs(request=1), Tick.SERVE)
    rng = np.random.default_rng(123)
    n = 20_000
    for sat, p in [(0, 0.3), (2, 0.6), (4, 0.6)]:
        ups = sum(model.sample_sat(sat, tr, rng) == sat + 1 for _ in range(n))
        assert abs(ups / n - p) < 0.015
    assert {model.sample_sat(5, tr, rng) for _ in range(200)} == {5}


# -- M9 -------------------------------------------------------------------------------
@pytest.mark.parametrize("pre,post", [
    (obs(request=1, tq=3), obs(request=2)),
    (obs(request=2, tq=3, cook=1, tr=4), obs(request=3)),
    (obs(request=3, tq=11, cook=2, tr=2), obs(request=4, food=1, cook=2, tr=2)),
    (obs(request=4, food=2, ts=7, cook=2), obs(request=5, food=2, water=1, cook=2)),
    (obs(request=5, food=3, water=3, ts=10, tq=2), obs(request=6, food=3, water=3, ts=10)),
    (obs(request=6, food=3, water=3, tq=1), obs(request=7, food=3, water=3)),
    (obs(request=7, food=3, water=3, tq=1), obs(request=8, food=3, water=3, hand=0)),
    (obs(request=8, food=3, water=3, hand=0), EMPTY),
])
def test_M9_serve_advances_the_request(model, pre, post):
    assert model.transition(pre, Tick.SERVE).next_obs == post


def test_M9_serveable_requests(model):
    assert can_serve(obs(request=1)) and can_serve(obs(request=8, hand=0))
    assert not can_serve(obs(request=3, cook=1)) and can_serve(obs(request=3, cook=2))
    assert not can_serve(obs(request=5, food=3, water=2)) and can_serve(obs(request=5, food=3, water=3))
    assert not can_serve(EMPTY)


# -- M10 ------------------------------------------------------------------------------
def drop_ticks(model, start, ticks, tick=Tick.NOOP):
    """Ticks (1-based) at which sat drops, and the observed states passed through."""
    drops, o, seen = [], start, []
    for k in range(1, ticks + 1):
        tr = model.transition(o, tick)
        if tr.drop:
            drops.append(k)
        o = tr.next_obs
        seen.append(o)
    return drops, seen


def test_M10_sat_drops_at_integer_thresholds_default(model):
    drops, seen = drop_ticks(model, NEW_PARTY, 17)
    assert drops == [3, 6, 9, 12, 15]  # time_max 15 / sat_max 5
    assert [o[7] for o in seen] == list(range(1, 16)) + [15, 15]  # tq capped at time_max


def test_M10_waiting_for_food_sours_faster(model):
    drops, seen = drop_ticks(model, obs(request=3), 15)
    assert drops == [3, 5, 8, 10, 13, 15]  # floor(tq * 6 / 15) grows
    assert [o[2] for o in seen] == [0, 0, 0, 0, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2]  # cook
    assert [o[6] for o in seen] == [0] * 10 + [1, 2, 3, 4, 5]  # tr: ticks that start with cook 2


def test_M10_odd_time_max_thresholds():
    model = TableModel(RestaurantConfig(time_max=7))
    assert drop_ticks(model, NEW_PARTY, 8)[0] == [2, 3, 5, 6, 7]  # floor(5 tq / 7)
    eating = drop_ticks(model, obs(request=4, food=1), 7)[1]
    assert [o[0] for o in eating] == [1, 1, 2, 2, 3, 3, 3]  # floor(3 ts / 7) grows at 3, 5
    assert [o[5] for o in eating] == [1, 2, 3, 4, 5, 5, 5]  # not busy once food is 3


def test_M10_one_table_q_above_time_max_level_drop_once_and_each(one_table):
    once = TableModel(one_table)
    assert once.transition(obs(request=3, tq=4), Tick.NOOP).drop == 1
    each = TableModel(one_table.replace(level_drop="each"))
    assert each.transition(obs(request=3, tq=4), Tick.NOOP).drop == 2  # floor(30/5) - floor(24/5)
    assert [each.transition(obs(request=3, tq=t), Tick.NOOP).drop for t in range(5)] == [1, 1, 1, 1, 2]


def test_M10_busy_tables_do_not_wait(model):
    tr = model.transition(obs(request=4, food=1, ts=0, tq=3), Tick.NOOP)
    assert tr.drop == 0 and tr.next_obs == obs(request=4, food=1, ts=1, tq=3)


def test_M10_counters_reset_by_M9_do_not_advance_that_tick(model):
    assert model.transition(obs(request=1, tq=8), Tick.SERVE).next_obs[7] == 0
    assert model.transition(obs(request=3, cook=2, tq=12), Tick.SERVE).next_obs[5] == 0
    assert model.transition(obs(request=2, tr=5, cook=2), Tick.SERVE).next_obs[6] == 0


def test_M10_ts_caps_at_time_max(model):
    tr = model.transition(obs(request=5, food=3, water=2, ts=15), Tick.NOOP)
    assert tr.next_obs[5] == 15


def test_M10_empty_table_does_nothing(model):
    tr = model.transition(EMPTY, Tick.NOOP)
    assert tr.next_obs == EMPTY and tr.expected == (0.0,) * 6


# -- M11 ------------------------------------------------------------------------------
def test_M11_serve_reward(model):
    tr = model.transition(obs(request=1, tq=9), Tick.SERVE)
    assert tr.reward[2] == (30.0, 25.0, 20.0, 15.0, 10.0, 5.0)  # 5 * (5 - sat' + 1) by sat'
    assert tr.expected[2] == pytest.approx(0.4 * 20.0 + 0.6 * 15.0)


def test_M11_waiting_penalty_uses_capped_pre_tick_tq(model):
    tr = model.transition(obs(request=2, tq=12), Tick.NOOP)  # t = min(12, 10)
    assert tr.reward[3][0] == -(2.0 ** 10)
    assert tr.reward[3][1] == -(1.7 ** 10)
    assert tr.reward[3][2] == -(1.4 ** 10)
    assert tr.reward[3][3] == 0.0


def test_M11_bonus_when_communication_lifts_sat(model):
    tr = model.transition(obs(request=3, tq=0), Tick.BE_BACK)
    assert tr.reward[3][4] == 1.0 and tr.reward[4][4] == 0.0 and tr.reward[2][3] == 1.0
    assert tr.reward[1][2] == -1.0  # sat' = 2 while waiting: -(1.4 ** 0)


def test_M11_no_penalty_when_not_waiting_in_the_pre_state(model):
    tr = model.transition(obs(request=4, food=1, ts=2, tq=5), Tick.NOOP)
    assert tr.reward[0][0] == 0.0


def test_M11_travel_earns_nothing_unless_goto_accrues_wait_penalty(model, default_config):
    o = obs(request=2, tq=10)
    assert model.transition(o, Tick.TRAVEL).reward[1] == (0.0,) * 6
    accrue = TableModel(default_config.replace(goto_accrues_wait_penalty=True))
    assert accrue.transition(o, Tick.TRAVEL).reward == accrue.transition(o, Tick.NOOP).reward


def test_M11_shorter_penalty_bases_generalise():
    model = TableModel(RestaurantConfig(penalty_bases=(3.0,)))
    tr = model.transition(obs(request=1, tq=2), Tick.BE_BACK)
    assert tr.reward[0][0] == -9.0 and tr.reward[0][1] == 1.0 and tr.reward[1][1] == 0.0


# -- M13 ------------------------------------------------------------------------------
def test_M13_reading_likelihood(model):
    L = model.reading_likelihood
    assert L(0, 0) == 0.8 and L(1, 0) == pytest.approx(0.2)
    assert L(2, 3) == pytest.approx(0.1) and L(4, 3) == pytest.approx(0.1) and L(3, 3) == 0.8
    assert L(4, 5) == pytest.approx(0.2) and L(0, 3) == 0.0
    for s in range(6):
        assert sum(L(z, s) for z in range(6)) == pytest.approx(1.0, abs=1e-12)
        assert model.readings(s) == tuple((z, L(z, s)) for z in range(6) if L(z, s) > 0)


def test_M13_sampled_readings_seeded(model):
    """20 000 readings of sat 3; tolerance 0.015 is over 5 standard errors."""
    rng = np.random.default_rng(7)
    z = np.array([model.sample_reading(3, rng) for _ in range(20_000)])
    assert abs(np.mean(z == 3) - 0.8) < 0.015
    assert abs(np.mean(z == 2) - 0.1) < 0.015 and abs(np.mean(z == 4) - 0.1) < 0.015
    assert set(np.unique(z)) == {2, 3, 4}


# -- exact one-tick distribution ------------------------------------------------------
def test_tick_distribution_enumerates_sat_and_rewards(model):
    state = (0,) + obs(request=2, tq=4)
    outcomes = model.tick_distribution(state, Tick.BE_BACK)
    assert sum(p for p, _, _ in outcomes) == pytest.approx(1.0)
    assert outcomes == [(0.7, (0,) + obs(request=2, tq=5), -(2.0 ** 4)),
                        (0.3, (1,) + obs(request=2, tq=5), -(1.7 ** 4))]


def test_M14_tick_distribution_includes_arrivals():
    model = TableModel(RestaurantConfig(arrival_prob=0.25))
    outcomes = model.tick_distribution((4,) + obs(request=8, hand=0), Tick.SERVE)
    assert [(p, s) for p, s, _ in outcomes] == [(0.75, (4,) + EMPTY), (0.25, (5,) + NEW_PARTY)]


# -- the named codes ----------------------------------------------------------------------
def test_M9_requests_are_named_in_serve_order(model):
    from restaurant_marl import Request
    assert [r.name for r in Request] == ["EMPTY", "WANT_MENU", "READY_TO_ORDER", "WANT_FOOD", "WANT_DRINKS",
                                         "WANT_BILL", "CASH_READY", "CASH_COLLECTED", "NEEDS_CLEANING"]
    seen, o = [Request.WANT_MENU], NEW_PARTY
    ready = {Request.WANT_FOOD: dict(cook=2), Request.WANT_BILL: dict(food=3, water=3)}
    while o[3] != Request.EMPTY:
        extra = ready.get(o[3], {})
        o = model.transition(obs(**{**dict(zip(("food", "water", "cook", "request", "hand", "ts", "tr", "tq"), o)),
                                    **extra}), Tick.SERVE).next_obs
        seen.append(Request(o[3]))
    assert seen == [*Request][1:] + [Request.EMPTY]


def test_M4_tick_of_maps_kinds_to_ticks_by_name():
    from restaurant_marl import Kind
    from restaurant_marl.codes import tick_of
    assert tick_of(None) == Tick.NOOP and tick_of(Kind.GOTO) == Tick.TRAVEL
    assert all(tick_of(k).name == k.name for k in Kind if k != Kind.GOTO)
