"""``restaurant-marl train``: MaskablePPO on the batched env, discounted per tick, with a learning curve.

Semi-Markov discounting. A decision lasts ``info["ticks"]`` ticks (a GOTO 1-3, M6) and returns
are discounted per tick (M7), so a decision's value is ``r + gamma ** ticks * V(next)``, not
PPO's ``r + gamma * V(next)``. Here the reward of a decision is its ticks' rewards discounted
from its first tick (``sum_k gamma ** k * tick_rewards[k]``), and :class:`SemiMarkovBuffer`
discounts each step of GAE by ``gamma ** ticks`` of that step: the advantages and value targets
are those of the per-tick discounted return that ``evaluate`` reports. An episode's end at
``max_ticks`` is treated as terminal (the return evaluated stops there; the observation has no
clock, and ``0.95 ** 180`` is 1e-4 of the first tick).

PPO collects whole rollouts (16 envs x 256 decisions = 4096 steps), so ``--steps`` is rounded up
to a whole number of them (``steps_trained`` in train.json), and the learning curve has a point
at most once per update, the last one the saved model's.

Observations are the flat float32 vector with the belief (``obs_mode="flat"``,
``include_belief=True``), normalized by ``VecNormalize`` (running mean and variance, clipped at
10); rewards, which reach -1024 per table per tick, are scaled by the running deviation of the
return discounted per decision (``VecNormalize``'s own estimate: only a scale). The normalization is saved beside the model (``model.json``), which
:class:`policies.learned.SB3Policy` reads back.

This module imports torch and sb3-contrib (the ``[rl]`` extra): the command line imports it
only for ``train``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.buffers import MaskableRolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from restaurant_marl import RestaurantConfig
from restaurant_marl.batch import MAX_TICKS_PER_DECISION
from restaurant_marl.vector import WaitingTablesVectorEnv

from .. import learned
from . import evaluate as ev
from . import report
from .backends import ProcessBackend, SerialBackend
from .outputs import atomic_path, write_all

__all__ = ["TrainRun", "RestaurantVecEnv", "SemiMarkovBuffer", "agent_returns", "train", "TRAIN_OUTPUTS",
           "TRAIN_SEED_BASE", "VALIDATION_SEED_BASE"]

TRAIN_OUTPUTS = ("model.zip", "model.json", "learning_curve.png", "train.json", "results.json")
TRAIN_SEED_BASE = 1_000_000  # training episodes: seeds far from evaluate's 0, 1, 2, ...
VALIDATION_SEED_BASE = 500_000  # the learning curve's episodes
HYPERPARAMETERS = {"n_envs": 16, "n_steps": 256, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4,
                   "gae_lambda": 0.95, "ent_coef": 0.01, "net_arch": [128, 128], "clip_obs": 10.0}


@dataclass(frozen=True)
class TrainRun:
    """A checked ``train`` command line."""

    config: RestaurantConfig
    steps: int
    seed: int
    out: Path
    discount: float = 0.95
    evaluations: int = 10
    validation_episodes: int = 20
    episodes: int = 100  # the final table's held-out seeds: 0 .. episodes - 1
    workers: int = 1
    quiet: bool = False


class RestaurantVecEnv(VecEnv):
    """SB3's VecEnv over :class:`WaitingTablesVectorEnv` (same-step autoreset, as SB3 expects):
    rewards discounted within each decision, ``last_ticks`` for :class:`SemiMarkovBuffer`."""

    def __init__(self, config: RestaurantConfig, num_envs: int, discount: float) -> None:
        self.venv = WaitingTablesVectorEnv(num_envs, include_belief=True, obs_mode="flat", config=config,
                                           autoreset_mode="same_step")
        self.render_mode = None
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self.weights = discount ** np.arange(MAX_TICKS_PER_DECISION)
        self.last_ticks = np.ones(num_envs, dtype=np.int64)
        self._actions = np.zeros(num_envs, dtype=np.int64)

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Training episodes take seeds from ``TRAIN_SEED_BASE``: never the evaluation's."""
        seed = 0 if seed is None else int(seed)
        self._seeds = [TRAIN_SEED_BASE + seed * self.num_envs + i for i in range(self.num_envs)]
        return self._seeds

    def reset(self) -> np.ndarray:
        seeds = self._seeds if all(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def step_wait(self):
        obs, _, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        ticks, tick_rewards = info["ticks"], info["tick_rewards"]
        if dones.any():  # an ended env's info is its reset's; its last step's is under final_info
            final = info["final_info"]
            ticks = np.where(dones, final["ticks"], ticks)
            tick_rewards = np.where(dones[:, None], final["tick_rewards"], tick_rewards)
        self.last_ticks = ticks
        rewards = tick_rewards @ self.weights
        infos: list[dict[str, Any]] = [{"ticks": int(t)} for t in ticks]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def action_masks(self) -> np.ndarray:
        """Every env's legal actions, bool (num_envs, n_actions): how MaskablePPO finds masking."""
        return self.venv.action_masks()

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        if method_name != "action_masks":
            raise AttributeError(f"RestaurantVecEnv has no per-env method {method_name!r}")
        masks = self.venv.action_masks()
        return [masks[i] for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))


class SemiMarkovBuffer(MaskableRolloutBuffer):
    """MaskablePPO's buffer with GAE discounted by ``gamma ** ticks`` per step (see the module doc).

    ``clock`` (the :class:`RestaurantVecEnv`, set after the model is built) gives the ticks of
    the step being added: ``add`` runs right after the env's ``step``.
    """

    clock: RestaurantVecEnv | None = None

    def reset(self) -> None:
        super().reset()
        self.discounts = np.full((self.buffer_size, self.n_envs), self.gamma, dtype=np.float32)

    def add(self, *args, **kwargs) -> None:
        if self.clock is not None:
            self.discounts[self.pos] = self.gamma ** self.clock.last_ticks
        super().add(*args, **kwargs)

    def compute_returns_and_advantage(self, last_values: torch.Tensor, dones: np.ndarray) -> None:
        last_values = last_values.clone().cpu().numpy().flatten()
        last_gae = 0.0
        for step in reversed(range(self.buffer_size)):
            if step == self.buffer_size - 1:
                next_live, next_values = 1.0 - dones.astype(np.float32), last_values
            else:
                next_live, next_values = 1.0 - self.episode_starts[step + 1], self.values[step + 1]
            discount = self.discounts[step]
            delta = self.rewards[step] + discount * next_values * next_live - self.values[step]
            last_gae = delta + discount * self.gae_lambda * next_live * last_gae
            self.advantages[step] = last_gae
        self.returns = self.advantages + self.values


def agent_returns(model: MaskablePPO, normalize: Callable[[np.ndarray], np.ndarray], config: RestaurantConfig,
                  seeds: list[int], discount: float) -> np.ndarray:
    """The agent's discounted return (M7, per tick) on each seed, all episodes in one batch."""
    venv = WaitingTablesVectorEnv(len(seeds), include_belief=True, obs_mode="flat", config=config)
    obs, _ = venv.reset(seed=list(seeds))
    live, weight, total = np.ones(len(seeds), dtype=bool), np.ones(len(seeds)), np.zeros(len(seeds))
    while live.any():
        actions, _ = model.predict(normalize(obs), action_masks=venv.action_masks(), deterministic=True)
        obs, _, terminated, truncated, info = venv.step(np.asarray(actions, dtype=np.int64))
        for k in range(info["tick_rewards"].shape[1]):
            now = live & (info["ticks"] > k)
            total += np.where(now, weight * info["tick_rewards"][:, k], 0.0)
            weight = np.where(now, weight * discount, weight)
        live &= ~(terminated | truncated)
    return total


def _sidecar(config: RestaurantConfig, norm: VecNormalize, steps: int) -> str:
    rms = norm.obs_rms
    return json.dumps({"version": learned.SIDECAR_VERSION, "algorithm": "MaskablePPO", "obs_mode": "flat",
                       "include_belief": True, "config": config.to_dict(), "steps": steps,
                       "obs_mean": rms.mean.tolist(), "obs_var": rms.var.tolist(), "clip_obs": norm.clip_obs,
                       "epsilon": norm.epsilon}, indent=1) + "\n"


def _save_model(model: MaskablePPO, norm: VecNormalize, config: RestaurantConfig, folder: Path, stem: str) -> None:
    """``stem.zip`` and ``stem.json``, each replaced in one rename (a checkpoint survives a kill)."""
    with atomic_path(folder / f"{stem}.zip") as temp:  # the temporary name keeps ".zip": save writes it as is
        model.save(str(temp))
    with atomic_path(folder / f"{stem}.json") as temp:
        temp.write_text(_sidecar(config, norm, model.num_timesteps), encoding="utf-8")


class _Progress(BaseCallback):
    """A tqdm bar over the steps, the learning curve's evaluations, and a checkpoint at each."""

    def __init__(self, run: TrainRun, norm: VecNormalize, seeds: list[int], on_point: Callable[[dict], None],
                 rollout: int):
        super().__init__()
        self.run, self.norm, self.seeds, self.on_point = run, norm, seeds, on_point
        self.every = max(rollout, run.steps // run.evaluations)  # a point per update at most: the model changes
        self.next_at, self.bar = self.every, None

    def _on_training_start(self) -> None:
        if not self.run.quiet and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=self.run.steps, desc="train", unit="step", unit_scale=True, file=sys.stderr)
        self._evaluate()

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(min(self.num_timesteps, self.run.steps) - self.bar.n)
        return True

    def _on_rollout_start(self) -> None:
        """After each update: a point of the curve when its turn has come (the model just changed)."""
        if self.num_timesteps >= self.next_at:
            while self.next_at <= self.num_timesteps:
                self.next_at += self.every
            self._evaluate()

    def _evaluate(self) -> None:
        returns = agent_returns(self.model, self.norm.normalize_obs, self.run.config, self.seeds, self.run.discount)
        point = {"steps": int(self.num_timesteps), "seconds": time.perf_counter(), **_mean_ci(returns)}
        self.on_point(point)
        _save_model(self.model, self.norm, self.run.config, self.run.out, "checkpoint")
        if self.bar is not None:
            self.bar.set_postfix(validation=f"{point['mean']:.1f}")

    def _on_training_end(self) -> None:
        """The last point is the saved model's (the final update came after the last rollout)."""
        self._evaluate()
        if self.bar is not None:
            self.bar.close()


def _mean_ci(values: np.ndarray) -> dict[str, Any]:
    from .stats import summary
    s = summary(list(map(float, values)))
    return {"mean": s["mean"], "ci95": s["ci95"], "n": s["n"]}


def _baselines(run: TrainRun, seeds: list[int], backend) -> dict[str, dict[str, Any]]:
    """fcfs's and mtp's returns on the validation seeds: the learning curve's reference lines."""
    tasks = [task for name in ("fcfs", "mtp") for task in
             ev.episode_tasks(run.config, [name], len(seeds), seeds[0], run.discount,
                              {"mtp": {"discount": run.discount}})]
    results = ev.run_tasks(tasks, backend=backend)
    return {name: _mean_ci(np.array([r.discounted_return for r in results if r.policy == name]))
            for name in ("fcfs", "mtp")}


def _plot(path: Path, curve: list[dict], lines: dict[str, dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axis = plt.subplots(figsize=(7, 4))
    try:
        steps = [p["steps"] for p in curve]
        axis.plot(steps, [p["mean"] for p in curve], marker="o", label="MaskablePPO (deterministic)")
        low = [p["ci95"][0] for p in curve]
        if all(v is not None and math.isfinite(v) for v in low):
            axis.fill_between(steps, low, [p["ci95"][1] for p in curve], alpha=0.2)
        for (name, line), color in zip(lines.items(), ("#c44e52", "#55a868")):
            axis.axhline(line["mean"], color=color, linestyle="--", label=f"{name} {line['mean']:.1f}")
        axis.set_yscale("symlog", linthresh=100)  # early returns are 100x the baselines' gap
        axis.set_xlabel("environment steps (decisions)")
        axis.set_ylabel("mean discounted return (95% CI, symlog)")
        axis.set_title(f"learning curve on {curve[0]['n'] if curve else 0} validation seeds")
        axis.legend(loc="best")
        fig.tight_layout()
        fig.savefig(path, dpi=100, format="png")
    finally:
        plt.close(fig)


def train(run: TrainRun) -> dict[str, Any]:
    """Train, write the outputs, and return train.json's content (with the final report)."""
    started = time.perf_counter()
    hp = HYPERPARAMETERS
    vec = RestaurantVecEnv(run.config, hp["n_envs"], run.discount)
    norm = VecNormalize(vec, norm_obs=True, norm_reward=True, clip_obs=hp["clip_obs"], gamma=run.discount)
    model = MaskablePPO("MlpPolicy", norm, n_steps=hp["n_steps"], batch_size=hp["batch_size"],
                        n_epochs=hp["n_epochs"], learning_rate=hp["learning_rate"], gamma=run.discount,
                        gae_lambda=hp["gae_lambda"], ent_coef=hp["ent_coef"], seed=run.seed, device="cpu",
                        rollout_buffer_class=SemiMarkovBuffer, policy_kwargs={"net_arch": list(hp["net_arch"])})
    model.rollout_buffer.clock = vec
    seeds = list(range(VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + run.validation_episodes))
    # spawned workers: forking a process whose torch has started its threads can hang the child
    backend = ProcessBackend(run.workers, start_method="spawn") if run.workers > 1 else SerialBackend()
    lines = _baselines(run, seeds, backend)
    curve: list[dict] = []
    rollout = hp["n_envs"] * hp["n_steps"]
    model.learn(total_timesteps=run.steps, callback=_Progress(run, norm, seeds, curve.append, rollout))
    trained = time.perf_counter() - started
    _save_model(model, norm, run.config, run.out, "model")
    for point in curve:
        point["seconds"] -= started
    params = {"fcfs": {}, "mtp": {"discount": run.discount}, "sb3": {"path": str(run.out / "model.zip")}}
    results = ev.evaluate(run.config, list(params), run.episodes, 0, run.discount, params, backend=backend)
    final = report.make_report(run.config, run.episodes, 0, run.discount, params, results, list(params))
    content = {"command": "train", "config": run.config.to_dict(), "steps": run.steps,
               "steps_trained": int(model.num_timesteps), "seed": run.seed,
               "discount": run.discount, "algorithm": "MaskablePPO", "hyperparameters": hp,
               "training_seconds": trained, "validation_seeds": [seeds[0], len(seeds)], "learning_curve": curve,
               "validation_baselines": lines, "held_out_seeds": [0, run.episodes],
               "versions": {**report.versions(), "torch": torch.__version__}}
    write_all(run.out, {
        "learning_curve.png": lambda path: _plot(path, curve, lines),
        "train.json": lambda path: path.write_text(report.results_json(content), encoding="utf-8"),
        "results.json": lambda path: path.write_text(report.results_json(final), encoding="utf-8"),
    })
    (run.out / "checkpoint.zip").unlink(missing_ok=True)
    (run.out / "checkpoint.json").unlink(missing_ok=True)
    return {"train": content, "report": final}
