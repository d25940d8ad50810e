"""`restaurant-marl train` and the `sb3` policy (issue 172); the [rl] extra, skipped without it."""

import json
import sys

import numpy as np
import pytest

import policies
from policies.lab import cli
from restaurant_marl import RestaurantConfig

pytestmark = pytest.mark.rl


def test_train_without_the_rl_extra_says_what_to_install(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # an import of it raises ImportError
    monkeypatch.delitem(sys.modules, "policies.lab.train", raising=False)
    assert cli.main(["train", "--steps", "10", "--out", str(tmp_path / "t")]) == 1
    assert 'pip install ".[rl]"' in capsys.readouterr().err
    assert not (tmp_path / "t").exists()  # refused before any work


@pytest.mark.parametrize("argv, flag", [(["--steps", "0"], "--steps"), (["--episodes", "1"], "--episodes"),
                                        (["--discount", "0"], "--discount"), (["--tables", "0"], "n_tables")])
def test_train_bad_command_lines_are_refused_before_any_work(argv, flag, tmp_path, capsys):
    assert cli.main(["train", *argv, "--out", str(tmp_path / "t")]) == 2
    assert flag in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_sb3_policy_refuses_a_missing_model(tmp_path):
    with pytest.raises(ValueError, match="path"):
        policies.make("sb3")
    with pytest.raises(ValueError, match="path"):
        policies.make("sb3", path=str(tmp_path / "none.zip"))
    (tmp_path / "model.zip").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="sb3.path"):
        policies.make("sb3", path=str(tmp_path / "model.zip"))
    (tmp_path / "model.json").unlink(missing_ok=True)
    with pytest.raises(ValueError, match="model.json"):
        policies.make("sb3", path=_fake_model(tmp_path, drop=("everything",)))


# -- with sb3-contrib and torch ------------------------------------------------------------------
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One short training run through the command line (a few thousand steps: it runs, it is not good)."""
    pytest.importorskip("sb3_contrib")
    out = tmp_path_factory.mktemp("train") / "run"
    code = cli.main(["train", "--steps", "4096", "--episodes", "3", "--evaluations", "2", "--workers", "1",
                     "--quiet", "--out", str(out)])
    assert code == 0
    return out


def test_train_writes_its_outputs(trained):
    for name in ("model.zip", "model.json", "learning_curve.png", "train.json", "results.json"):
        assert (trained / name).stat().st_size > 0, name
    assert not (trained / "checkpoint.zip").exists()  # a finished run leaves no checkpoint
    content = json.loads((trained / "train.json").read_text())
    assert [p["steps"] for p in content["learning_curve"]][0] == 0 and len(content["learning_curve"]) >= 2
    assert set(content["validation_baselines"]) == {"fcfs", "mtp"}
    final = json.loads((trained / "results.json").read_text())
    assert list(final["policies"]) == ["fcfs", "mtp", "sb3"] and final["episodes"] == 3
    assert "sb3 - fcfs" in final["paired_differences"]


def test_the_trained_agent_is_a_policy_in_evaluate(trained, tmp_path, capsys):
    """`evaluate --policies fcfs,sb3:path=...` puts it in the same table, with the same returns as train's."""
    spec = f"sb3:path={trained / 'model.zip'}"
    assert cli.main(["evaluate", "--policies", f"fcfs,{spec}", "--episodes", "3", "--workers", "1",
                     "--out", str(tmp_path / "e")]) == 0
    table = capsys.readouterr().out
    assert spec in table
    again = json.loads((tmp_path / "e" / "results.json").read_text())["policies"][spec]["discounted_return"]
    final = json.loads((trained / "results.json").read_text())["policies"]["sb3"]["discounted_return"]
    assert again["mean"] == pytest.approx(final["mean"], rel=1e-12)  # deterministic: the same episodes


def test_batched_validation_equals_the_scalar_evaluation(trained):
    """The learning curve's batched episodes and `evaluate`'s coordinator episodes agree on the agent."""
    from sb3_contrib import MaskablePPO

    from policies.lab import evaluate as ev
    from policies.lab.train import agent_returns

    policy = policies.make("sb3", path=str(trained / "model.zip"))
    meta = policy.meta
    model = MaskablePPO.load(str(trained / "model.zip"), device="cpu")

    def normalize(obs):
        return np.clip((obs - meta["obs_mean"]) / np.sqrt(meta["obs_var"] + meta["epsilon"]),
                       -meta["clip_obs"], meta["clip_obs"])

    batched = agent_returns(model, normalize, RestaurantConfig(illegal_action="penalize"), [7, 8, 9], 0.95)
    scalar = ev.evaluate(RestaurantConfig(), ["sb3"], 3, seed=7, params={"sb3": {"path": str(trained / "model.zip")}})
    np.testing.assert_allclose(batched, [r.discounted_return for r in scalar], rtol=1e-9)


def test_sb3_policy_refuses_another_restaurant(trained):
    with pytest.raises(ValueError, match="n_tables"):
        policies.make("sb3", RestaurantConfig(n_tables=2), path=str(trained / "model.zip"))


def test_M7_semi_markov_gae_discounts_each_step_by_its_ticks():
    """With lambda = 1 and zero values, the value targets are the per-tick discounted returns (M7)."""
    pytest.importorskip("sb3_contrib")
    import gymnasium
    import torch

    from policies.lab.train import SemiMarkovBuffer

    class Clock:
        last_ticks = np.array([1])

    buffer = SemiMarkovBuffer(4, gymnasium.spaces.Box(0, 1, (1,)), gymnasium.spaces.Discrete(2), device="cpu",
                              gae_lambda=1.0, gamma=0.9, n_envs=1)
    buffer.clock = Clock()
    rewards, ticks = [1.0, 2.0, 3.0, 4.0], [1, 3, 2, 1]
    for r, t in zip(rewards, ticks):
        Clock.last_ticks = np.array([t])
        buffer.add(np.zeros((1, 1)), np.zeros((1, 1)), np.array([r]), np.array([False]), torch.zeros(1),
                   torch.zeros(1), action_masks=np.ones((1, 2)))
    buffer.compute_returns_and_advantage(torch.zeros(1), np.array([True]))
    expected = [1 + 0.9 * (2 + 0.9**3 * (3 + 0.9**2 * 4)), 2 + 0.9**3 * (3 + 0.9**2 * 4), 3 + 0.9**2 * 4, 4]
    np.testing.assert_allclose(buffer.returns[:, 0], expected, rtol=1e-6)


def test_M7_training_env_rewards_and_seeds():
    """Rewards are each decision's ticks discounted from its first (M7), same-step autoreset as SB3
    expects; training seeds avoid evaluation's. Checked against RobotEnv replaying each env."""
    pytest.importorskip("sb3_contrib")
    from policies.lab.train import TRAIN_SEED_BASE, RestaurantVecEnv
    from restaurant_marl import RobotEnv
    from restaurant_marl.rewards import discounted

    vec = RestaurantVecEnv(RestaurantConfig(illegal_action="penalize"), 4, 0.9)
    assert vec.seed(2) == [TRAIN_SEED_BASE + 8 + i for i in range(4)]
    vec.reset()
    scalars = [RobotEnv(obs_mode="flat", include_belief=True) for _ in range(4)]
    for i, env in enumerate(scalars):
        env.reset(seed=TRAIN_SEED_BASE + 8 + i)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(300):
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in vec.action_masks()])
        vec.step_async(actions)
        obs, rewards, dones, infos = vec.step_wait()
        for i, env in enumerate(scalars):
            last, _, term, trunc, info = env.step(int(actions[i]))
            assert rewards[i] == pytest.approx(discounted(info["tick_rewards"], 0.9), rel=1e-6, abs=1e-4)
            assert dones[i] == (term or trunc) and infos[i]["ticks"] == info["ticks"]
            if dones[i]:
                ended += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], last)
                last, _ = env.reset()
            np.testing.assert_array_equal(obs[i], last)
    assert ended >= 4


def _fake_model(folder, drop=(), **changes):
    """A zip with SB3's 'data' entry and a model.json beside it: valid unless changed; ``drop``
    removes keys, ("everything",) writes no model.json."""
    import zipfile

    with zipfile.ZipFile(folder / "model.zip", "w") as z:
        z.writestr("data", "{}")
    size = 26 + 3 * 6  # the default restaurant's flat observation with the belief
    meta = {"version": 1, "algorithm": "MaskablePPO", "obs_mode": "flat", "include_belief": True,
            "config": RestaurantConfig().to_dict(), "obs_mean": [0.0] * size, "obs_var": [1.0] * size,
            "clip_obs": 10.0, "epsilon": 1e-8, **changes}
    if drop != ("everything",):
        (folder / "model.json").write_text(json.dumps({k: v for k, v in meta.items() if k not in drop}))
    return str(folder / "model.zip")


def test_sb3_policy_accepts_a_valid_sidecar(tmp_path):
    assert policies.make("sb3", RestaurantConfig(), path=_fake_model(tmp_path)).meta["clip_obs"] == 10.0


@pytest.mark.parametrize("changes", [{"clip_obs": -10}, {"clip_obs": float("inf")}, {"include_belief": "false"},
                                     {"obs_mean": None}, {"obs_mean": 0.0}, {"obs_var": [-1.0] * 44},
                                     {"epsilon": 0}, {"version": 99}, {"algorithm": "DQN"}, {"obs_mode": "dict"},
                                     {"config": "x"}, {"obs_mean": [[0.0]] * 44}, {"obs_mean": [float("nan")] * 44}])
def test_sb3_policy_refuses_a_bad_sidecar_when_built(changes, tmp_path):
    with pytest.raises(ValueError, match="model.json"):
        policies.make("sb3", RestaurantConfig(), path=_fake_model(tmp_path, **changes))


def test_sb3_policy_refuses_a_sidecar_without_its_config(tmp_path):
    with pytest.raises(ValueError, match="model.json"):
        policies.make("sb3", RestaurantConfig(), path=_fake_model(tmp_path, drop=("config",)))


@pytest.mark.parametrize("content", [b"random bytes", b""])
def test_sb3_policy_refuses_a_file_that_is_no_model_when_built(content, tmp_path):
    (tmp_path / "model.zip").write_bytes(content)
    with pytest.raises(ValueError, match="sb3.path"):
        policies.make("sb3", path=str(tmp_path / "model.zip"))
