"""The coordinator's state API for planners that simulate: get_state / set_state / clone (E2)."""

import copy
import dataclasses

import numpy as np
import pytest

from restaurant_marl import NOOP, Coordinator, CoordinatorState, RestaurantConfig

# Randomness matters: spread initial sats (M3), ASK readings (M13), arrivals (M14), lifts (M8).
LUCKY = RestaurantConfig(enable_ask=True, arrival_prob=0.2, initial_satisfaction=(0, 0.1, 0.2, 0.3, 0.2, 0.2))


def trajectory(c: Coordinator, decisions: int = 40, rule_seed: int = 3) -> list:
    """A fixed rule's decisions (a seeded choice among the legal actions) and what each produced."""
    rule = np.random.default_rng(rule_seed)
    out = []
    for _ in range(decisions):
        if c.done:
            break
        action = int(rule.choice(np.flatnonzero(c.action_mask())))
        out.append((action, c.step(action), c.get_state()))
    return out


def mid_episode(seed: int = 5, decisions: int = 12) -> Coordinator:
    c = Coordinator(LUCKY, seed=seed)
    trajectory(c, decisions, rule_seed=seed + 100)
    return c


def reseed(c: Coordinator, seed: int) -> None:
    """Re-seed a coordinator's generator in place, without a reset (public NumPy API)."""
    c.rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state


def test_M2_M3_a_snapshot_holds_the_true_state_hidden_sat_included_and_the_exact_belief():
    c = mid_episode()
    state = c.get_state()
    assert [[s, *b.obs] for s, b in zip(state.sats, state.beliefs)] == c.table_states().tolist()
    assert all(np.array_equal(b.sat, c.belief(i)) for i, b in enumerate(state.beliefs))
    assert (state.robot, state.tick, state.readings, state.config) == (c.robot_position, c.tick, c.readings, LUCKY)
    assert state.belief_state == c.belief_state()


def test_E2_M13_set_state_restores_a_snapshot_exactly_readings_included():
    c, rule = mid_episode(), np.random.default_rng(8)
    while all(z < 0 for z in c.readings):  # snapshot right after an ASK reading
        c.step(int(rule.choice(np.flatnonzero(c.action_mask()))))
    snapshot = c.get_state()
    reseed(c, 7)
    first = trajectory(c)
    assert c.get_state() != snapshot
    c.set_state(snapshot)
    assert c.get_state() == snapshot
    reseed(c, 7)
    assert trajectory(c) == first


def test_E2_clone_with_a_seed_steps_like_a_restored_coordinator_seeded_alike():
    parent = mid_episode()
    twin = parent.clone(seed=11)
    assert twin.get_state() == parent.get_state() and twin.config is parent.config
    restored = Coordinator(LUCKY, seed=99)
    restored.set_state(parent.get_state())
    reseed(restored, 11)
    assert trajectory(twin) == trajectory(restored)
    assert trajectory(parent.clone(seed=12)) != trajectory(parent.clone(seed=11))  # the seed decides


def test_E2_clones_without_a_seed_are_reproducible_and_never_replay_the_parent():
    one, two = mid_episode(), mid_episode()
    first, again = trajectory(one.clone()), trajectory(two.clone())
    assert first == again  # the same parent state and seed: the same clone
    assert trajectory(one.clone()) != first  # a second clone is another child, another sample
    deep = trajectory(copy.deepcopy(two))  # what a planner must not do: it replays the future
    continuation = trajectory(two)
    assert deep == continuation and first != continuation


def test_E2_cloning_and_stepping_a_clone_leave_the_parents_future_as_it_was():
    plain, cloned = mid_episode(), mid_episode()
    twins = [cloned.clone(), cloned.clone(seed=3)]
    for twin in twins:
        trajectory(twin)  # shares no list with the parent: stepping it changes nothing there
    assert trajectory(cloned) == trajectory(plain)


def test_a_snapshot_is_hashable_immutable_and_equal_for_equal_states():
    a, b = mid_episode(), mid_episode()
    snapshot = a.get_state()
    assert snapshot == b.get_state() and hash(snapshot) == hash(b.get_state()) and len({snapshot, b.get_state()}) == 1
    kept = copy.deepcopy(snapshot)
    a.step(NOOP)
    assert snapshot == kept != a.get_state()  # a later step changes the coordinator, not the snapshot
    with pytest.raises(dataclasses.FrozenInstanceError):
        snapshot.tick = 0


def test_set_state_refuses_another_config_and_what_is_not_a_snapshot():
    c = mid_episode()
    before = c.get_state()
    other = Coordinator(LUCKY.replace(n_tables=2), seed=0).get_state()
    with pytest.raises(ValueError, match=r"Coordinator\.state is invalid: it was taken under another config "
                                         r"\(n_tables=2 \(here 3\)"):
        c.set_state(other)
    for not_a_snapshot in (c.belief_state(), dataclasses.astuple(before), None):
        with pytest.raises(ValueError, match=r"Coordinator\.state=.* allowed a CoordinatorState"):
            c.set_state(not_a_snapshot)
    assert c.get_state() == before and isinstance(before, CoordinatorState)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_clone_refuses_a_seed_reset_would_refuse(seed):
    with pytest.raises(ValueError, match=r"Coordinator\.seed=.* allowed None or an int >= 0"):
        mid_episode().clone(seed=seed)
