"""The batched simulator and its VectorEnv: the coordinator's trajectory, draw for draw (issue 172)."""

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import restaurant_marl
from restaurant_marl import ENV_ID, Coordinator, IllegalActionError, RestaurantConfig, RobotEnv
from restaurant_marl.batch import BatchSimulator
from restaurant_marl.codes import Tick
from restaurant_marl.rewards import discounted
from restaurant_marl.vector import WaitingTablesVectorEnv

CONFIGS = {
    "default": {},
    "belief": {"include_belief": True},
    "ask": {"enable_ask": True, "include_belief": True},
    "arrivals": {"arrival_prob": 0.1, "include_belief": True, "n_tables": 4},
    "flat": {"obs_mode": "flat", "include_belief": True, "enable_ask": True, "arrival_prob": 0.05},
    "one-table-each": {"n_tables": 1, "level_drop": "each", "include_belief": True},  # M10 drops of 2
}


def make_vec(num_envs, **kw):
    return gymnasium.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)


def assert_same_observation(scalar, batched, i):
    if isinstance(scalar, dict):
        assert scalar.keys() == batched.keys()
        for key in scalar:
            assert np.array_equal(scalar[key], batched[key][i]), key
    else:
        assert np.array_equal(scalar, batched[i])


@pytest.mark.parametrize("name", list(CONFIGS))
def test_E2_env_i_replays_the_scalar_env_seeded_s_plus_i(name):
    """E2 + every rule: the same seed, the same draws, the same trajectory, bit for bit, through
    illegal actions (M15 penalize), GOTOs of 1-3 ticks (M6) and next-step autoresets."""
    kw, b, seed = CONFIGS[name], 6, 40
    venv = make_vec(b, **kw)
    scalars = [RobotEnv(**kw) for _ in range(b)]
    v_obs, v_info = venv.reset(seed=seed)
    pending_reset = [False] * b
    for i, env in enumerate(scalars):
        obs, _ = env.reset(seed=seed + i)
        assert_same_observation(obs, v_obs, i)
    rng = np.random.default_rng(1)
    resets = 0
    for _ in range(500):
        actions = np.array([rng.choice(np.flatnonzero(m)) if rng.random() < 0.9 else rng.integers(len(m))
                            for m in v_info["action_mask"]])
        v_obs, v_rew, v_term, v_trunc, v_info = venv.step(actions)
        for i, env in enumerate(scalars):
            if pending_reset[i]:
                obs, info = env.reset()
                reward, term, trunc = 0.0, False, False
                resets += 1
            else:
                obs, reward, term, trunc, info = env.step(int(actions[i]))
                assert np.array_equal(info["tick_rewards"], v_info["tick_rewards"][i][:info["ticks"]])
                assert info["illegal"] == v_info["illegal"][i]
                assert np.array_equal(info["table_rewards"], v_info["table_rewards"][i])
            assert_same_observation(obs, v_obs, i)
            assert (reward, term, trunc) == (v_rew[i], v_term[i], v_trunc[i])
            assert (info["ticks"], info["tick"]) == (v_info["ticks"][i], v_info["tick"][i])
            assert np.array_equal(info["action_mask"], v_info["action_mask"][i])
            pending_reset[i] = term or trunc
    assert resets >= b  # every env went through at least one autoreset


class Scripted:
    """A generator that hands out a fixed list of uniforms: the draws injected into both simulators."""

    def __init__(self, values):
        self.values, self.used = list(values), 0

    def random(self, size=None):
        if size is None:
            self.used += 1
            return self.values[self.used - 1]
        out = self.values[self.used:self.used + size]
        self.used += size
        return np.array(out + [0.5] * (size - len(out)))  # the buffer may look ahead of the script


@pytest.mark.parametrize("kw", [{}, {"enable_ask": True}, {"arrival_prob": 0.3, "n_tables": 2}])
def test_M3_M8_M13_M14_injected_draws_give_the_coordinators_trajectory(kw):
    """Given the same draws, each env of a batch follows the coordinator exactly (M3, M8, M13, M14);
    the envs of the batch draw from their own scripts, independently."""
    config = RestaurantConfig(**kw)
    scripts = [np.random.default_rng(100 + k).random(4000).round(3).tolist() for k in range(3)]
    sim = BatchSimulator(config, 3, with_belief=True)
    coords = []
    for k, script in enumerate(scripts):
        sim.streams.set(k, Scripted(script))
        coord = Coordinator(config)
        coord._rng = Scripted(script)  # the coordinator's generator, replaced by the script
        coord.reset()
        coords.append(coord)
    sim.reset(np.arange(3))
    chooser = np.random.default_rng(7)
    for _ in range(120):
        live = [k for k, c in enumerate(coords) if not c.done]
        if not live:
            break
        actions = [int(chooser.choice(np.flatnonzero(sim.mask[k]))) for k in live]
        result = sim.step(np.array(actions), np.array(live))
        for j, k in enumerate(live):
            step = coords[k].step(actions[j])
            assert step.reward == result.reward[j] and step.ticks == result.ticks[j]
            assert step.reading == result.reading[j]
            assert np.array_equal(coords[k].table_states()[:, 0], sim.sat[k])  # the hidden sats
            assert coords[k].observations() == sim.observations(k)
            assert np.array_equal(coords[k].belief_state().sat_matrix(), sim.belief[k])  # exact (B1)
            assert coords[k].robot_position == sim.robot_cell(k)
            assert (step.terminated, step.truncated) == (result.terminated[j], result.truncated[j])
    for k, coord in enumerate(coords):
        assert sim.streams.generators[k].used >= coord._rng.used  # no draw skipped


@pytest.mark.parametrize("kw", [{}, {"n_tables": 5}, {"enable_ask": True}])
def test_M7_noop_only_returns_equal_the_scalar_envs_for_every_seed(kw):
    """NOOP play has no randomness after reset: every env's discounted return equals the scalar one."""
    b, gamma = 40, 0.95
    venv = make_vec(b, **kw)
    venv.reset(seed=0)
    batched, live, weight = np.zeros(b), np.ones(b, dtype=bool), np.ones(b)
    while live.any():
        _, _, term, trunc, info = venv.step(np.zeros(b, dtype=np.int64))
        for k in range(3):
            batched += np.where(live & (info["ticks"] > k), weight * info["tick_rewards"][:, k], 0.0)
            weight = np.where(live & (info["ticks"] > k), weight * gamma, weight)
        live &= ~(term | trunc)
    for i in range(b):
        env = RobotEnv(**kw)
        env.reset(seed=i)
        rewards, done = [], False
        while not done:
            _, _, term, trunc, info = env.step(0)
            rewards.extend(info["tick_rewards"])
            done = term or trunc
        assert discounted(rewards, gamma) == pytest.approx(batched[i], rel=1e-12, abs=1e-12)


def test_make_vec_spaces_and_masks():
    venv = make_vec(5, n_tables=2)
    assert isinstance(venv.unwrapped, WaitingTablesVectorEnv)
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=3)
    assert obs in venv.observation_space
    assert venv.single_action_space == gymnasium.spaces.Discrete(restaurant_marl.RestaurantConfig(n_tables=2).n_actions)
    assert venv.action_space.shape == (5,)
    assert np.array_equal(venv.unwrapped.action_masks(), info["action_mask"].astype(bool))
    assert info["action_mask"].shape == (5, venv.single_action_space.n)
    assert all(info["_" + key].all() for key in ("ticks", "action_mask", "tick_rewards"))
    obs, _, _, _, info = venv.step(venv.unwrapped.action_masks().argmax(axis=1) * 0 + 1)  # GOTO(0) everywhere
    assert obs in venv.observation_space
    assert (info["ticks"] >= 1).all() and (info["ticks"] <= 3).all()


def test_autoreset_ignores_the_action_and_returns_a_fresh_episode():
    venv = make_vec(2, max_ticks=2)
    venv.reset(seed=0)
    venv.step(np.zeros(2, dtype=np.int64))
    _, _, _, trunc, info = venv.step(np.zeros(2, dtype=np.int64))
    assert trunc.all() and (info["tick"] == 2).all()
    obs, reward, term, trunc, info = venv.step(np.full(2, 999))  # ignored: the envs reset
    assert (reward == 0).all() and not term.any() and not trunc.any() and not info["illegal"].any()
    assert (info["tick"] == 0).all() and (info["ticks"] == 0).all()
    assert np.array_equal(obs["observation"][:, :2], np.zeros((2, 2)))  # the robot back at the door


def test_seeds_a_list_and_none():
    a, b = make_vec(3), make_vec(3)
    oa, _ = a.reset(seed=[5, 6, 7])
    ob, _ = b.reset(seed=5)
    assert np.array_equal(oa["observation"], ob["observation"])
    env = RobotEnv()
    for i in range(3):
        assert np.array_equal(env.reset(seed=5 + i)[0]["observation"], oa["observation"][i])
    make_vec(3).reset()  # None: fresh entropy, like RobotEnv


@pytest.mark.parametrize("seed", [-1, 1.5, "x", [1, 2], True])
def test_bad_seed_is_refused_with_the_field(seed):
    with pytest.raises(ValueError, match="seed"):
        make_vec(3).reset(seed=seed)


@pytest.mark.parametrize("actions", [np.zeros(2, dtype=np.int64), np.zeros(3), [[0, 0, 0]], "x"])
def test_bad_action_arrays_are_refused(actions):
    venv = make_vec(3)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        venv.step(actions)


def test_M15_illegal_actions_follow_the_rule():
    """M15 penalize (the env's default): NOOP plus illegal_reward; raise: the scalar message, with the env."""
    venv = make_vec(2)
    venv.reset(seed=0)
    _, reward, _, _, info = venv.step(np.array([2, 10_000]))  # SERVE(0) far from table 0; out of range
    assert info["illegal"].all()
    assert np.array_equal(info["tick_rewards"][:, 0], reward)  # one tick: NOOP's (zero) plus the penalty
    strict = WaitingTablesVectorEnv(2, config=RestaurantConfig(illegal_action="raise"))
    strict.reset(seed=0)
    with pytest.raises(IllegalActionError, match="env 1: illegal action SERVE"):
        strict.step(np.array([0, 2]))


@pytest.mark.parametrize("kw, field", [({"num_envs": 0}, "num_envs"), ({"obs_mode": "x"}, "obs_mode"),
                                       ({"render_mode": "human"}, "render_mode"), ({"n_tables": 0}, "n_tables"),
                                       ({"include_belief": 1}, "include_belief")])
def test_bad_arguments_are_refused_with_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        WaitingTablesVectorEnv(**{"num_envs": 2, **kw})


def test_rule_rows_are_the_table_models_transitions():
    """Each rule defined once: every row the batch built is TableModel.transition's."""
    venv = make_vec(16, arrival_prob=0.05)
    _, info = venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        _, _, _, _, info = venv.step(np.array([rng.choice(np.flatnonzero(m)) for m in info["action_mask"]]))
    tables = venv.unwrapped.sim.tables
    model = tables.model
    built = np.flatnonzero(tables.built[:len(tables)])
    assert len(built) > 50
    for i in built:
        obs = tuple(int(v) for v in tables.obs[i])
        for tick in Tick:
            tr = model.transition(obs, tick)
            assert tuple(tables.obs[tables.next[i, tick]]) == tr.next_obs
            assert (tables.up[i, tick], tables.drop[i, tick]) == (tr.up, tr.drop)
            rid = tables.reward_id[i, tick]
            assert tuple(tables.bases[rid]) == tr.reward.base and tuple(tables.lifts[rid]) == tr.reward.lift
        assert tuple(tables.legal[i, 1]) == model.legal_kinds(obs, True)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), n_tables=st.integers(1, 5), ask=st.booleans(),
       arrival=st.sampled_from([0.0, 0.2]))
def test_M2_B1_property_states_stay_in_the_spec_and_beliefs_sum_to_one(seed, n_tables, ask, arrival):
    """Invariants (M2, B1): observations inside the space, sat in [0, sat_max], beliefs sum to 1."""
    venv = WaitingTablesVectorEnv(8, include_belief=True, n_tables=n_tables, enable_ask=ask, arrival_prob=arrival)
    obs, info = venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(60):
        obs, *_, info = venv.step(rng.integers(0, venv.single_action_space.n, size=8))
        assert obs in venv.observation_space
        sim = venv.sim
        assert ((sim.sat >= 0) & (sim.sat <= venv.config.sat_max)).all()
        np.testing.assert_allclose(sim.belief.sum(axis=2), 1.0, atol=1e-12)
        assert (sim.belief[np.arange(8)[:, None], np.arange(n_tables), sim.sat] > 0).all()  # the truth is possible


@pytest.mark.parametrize("mode", [gymnasium.vector.AutoresetMode.NEXT_STEP, gymnasium.vector.AutoresetMode.SAME_STEP])
def test_steps_like_gymnasiums_sync_vector_env_in_both_autoreset_modes(mode):
    """The batched env against Gymnasium's SyncVectorEnv of RobotEnv: observations, rewards, flags,
    and in same-step mode the reset's info with the last ones under final_obs / final_info."""
    kw, b = {"obs_mode": "flat", "include_belief": True, "max_ticks": 25}, 4
    batched = make_vec(b, autoreset_mode=mode, **kw)
    sync = gymnasium.make_vec(ENV_ID, num_envs=b, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
                              **kw)
    ob, ib = batched.reset(seed=3)
    os_, is_ = sync.reset(seed=3)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in ib["action_mask"]])
        ob, rb, tb, trb, ib = batched.step(actions)
        os_, rs, ts, trs, is_ = sync.step(actions)
        np.testing.assert_array_equal(ob, os_)
        np.testing.assert_array_equal(rb, rs)
        np.testing.assert_array_equal(tb | trb, ts | trs)
        for key in ("ticks", "tick", "action_mask", "illegal"):
            np.testing.assert_array_equal(ib[key], np.stack(is_[key]).astype(ib[key].dtype), err_msg=key)
        if "final_obs" in is_:
            ends += 1
            done = is_["_final_obs"]
            np.testing.assert_array_equal(ib["_final_obs"], done)
            np.testing.assert_array_equal(ib["final_obs"][done], np.stack(is_["final_obs"][done]))
            np.testing.assert_array_equal(ib["final_info"]["tick"][done], is_["final_info"]["tick"][done])
    assert mode == gymnasium.vector.AutoresetMode.NEXT_STEP or ends > 0


def test_step_before_reset_and_after_close_are_refused():
    venv = WaitingTablesVectorEnv(2)
    with pytest.raises(gymnasium.error.ResetNeeded):
        venv.step(np.zeros(2, dtype=np.int64))
    venv.reset(seed=0)
    venv.close()
    with pytest.raises(gymnasium.error.ClosedEnvironmentError):
        venv.step(np.zeros(2, dtype=np.int64))


@pytest.mark.parametrize("call", [
    lambda sim: sim.reset([0, 5]), lambda sim: sim.reset([1, 1]), lambda sim: sim.reset([-1]),
    lambda sim: sim.reset([0.5]), lambda sim: sim.reset([0, 1], seeds=[1]), lambda sim: sim.reset([0], seeds=[-3]),
    lambda sim: sim.step(np.array([0, 0]), np.array([0])), lambda sim: sim.step(np.array([0.5]), np.array([0])),
])
def test_the_batch_simulator_refuses_bad_rows_seeds_and_actions(call):
    sim = BatchSimulator(RestaurantConfig(), 4)
    sim.reset(np.arange(4))
    with pytest.raises(ValueError, match="rows|seeds|seed|actions"):
        call(sim)


def test_the_batch_simulator_refuses_a_step_of_an_env_never_reset_and_bad_sizes():
    sim = BatchSimulator(RestaurantConfig(), 3)
    sim.reset(np.array([0, 1]))
    with pytest.raises(RuntimeError, match="never reset"):
        sim.step(np.array([0]), np.array([2]))
    for n_envs in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="n_envs"):
            BatchSimulator(RestaurantConfig(), n_envs)
    with pytest.raises(ValueError, match="n_envs"):
        BatchSimulator(RestaurantConfig(n_tables=10_000, grid=(101, 101)), 100_000)


def test_M6_M11_travel_in_arrays_is_the_scalar_rule():
    """M6 and M11's trip: robot.goto_durations / goto_rewards equal goto_duration / goto_reward."""
    from restaurant_marl.robot import goto_duration, goto_durations, goto_reward, goto_rewards

    config = RestaurantConfig(n_tables=5, grid=(7, 4))
    cells = np.array([(x, y) for x in range(7) for y in range(4)])
    for target in config.table_positions:
        targets = np.broadcast_to(np.array(target), cells.shape)
        assert goto_durations(config, cells, targets).tolist() == [goto_duration(config, tuple(c), target)
                                                                     for c in cells]
        assert goto_rewards(cells, targets).tolist() == [goto_reward(tuple(c), target) for c in cells]
