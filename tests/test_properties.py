"""Hypothesis property tests: invariants over random configs and random legal action sequences."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from restaurant_marl import BeliefModel, Coordinator, RestaurantConfig, TableModel, Tick

configs = st.builds(
    RestaurantConfig,
    n_tables=st.integers(1, 4),
    sat_max=st.integers(2, 6),
    time_max=st.one_of(st.none(), st.integers(2, 13)),
    enable_ask=st.booleans(),
    arrival_prob=st.sampled_from([0.0, 0.2, 1.0]),
    goto_accrues_wait_penalty=st.booleans(),
    level_drop=st.sampled_from(["once", "each"]),
    ask_accuracy=st.sampled_from([0.5, 0.8, 1.0]),
    p_up=st.sampled_from([0.0, 0.6, 1.0]),
)
choices = st.lists(st.integers(0, 10**6), min_size=1, max_size=60)
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def run(cfg, seed, picks):
    c = Coordinator(cfg, seed=seed)
    trace = []
    for pick in picks:
        if c.done:
            break
        legal = np.flatnonzero(c.action_mask())
        r = c.step(int(legal[pick % len(legal)]))
        trace.append((r, c.table_states().tolist(), c.belief_state(), c.robot_position))
    return c, trace


@SETTINGS
@given(cfg=configs, seed=st.integers(0, 2**32 - 1), picks=choices)
def test_every_variable_stays_in_range_M2(cfg, seed, picks):
    _, trace = run(cfg, seed, picks)
    for r, states, _, robot in trace:
        arr = np.array(states)
        lo = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0])
        hi = np.array([cfg.sat_max, 3, 3, 2, 8, 1, cfg.time_max, cfg.time_max, cfg.time_max])
        assert np.all(arr >= lo) and np.all(arr <= hi)
        assert robot == cfg.robot_start or robot in cfg.table_positions
        assert 1 <= r.ticks <= 3 and len(r.tick_rewards) == r.ticks
        assert np.isfinite(r.reward)


@SETTINGS
@given(cfg=configs, seed=st.integers(0, 2**32 - 1), picks=choices)
def test_beliefs_sum_to_one_and_cover_the_true_sat_B1(cfg, seed, picks):
    _, trace = run(cfg, seed, picks)
    for _, states, belief, _ in trace:
        for tb, state in zip(belief.tables, states):
            b = np.array(tb.sat)
            assert abs(b.sum() - 1.0) < 1e-9 and np.all(b >= 0)
            assert b[state[0]] > 0
            assert tb.obs == tuple(state[1:])


@SETTINGS
@given(cfg=configs, seed=st.integers(0, 2**32 - 1), picks=choices)
def test_same_seed_same_trajectory_E2(cfg, seed, picks):
    assert run(cfg, seed, picks)[1] == run(cfg, seed, picks)[1]


@SETTINGS
@given(cfg=configs, seed=st.integers(0, 2**32 - 1), picks=choices)
def test_belief_model_outcomes_are_distributions_B2(cfg, seed, picks):
    c, _ = run(cfg, seed, picks[:-1])
    if c.done:
        return
    bm = BeliefModel(cfg)
    b = c.belief_state()
    for a in bm.legal_actions(b):
        step = bm.step(b, a)
        assert abs(sum(p for p, _, _ in step.outcomes) - 1.0) < 1e-9
        assert all(p > 0 for p, _, _ in step.outcomes)
        for _, _, nb in step.outcomes:
            assert all(abs(sum(t.sat) - 1.0) < 1e-9 for t in nb.tables)


@SETTINGS
@given(cfg=configs, seed=st.integers(0, 2**32 - 1), picks=choices)
def test_transition_kernels_are_stochastic(cfg, seed, picks):
    c, _ = run(cfg, seed, picks)
    model = TableModel(cfg)
    for obs in c.observations():
        for tick in Tick:
            tr = model.transition(obs, tick)
            for row in tr.moves:
                assert abs(sum(p for _, p in row) - 1.0) < 1e-12
                assert all(0 <= s <= cfg.sat_max for s, _ in row)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs, seed=st.integers(0, 2**32 - 1), picks=st.lists(st.integers(0, 10**6), max_size=12),
       horizon=st.integers(1, 3), discount=st.sampled_from([1.0, 0.95, 0.5]))
def test_mtp_equals_exhaustive_on_random_beliefs_M7(cfg, seed, picks, horizon, discount):
    import policies
    c, _ = run(cfg, seed, picks)
    belief = c.belief_state()
    ex = policies.make("exhaustive", cfg, horizon=horizon, discount=discount).plan(belief)
    mtp = policies.make("mtp", cfg, horizon=horizon, discount=discount).plan(belief)
    assert abs(mtp.value - ex.value) <= 1e-9 * max(1.0, abs(ex.value))
    assert mtp.action == ex.action


@SETTINGS
@given(cfg=configs, seed=st.integers(0, 2**32 - 1), picks=choices)
def test_tracker_rebuilds_the_exact_belief_from_observations_B1_M12(cfg, seed, picks):
    from restaurant_marl.spaces import robot_observation
    from restaurant_marl.tracker import BeliefTracker
    c = Coordinator(cfg, seed=seed)
    tracker = BeliefTracker(cfg)
    assert tracker.belief == c.belief_state()
    for pick in picks:
        if c.done:
            break
        legal = np.flatnonzero(c.action_mask())
        action = int(legal[pick % len(legal)])
        c.step(action)
        tracker.update_from_vector(action, robot_observation(c)["observation"])
        assert tracker.belief == c.belief_state()
