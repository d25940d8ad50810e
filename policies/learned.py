"""A learned policy in the same table as the planners: ``policies.make("sb3", config, path="model.zip")``.

It plays a MaskablePPO agent (sb3-contrib) saved by ``restaurant-marl train``. The sidecar
``model.json`` beside ``model.zip`` says which observation the agent was trained on and holds
the observation normalization; the agent acts through ``Policy.act`` like every other policy,
its exact belief kept by the tracker (so the flat observation's belief part is the env's). With
``deterministic=False`` it samples from the agent's action distribution with its own seeded
generator (``seed``, and ``reset(seed=...)``), never torch's global one.
torch and sb3-contrib are imported when the agent first acts, never by ``import policies``:
install them with ``pip install ".[rl]"``.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from restaurant_marl import BeliefState, RestaurantConfig, action_mask
from restaurant_marl.config import check_config
from restaurant_marl.observation import robot_obs_length
from restaurant_marl.validate import check_flag, fail

from .base import Policy

__all__ = ["SB3Policy", "sidecar_path", "SIDECAR_VERSION"]

SIDECAR_VERSION = 1
_FREE = ("illegal_action", "illegal_reward")  # a masked agent never meets them
_HOW = ("build it with the config it was trained on: RestaurantConfig.from_mapping(json.load(open("
        "'model.json'))['config'])")


def sidecar_path(model: Path) -> Path:
    """``DIR/model.zip`` -> ``DIR/model.json``."""
    return model.with_suffix(".json")


def _is_model_archive(path: Path) -> bool:
    """A zip holding SB3's ``data`` entry (read without torch)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return "data" in archive.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def _sidecar_problem(meta: Any) -> str | None:
    """What is wrong with a model.json's content, or None."""
    if not isinstance(meta, dict):
        return "not a JSON object"
    expected = {"version": SIDECAR_VERSION, "algorithm": "MaskablePPO", "obs_mode": "flat"}
    for key, value in expected.items():
        if meta.get(key) != value:
            return f"{key} is {meta.get(key)!r}, expected {value!r}"
    if not isinstance(meta.get("include_belief"), bool) or not isinstance(meta.get("config"), dict):
        return "include_belief must be true or false and config the RestaurantConfig fields"
    try:
        mean, var = np.asarray(meta["obs_mean"], dtype=np.float64), np.asarray(meta["obs_var"], dtype=np.float64)
        clip, eps = float(meta["clip_obs"]), float(meta["epsilon"])
    except (KeyError, TypeError, ValueError) as err:
        return f"obs_mean, obs_var, clip_obs and epsilon must be numbers ({err})"
    if mean.ndim != 1 or mean.shape != var.shape or not (np.isfinite(mean).all() and np.isfinite(var).all()):
        return "obs_mean and obs_var must be equal-length lists of finite numbers"
    if (var < 0).any() or not (0 < clip < math.inf) or not (0 < eps < math.inf):
        return "obs_var must be >= 0, clip_obs and epsilon finite and > 0"
    return None


class SB3Policy(Policy):
    """A MaskablePPO agent trained by restaurant-marl train (path= its model.zip; needs the [rl] extra)."""

    name = "sb3"

    def __init__(self, config: RestaurantConfig, path: str = "", deterministic: bool = True,
                 seed: int | None = None) -> None:
        check_config(self.name, config)
        self.path = Path(path) if isinstance(path, (str, Path)) and str(path) else None
        if self.path is None or not self.path.is_file():
            fail(self.name, "path", path, "the model.zip a `restaurant-marl train` run wrote (a file that exists)")
        self.deterministic = check_flag(self.name, "deterministic", deterministic)
        self.meta = self._sidecar(config)
        self._model = None
        super().__init__(config, seed)

    def _sidecar(self, config: RestaurantConfig) -> dict[str, Any]:
        """The sidecar's observation settings, checked against ``config``; the zip checked to be a
        saved model (without importing torch: its ``data`` entry)."""
        if not _is_model_archive(self.path):
            fail(self.name, "path", str(self.path), "a model.zip saved by `restaurant-marl train` (this file is not "
                 "a Stable-Baselines3 model archive)")
        side = sidecar_path(self.path)
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
            problem = _sidecar_problem(meta)
        except (OSError, ValueError) as err:
            problem = str(err)
        if problem:
            raise ValueError(f"{self.name}: {side} is missing or invalid ({problem}); a model saved by "
                             "`restaurant-marl train` has it beside model.zip") from None
        mean, var = np.asarray(meta["obs_mean"], dtype=np.float64), np.asarray(meta["obs_var"], dtype=np.float64)
        size = robot_obs_length(config) + (config.n_tables * (config.sat_max + 1) if meta["include_belief"] else 0)
        if mean.shape != (size,):
            raise ValueError(f"{self.name}: {self.path} was trained on observations of {mean.shape[0]} entries, "
                             f"this config's have {size} (n_tables={config.n_tables}); {_HOW}")
        trained = meta["config"]
        differ = [k for k, v in config.to_dict().items() if trained.get(k) != v and k not in _FREE]
        if differ:
            raise ValueError(f"{self.name}: {self.path} was trained in another restaurant ("
                             + ", ".join(f"{k}={trained[k]!r}, here {getattr(config, k)!r}" for k in differ[:3])
                             + f"); {_HOW}")
        meta["obs_mean"], meta["obs_var"] = mean, var
        return meta

    def _load(self):
        if self._model is None:
            try:
                from sb3_contrib import MaskablePPO
            except ImportError as err:
                raise ImportError(f"policy 'sb3' needs sb3-contrib and torch: pip install \".[rl]\" ({err})") from None
            self._model = MaskablePPO.load(str(self.path), device="cpu")
        return self._model

    def observation(self, belief: BeliefState, readings: np.ndarray | None = None) -> np.ndarray:
        """The normalized flat observation the agent was trained on, built from a belief."""
        cfg, meta = self.config, self.meta
        parts = [np.asarray(belief.robot, dtype=np.float64)]
        parts += [np.asarray(tb.obs, dtype=np.float64) for tb in belief.tables]
        if cfg.enable_ask:
            parts.append(np.full(cfg.n_tables, -1.0) if readings is None else np.asarray(readings, dtype=np.float64))
        if meta["include_belief"]:
            parts.append(belief.sat_matrix().astype(np.float32).ravel())
        flat = np.concatenate(parts).astype(np.float32)
        scaled = (flat - meta["obs_mean"]) / np.sqrt(meta["obs_var"] + meta["epsilon"])
        return np.clip(scaled, -meta["clip_obs"], meta["clip_obs"]).astype(np.float32)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._readings = None

    def prepare(self) -> None:
        self._load()

    def act(self, observation: Any, info: dict | None = None) -> int:
        self._readings = self._robot_vector(observation)[2 + 8 * self.config.n_tables:]
        return super().act(observation, info)

    def act_belief(self, belief: BeliefState) -> int:
        readings = self._readings if self.config.enable_ask else None
        mask = action_mask(self.config, belief.robot, [tb.obs for tb in belief.tables]).astype(bool)
        model, obs = self._load(), self.observation(belief, readings)
        if self.deterministic:
            action, _ = model.predict(obs, action_masks=mask, deterministic=True)
            return int(action)
        import torch  # sampled from the policy's own generator (E2), not torch's global one

        with torch.no_grad():
            tensor, _ = model.policy.obs_to_tensor(obs)
            probs = model.policy.get_distribution(tensor, action_masks=mask).distribution.probs[0].numpy()
        probs = np.where(mask, probs.astype(np.float64), 0.0)
        return int(self.rng.choice(len(probs), p=probs / probs.sum()))
