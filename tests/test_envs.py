"""The env adapters: PettingZoo's and Gymnasium's own suites, plus what they miss."""

import sys
import warnings

import gymnasium
import numpy as np
import pettingzoo
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import restaurant_marl
from restaurant_marl import ENV_ID, IllegalActionError, Kind, encode_action, save_gif
from restaurant_marl.robot import goto_duration

CONFIGS = {"default": {}, "one-table": {"n_tables": 1}, "ask": {"enable_ask": True},
           "arrivals": {"arrival_prob": 0.1}}


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the suites warn about naming and Dict spaces by design
        yield


# -- the libraries' own suites ----------------------------------------------------------------
@pytest.mark.parametrize("name", list(CONFIGS))
def test_pettingzoo_api_and_parallel_api(name):
    api_test(restaurant_marl.env(**CONFIGS[name]), num_cycles=400)
    parallel_api_test(restaurant_marl.parallel_env(**CONFIGS[name]), num_cycles=400)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_pettingzoo_seed_tests(name):
    kw = CONFIGS[name]
    seed_test(lambda render_mode=None: restaurant_marl.env(render_mode=render_mode, **kw), num_cycles=300)
    # parallel_seed_test samples actions without the mask: it passes on the env's default M15
    # ("penalize", issue 172), with no argument to know about
    parallel_seed_test(lambda render_mode=None: restaurant_marl.parallel_env(render_mode=render_mode, **kw),
                       num_cycles=300)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_pettingzoo_render_test(name):
    kw = CONFIGS[name]
    render_test(lambda render_mode=None: restaurant_marl.env(render_mode=render_mode, **kw))


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("obs", [{}, {"obs_mode": "flat", "include_belief": True}])
def test_gymnasium_check_env(name, obs):
    # check_env samples unmasked actions: it passes on the env's default M15 ("penalize")
    check_env(gymnasium.make(ENV_ID, **obs, **CONFIGS[name]).unwrapped, skip_render_check=False)


@pytest.mark.parametrize("kw", [{"obs_mode": "flat"}, {"obs_mode": "flat", "include_belief": True, "n_tables": 2}])
def test_pettingzoo_checkers_with_flat_observations(kw):
    """obs_mode="flat" in both PettingZoo adapters: float32 Boxes per agent, the robot's mask in its info."""
    api_test(restaurant_marl.env(**kw), num_cycles=200)
    parallel_api_test(restaurant_marl.parallel_env(**kw), num_cycles=200)
    seed_test(lambda render_mode=None: restaurant_marl.env(render_mode=render_mode, **kw), num_cycles=100)
    parallel_seed_test(lambda render_mode=None: restaurant_marl.parallel_env(render_mode=render_mode, **kw),
                       num_cycles=100)
    env = restaurant_marl.env(**kw)
    env.reset(seed=0)
    obs, _, _, _, info = env.last()
    assert obs.dtype == np.float32 and env.observation_space("robot").contains(obs)
    assert np.array_equal(info["action_mask"], env.unwrapped.coordinator.action_mask())
    dict_env = restaurant_marl.env(**{**kw, "obs_mode": "dict"})
    dict_env.reset(seed=0)
    assert np.array_equal(obs[:len(dict_env.observe("robot")["observation"])], dict_env.observe("robot")["observation"])
    par = restaurant_marl.parallel_env(**kw)
    observations, infos = par.reset(seed=0)
    assert all(par.observation_space(a).contains(o) for a, o in observations.items())
    assert "action_mask" in infos["robot"]
    with pytest.raises(ValueError, match=r"obs_mode='pixels' is invalid"):
        restaurant_marl.env(obs_mode="pixels")


@pytest.mark.rl
@pytest.mark.parametrize("obs", [{}, {"obs_mode": "flat"}])
def test_stable_baselines3_check_env_on_default_arguments(obs):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gymnasium.make(ENV_ID, **obs).unwrapped, warn=True)


def test_M15_default_penalize_in_the_adapters_raise_in_the_config():
    """Adapters built from fields default to "penalize"; a config object keeps its own "raise"."""
    assert restaurant_marl.RestaurantConfig().illegal_action == "raise"
    for env in (restaurant_marl.env(), restaurant_marl.parallel_env(), gymnasium.make(ENV_ID)):
        assert env.unwrapped.config.illegal_action == "penalize"
    assert restaurant_marl.env(illegal_action="raise").unwrapped.config.illegal_action == "raise"
    assert gymnasium.make(ENV_ID, config=restaurant_marl.RestaurantConfig()).unwrapped.config.illegal_action == "raise"


def test_registered_in_both_registries():
    assert isinstance(pettingzoo.make("aec", ENV_ID, n_tables=2).unwrapped, restaurant_marl.raw_env)
    assert isinstance(pettingzoo.make("parallel", ENV_ID), restaurant_marl.parallel_env)
    env = gymnasium.make(ENV_ID, n_tables=4)
    assert env.unwrapped.config.n_tables == 4 and env.action_space.n == 17


# -- episodes ---------------------------------------------------------------------------------
def aec_episode(env, seed, rng_seed=0, max_steps=10_000):
    env.reset(seed=seed)
    rng = np.random.default_rng(rng_seed)
    trace = []
    for agent in env.agent_iter(max_steps):
        obs, reward, term, trunc, info = env.last()
        if term or trunc:
            action = None
        elif agent == "robot":
            action = int(rng.choice(np.flatnonzero(obs["action_mask"])))
        else:
            action = 0
        trace.append((agent, {k: v.tolist() for k, v in obs.items()}, reward, term, trunc, dict(info)))
        env.step(action)
    return trace


@pytest.mark.parametrize("name", list(CONFIGS))
def test_aec_episodes_identical_for_a_seed_and_different_across_seeds(name):
    a = aec_episode(restaurant_marl.env(**CONFIGS[name]), seed=3)
    b = aec_episode(restaurant_marl.env(**CONFIGS[name]), seed=3)
    c = aec_episode(restaurant_marl.env(**CONFIGS[name]), seed=4)
    assert a == b and a != c


def test_reset_with_a_seed_after_another_episode_equals_a_fresh_env():
    used = restaurant_marl.env(enable_ask=True, arrival_prob=0.05)
    aec_episode(used, seed=11)
    aec_episode(used, seed=99)
    fresh = restaurant_marl.env(enable_ask=True, arrival_prob=0.05)
    assert aec_episode(used, seed=5) == aec_episode(fresh, seed=5)
    gym_used = gymnasium.make(ENV_ID, enable_ask=True)
    gym_episode(gym_used, seed=1)
    assert gym_episode(gym_used, seed=2) == gym_episode(gymnasium.make(ENV_ID, enable_ask=True), seed=2)


def test_robot_reward_is_the_sum_of_table_rewards():
    env = restaurant_marl.env(n_tables=4)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    robot_total, table_total = 0.0, 0.0
    for agent in env.agent_iter(5000):
        obs, reward, term, trunc, _ = env.last()
        if agent == "robot":
            robot_total += reward
            action = None if term or trunc else int(rng.choice(np.flatnonzero(obs["action_mask"])))
        else:
            table_total += reward
            action = None if term or trunc else 0
        env.step(action)
    assert robot_total != 0.0 and robot_total == pytest.approx(table_total, rel=1e-12)


def test_aec_full_random_episode_ends_with_every_agent_removed():
    env = restaurant_marl.env(max_ticks=10_000, n_tables=2)
    trace = aec_episode(env, seed=1, max_steps=100_000)
    assert env.agents == []
    terminated = {agent for agent, _, _, term, _, _ in trace if term}
    assert terminated == {"robot", "table_0", "table_1"}


def test_table_agents_terminate_when_cleaned_but_robot_goes_on():
    env = restaurant_marl.raw_env(n_tables=2, table_positions=((1, 0), (9, 9)))
    env.reset(seed=0)
    cfg = env.config

    def robot(action):
        env.step(action)
        while env.agent_selection != "robot" and env.agents:
            _, _, term, trunc, _ = env.last()
            env.step(None if term or trunc else 0)

    robot(encode_action(cfg, Kind.GOTO, 0))
    while env.coordinator.table_state(0)["request"] != 0:
        serve = encode_action(cfg, Kind.SERVE, 0)
        robot(serve if env.coordinator.action_mask()[serve] else 0)
    assert "table_0" not in env.agents and env.agents == ["robot", "table_1"]


def test_parallel_episode_and_reward_sum():
    env = restaurant_marl.parallel_env(n_tables=3, max_ticks=10_000)
    obs, infos = env.reset(seed=2)
    rng = np.random.default_rng(2)
    steps = 0
    while env.agents:
        actions = {a: 0 for a in env.agents}
        actions["robot"] = int(rng.choice(np.flatnonzero(obs["robot"]["action_mask"])))
        obs, rewards, terms, truncs, infos = env.step(actions)
        tables = sum(r for a, r in rewards.items() if a != "robot")
        assert rewards["robot"] == pytest.approx(tables, rel=1e-12, abs=1e-12)
        steps += 1
    assert terms["robot"] and steps > 10


def gym_episode(env, seed, rng_seed=0):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(rng_seed)
    trace, done = [], False
    while not done:
        action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        obs, reward, term, trunc, info = env.step(action)
        trace.append((action, obs["observation"].tolist(), reward, term, trunc, info["tick"]))
        done = term or trunc
    return trace


def test_gymnasium_random_masked_episode_ends_properly():
    env = gymnasium.make(ENV_ID)
    trace = gym_episode(env, seed=0)
    assert trace[-1][3] or trace[-1][4]
    assert trace == gym_episode(gymnasium.make(ENV_ID), seed=0)
    assert trace != gym_episode(gymnasium.make(ENV_ID), seed=1)


def test_gymnasium_masks_flat_observations_and_belief():
    env = gymnasium.make(ENV_ID, obs_mode="flat", include_belief=True, enable_ask=True)
    obs, info = env.reset(seed=0)
    cfg = env.unwrapped.config
    assert obs.dtype == np.float32 and obs.shape == (2 + 8 * 3 + 3 + 3 * 6,)
    assert np.array_equal(env.unwrapped.action_masks(), info["action_mask"].astype(bool))
    assert info["action_mask"].dtype == np.int8
    assert np.allclose(obs[-18:].reshape(3, 6).sum(axis=1), 1.0)
    obs, reward, *_ , info = env.step(encode_action(cfg, Kind.GOTO, 0))
    assert info["ticks"] == 1 and reward == pytest.approx(sum(info["table_rewards"]))


def test_robot_observation_layout():
    env = restaurant_marl.raw_env(enable_ask=True, include_belief=True)
    env.reset(seed=0)
    obs = env.observe("robot")
    vec = obs["observation"]
    assert vec.dtype == np.int32 and vec.shape == (2 + 24 + 3,)
    assert vec[:2].tolist() == [0, 0] and vec[2:10].tolist() == [0, 0, 0, 1, 1, 0, 0, 0]
    assert vec[-3:].tolist() == [-1, -1, -1]
    assert obs["belief"].shape == (3, 6) and obs["belief"].dtype == np.float32
    table = env.observe("table_1")["observation"]
    assert table.tolist() == [5, 0, 0, 0, 1, 1, 0, 0, 0]  # the table sees its true sat


# -- M15 in every adapter -------------------------------------------------------------------------
def test_M15_refused_action_changes_nothing_in_aec_parallel_and_gym():
    aec = restaurant_marl.env(illegal_action="raise")
    aec.reset(seed=0)
    def snapshot():
        obs, reward, term, trunc, info = aec.last()
        return (aec.unwrapped.coordinator.belief_state(), obs["observation"].tolist(), reward, dict(aec.rewards))
    before = snapshot()
    with pytest.raises(IllegalActionError, match="SERVE"):
        aec.step(encode_action(aec.unwrapped.config, Kind.SERVE, 0))
    with pytest.raises(IllegalActionError):
        aec.step(1000)
    assert snapshot() == before
    assert aec.agent_selection == "robot"

    par = restaurant_marl.parallel_env(illegal_action="raise")
    par.reset(seed=0)
    with pytest.raises(IllegalActionError):
        par.step({"robot": 2, "table_0": 0})
    with pytest.raises(IllegalActionError, match="table agent"):
        par.step({"robot": 0, "table_0": 1})
    assert par.coordinator.tick == 0

    gym = gymnasium.make(ENV_ID, illegal_action="raise")
    gym.reset(seed=0)
    with pytest.raises(IllegalActionError, match="Legal actions"):
        gym.step(2)  # masked: SERVE(0) from the door
    assert gym.unwrapped.coordinator.tick == 0


def test_M15_zero_dimensional_integer_actions_are_actions():
    """What Discrete.contains accepts (np.array(5)) is an action in every adapter, not an illegal one."""
    env = gymnasium.make(ENV_ID)
    env.reset(seed=0)
    assert env.action_space.contains(np.array(1))
    _, _, _, _, info = env.step(np.array(1))  # GOTO(0)
    assert not info["illegal"] and info["ticks"] > 0
    par = restaurant_marl.parallel_env(illegal_action="raise")
    par.reset(seed=0)
    par.step({"robot": np.array(1), "table_0": np.array(0)})
    with pytest.raises(IllegalActionError, match="not an int"):
        gymnasium.make(ENV_ID, illegal_action="raise").unwrapped.step(np.array([1]))


def test_M15_penalize_in_the_gym_env():
    env = gymnasium.make(ENV_ID)  # the default
    env.reset(seed=0)
    _, reward, _, _, info = env.step(2)
    assert info["illegal"] and info["ticks"] == 1
    assert reward == pytest.approx(sum(info["table_rewards"]) - 10.0)


def test_bad_config_in_an_env_names_the_field():
    with pytest.raises(ValueError, match="n_tables"):
        restaurant_marl.env(n_tables=0)
    with pytest.raises(ValueError, match="valid fields"):
        gymnasium.make(ENV_ID, tables=3)
    with pytest.raises(ValueError, match="render_mode"):
        restaurant_marl.parallel_env(render_mode="video")


# -- rendering ------------------------------------------------------------------------------------
def test_ansi_and_rgb_frames():
    env = restaurant_marl.raw_env(render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert "tick 0" in text and "want-menu" in text and "E[sat] 5.00" in text and "@" in text
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and min(frame.shape[:2]) >= 400


def test_rgb_colours_follow_expected_satisfaction():
    from restaurant_marl.render import rgb_frame
    env = restaurant_marl.raw_env(n_tables=1, table_positions=((5, 5),))
    env.reset(seed=0)
    happy = rgb_frame(env.coordinator)
    for _ in range(8):
        env.coordinator.step(0)
    unhappy = rgb_frame(env.coordinator)
    centre = (40 + 5 * 50 + 25, 5 * 50 + 40)
    assert happy[centre][1] > happy[centre][0] and unhappy[centre][0] > unhappy[centre][1]


def test_human_mode_without_pygame_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)
    env = restaurant_marl.raw_env(render_mode="human")
    with pytest.raises(ImportError, match=r"restaurant-marl\[human\]"):
        env.reset(seed=0)


def test_save_gif(tmp_path):
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(3):
        env.step(0)
        frames.append(env.render())
    path = save_gif(frames, str(tmp_path / "episode.gif"))
    from PIL import Image
    with Image.open(path) as gif:
        assert gif.n_frames == 4 and gif.size == (frames[0].shape[1], frames[0].shape[0])


def test_example_random_play_runs_end_to_end():
    import subprocess
    out = subprocess.run([sys.executable, "examples/random_play.py", "--episodes", "1", "--tables", "2"],
                         capture_output=True, text=True, check=True, cwd=str(__import__("pathlib").Path(__file__).parents[1]))
    assert "every agent done" in out.stdout and ("terminated" in out.stdout or "truncated" in out.stdout)


def test_a_huge_grid_steps_in_every_adapter_and_refuses_only_rendering():
    """V1: a config costs what its tables use; drawing every cell of a 10^10-cell floor is refused."""
    big = {"grid": (100_000, 100_000), "n_tables": 3}
    env = restaurant_marl.env(**big)
    env.reset(seed=0)
    env.step(1)  # GOTO(0): a trip across the floor (M6)
    cfg = env.unwrapped.config
    assert env.unwrapped.coordinator.tick == goto_duration(cfg, cfg.robot_start, cfg.table_positions[0]) == 2
    obs, info = gymnasium.make(ENV_ID, **big).reset(seed=0)
    assert obs["observation"].dtype == np.int32
    for make in (restaurant_marl.env, restaurant_marl.parallel_env,
                 lambda **kw: gymnasium.make(ENV_ID, **kw)):
        with pytest.raises(ValueError, match=r"render_mode='ansi' is invalid for grid=\(100000, 100000\).*at most 200"):
            make(render_mode="ansi", **big)


def test_M7_the_readme_s_discounting_of_tick_rewards_gives_the_evaluated_return():
    """sum over decisions of discounted(info['tick_rewards'], g, info['tick'] - info['ticks']) is the
    per-tick discounted return that `evaluate` reports."""
    import policies
    from policies.lab.evaluate import Task, run_episode
    from restaurant_marl.rewards import discounted
    env = gymnasium.make(ENV_ID)
    policy = policies.make("fcfs", env.unwrapped.config)
    obs, info = env.reset(seed=3)
    policy.reset(seed=3)
    total, done = 0.0, False
    while not done:
        obs, _, term, trunc, info = env.step(policy.act(obs, info))
        total += discounted(info["tick_rewards"], 0.95, info["tick"] - info["ticks"])
        done = term or trunc
    expected = run_episode(Task(env.unwrapped.config, "fcfs", (), 3, 0.95)).discounted_return
    assert total == pytest.approx(expected, rel=1e-12)
