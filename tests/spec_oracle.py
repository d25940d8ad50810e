"""An independent, literal reading of the spec's tick rules, for cross-checking the library.

Written from ``docs/spec.md`` without using ``restaurant_marl.table``:
dict-based and step by step, slow and plain on purpose.
"""

from __future__ import annotations

import math

import numpy as np

KEYS = ("food", "water", "cook", "request", "hand", "ts", "tr", "tq")


def level(t, q, time_max):
    return (t * q) // time_max


def busy(s):
    return s["food"] in (1, 2) or s["water"] in (1, 2)


def waiting(s):
    return s["hand"] == 1 and not busy(s)


def tick(cfg, state: dict, action: str, sat_after_m8: int | None = None):
    """One tick of one table: returns (next state dict, sat' , reward), M8-M11 in order.

    ``action`` in NOOP, SERVE, FNR, BE_BACK, ASK, TRAVEL; ``sat_after_m8`` fixes M8's outcome.
    """
    s = dict(state)
    pre = dict(state)
    if s["request"] == 0:
        return s, 0.0
    if action in ("SERVE", "FNR", "BE_BACK") and s["hand"] == 1 and sat_after_m8 is not None:
        s["sat"] = sat_after_m8  # M8 (the caller chose the outcome)
    reset = set()
    if action == "SERVE":  # M9
        r = s["request"]
        if r == 8:
            empty = {k: 0 for k in KEYS}
            empty["sat"] = s["sat"]
            return empty, 5.0 * (cfg.sat_max - s["sat"] + 1)
        s["request"] = r + 1
        s["tq"] = 0
        reset.add("tq")
        if r == 2:
            s["cook"], s["tr"] = 0, 0
            reset.add("tr")
        if r in (3, 4):
            s["food" if r == 3 else "water"] = 1
            s["ts"] = 0
            reset.add("ts")
        if r == 7:
            s["hand"] = 0
    T = cfg.time_max
    if waiting(s) and "tq" not in reset and s["tq"] < T:  # M10
        q = cfg.sat_max + 1 if s["request"] == 3 else cfg.sat_max
        grew = level(s["tq"] + 1, q, T) - level(s["tq"], q, T)
        s["tq"] += 1
        steps = grew if cfg.level_drop == "each" else min(grew, 1)
        s["sat"] = max(0, s["sat"] - steps)
    if busy(s) and "ts" not in reset and s["ts"] < T:
        grew = level(s["ts"] + 1, 3, T) - level(s["ts"], 3, T)
        s["ts"] += 1
        steps = grew if cfg.level_drop == "each" else min(grew, 1)
        for k in ("food", "water"):
            if s[k] in (1, 2):
                s[k] = min(3, s[k] + steps)
    if s["request"] == 3:
        if s["cook"] == 2 and "tr" not in reset and s["tr"] < T:
            s["tr"] += 1
        s["cook"] = min(2, level(s["tq"], 3, T))
    # M11
    sat2, t = s["sat"], min(pre["tq"], cfg.penalty_time_cap)
    if action == "SERVE":
        reward = 5.0 * (cfg.sat_max - sat2 + 1)
    elif action == "TRAVEL" and not cfg.goto_accrues_wait_penalty:
        reward = 0.0
    elif waiting(pre) and sat2 < len(cfg.penalty_bases):
        reward = -math.pow(cfg.penalty_bases[sat2], t)
    elif sat2 >= len(cfg.penalty_bases) and sat2 > pre["sat"]:
        reward = 1.0
    else:
        reward = 0.0
    return s, reward


def m8_support(cfg, state, action):
    """The sats M8 can produce, with probabilities."""
    sat = state["sat"]
    if action not in ("SERVE", "FNR", "BE_BACK") or state["hand"] != 1 or state["request"] == 0:
        return {sat: 1.0}
    p = cfg.p_up_very_unsatisfied if sat == 0 else (0.0 if sat == cfg.sat_max else cfg.p_up)
    return {k: v for k, v in {sat: 1 - p, sat + 1: p}.items() if v > 0}


def belief_tick(cfg, obs: dict, b: np.ndarray, action: str) -> np.ndarray:
    """The exact sat distribution after one tick, by enumerating every sat."""
    out = np.zeros_like(b)
    for sat, mass in enumerate(b):
        if mass == 0:
            continue
        for sat1, p in m8_support(cfg, dict(obs, sat=sat), action).items():
            nxt, _ = tick(cfg, dict(obs, sat=sat), action, sat1)
            out[nxt["sat"]] += mass * p
    return out


def ask_posterior(cfg, b: np.ndarray, z: int) -> np.ndarray:
    like = np.zeros(len(b))
    for s in range(len(b)):
        nbrs = [v for v in (s - 1, s + 1) if 0 <= v <= cfg.sat_max]
        like[s] = cfg.ask_accuracy if z == s else ((1 - cfg.ask_accuracy) / len(nbrs) if z in nbrs else 0.0)
    post = b * like
    return post / post.sum()
