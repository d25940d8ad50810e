"""The ``restaurant-marl`` command: ``evaluate``, ``render``, ``policies``.

    restaurant-marl evaluate [--tables N] [--config scenario.toml] [--policies a,b,c] [--episodes E]
                             [--seed S] [--horizon H] [--discount G] [--workers W] [--out DIR]
                             [--trace] [--quiet]
    restaurant-marl render --policy P [--seed S] [--tables N] [--config scenario.toml] --out episode.gif
    restaurant-marl policies

Bad command lines and bad scenario files print a usage message and exit 2, never a traceback.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import sys
from pathlib import Path
from typing import Any, Sequence

import policies
from restaurant_marl import RestaurantConfig, __version__

from . import evaluate as ev

DEFAULT_POLICIES = "fcfs,greedy,mtp"


class UsageError(Exception):
    """A bad command line or scenario: reported with the usage, exit status 2."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="restaurant-marl", description="Evaluate and watch robot-waiter policies.")
    sub = parser.add_subparsers(dest="command", required=True)
    e = sub.add_parser("evaluate", help="compare policies on paired seeds; write results.json, "
                                         "episodes.csv and comparison.png")
    _config_args(e)
    e.add_argument("--policies", default=DEFAULT_POLICIES, help=f"comma-separated names (default {DEFAULT_POLICIES})")
    e.add_argument("--episodes", type=int, default=100, help="episodes per policy (default 100)")
    e.add_argument("--seed", type=int, default=0, help="episode k uses seed S + k for every policy (default 0)")
    e.add_argument("--horizon", type=int, default=None, help="planners' horizon in ticks (default: each planner's own)")
    e.add_argument("--discount", type=float, default=0.95, help="per-tick discount for returns and planners (0.95)")
    e.add_argument("--workers", type=int, default=1, help="processes (default 1); results are identical")
    e.add_argument("--out", default="results", help="output directory (default ./results)")
    e.add_argument("--trace", action="store_true", help="also write trace.csv, one row per decision")
    e.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    r = sub.add_parser("render", help="draw one episode of a policy as a GIF")
    _config_args(r)
    r.add_argument("--policy", required=True, help="policy name (see `restaurant-marl policies`)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--horizon", type=int, default=None)
    r.add_argument("--fps", type=int, default=4)
    r.add_argument("--out", required=True, help="the GIF to write, e.g. episode.gif")
    sub.add_parser("policies", help="list the policies and their parameters")
    return parser


def _config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tables", type=int, default=None, help="number of tables (default 3, or the scenario's)")
    p.add_argument("--config", default=None, help="a TOML scenario of RestaurantConfig fields")


def load_config(path: str | None, tables: int | None) -> RestaurantConfig:
    """The scenario file's config (TOML, RestaurantConfig fields), ``--tables`` on top."""
    values: dict[str, Any] = {}
    if path is not None:
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib
        try:
            with open(path, "rb") as f:
                values = tomllib.load(f)
        except OSError as err:
            raise UsageError(f"cannot read scenario {path}: {err.strerror}") from None
        except tomllib.TOMLDecodeError as err:
            raise UsageError(f"scenario {path} is not valid TOML: {err}") from None
        values = values.get("restaurant", values)
    if tables is not None:
        values["n_tables"] = tables
    try:
        return RestaurantConfig.from_mapping(values)
    except (ValueError, TypeError) as err:
        raise UsageError(f"scenario {path or '(command line)'}: {err}") from None


def _policy_params(names: list[str], horizon: int | None, discount: float) -> dict[str, dict[str, Any]]:
    params: dict[str, dict[str, Any]] = {}
    for name in names:
        if name not in policies.REGISTRY:
            raise UsageError(f"unknown policy {name!r}; available: {', '.join(policies.REGISTRY)}")
        accepted = policies.available()[name]["parameters"]
        params[name] = {}
        if "discount" in accepted:
            params[name]["discount"] = discount
        if horizon is not None and "horizon" in accepted:
            params[name]["horizon"] = horizon
    return params


def _progress(total: int, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return lambda it: tqdm(it, total=total, desc="episodes", unit="ep", file=sys.stderr)


def cmd_evaluate(args: argparse.Namespace) -> int:
    cfg = load_config(args.config, args.tables)
    names = [n.strip() for n in args.policies.split(",") if n.strip()]
    if not names:
        raise UsageError("--policies needs at least one name")
    if args.episodes < 1 or args.workers < 1:
        raise UsageError("--episodes and --workers must be >= 1")
    if not 0 < args.discount <= 1:
        raise UsageError(f"--discount {args.discount} must be in (0, 1]")
    if args.horizon is not None and args.horizon < 1:
        raise UsageError(f"--horizon {args.horizon} must be >= 1")
    params = _policy_params(names, args.horizon, args.discount)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = ev.evaluate(cfg, names, args.episodes, args.seed, args.discount, params, args.workers,
                          args.trace, progress=_progress(len(names) * args.episodes, args.quiet))
    summary = ev.aggregate(results)
    report = {"config": _config_dict(cfg), "episodes": args.episodes, "seed": args.seed,
              "discount": args.discount, "policy_parameters": params, "versions": _versions(),
              "policies": summary, "paired_differences": _differences(results, names)}
    (out / "results.json").write_text(json.dumps(report, indent=2, default=_json_default))
    _write_csv(out / "episodes.csv", [r.row() for r in results])
    if args.trace:
        _write_csv(out / "trace.csv", [dict(policy=r.policy, seed=r.seed, **row) for r in results for row in r.trace])
    _plot(out / "comparison.png", summary, report["paired_differences"])
    if not args.quiet:
        print(format_table(summary, report["paired_differences"], args.discount))
        print(f"wrote {out / 'results.json'}, {out / 'episodes.csv'}, {out / 'comparison.png'}"
              + (f", {out / 'trace.csv'}" if args.trace else ""))
    return 0


def _differences(results, names: list[str]) -> dict[str, Any]:
    """Every later-named policy against every earlier one (baselines first), on the same seeds."""
    return {f"{b} - {a}": ev.paired_difference(results, b, a)
            for k, a in enumerate(names) for b in names[k + 1:]}


def _config_dict(cfg: RestaurantConfig) -> dict[str, Any]:
    return {name: getattr(cfg, name) for name in RestaurantConfig.field_names()}


def _versions() -> dict[str, str]:
    import gymnasium
    import numpy
    import pettingzoo
    return {"restaurant-marl": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
            "gymnasium": gymnasium.__version__, "pettingzoo": pettingzoo.__version__,
            "platform": platform.platform()}


def _json_default(value):
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as f:
        if not rows:
            return
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def format_table(summary: dict[str, Any], differences: dict[str, Any], discount: float) -> str:
    lines = [f"{'policy':<14} {'episodes':>8} {'discounted return (95% CI)':>34} {'return':>10} {'ticks':>6} "
             f"{'s/decision':>11} {'p95 s':>8} {'leave sat':>9}"]
    for name, s in summary.items():
        d = s["discounted_return"]
        ci = f"{d['mean']:10.1f} [{d['ci95'][0]:9.1f}, {d['ci95'][1]:9.1f}]"
        sat = s["mean_leave_satisfaction"]
        lines.append(f"{name:<14} {s['episodes']:>8} {ci:>34} {s['return']['mean']:>10.1f} {s['ticks']['mean']:>6.1f} "
                     f"{s['decision_seconds']['mean']:>11.5f} {s['decision_seconds']['p95']:>8.4f} "
                     f"{'-' if sat is None else f'{sat:.2f}':>9}")
    for label, d in differences.items():
        lines.append(f"paired {label}: {d['mean']:.1f}, 95% CI [{d['ci95'][0]:.1f}, {d['ci95'][1]:.1f}] "
                     f"over {d['n']} seeds (discount {discount})")
    return "\n".join(lines)


def _plot(path: Path, summary: dict[str, Any], differences: dict[str, Any]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    means = [summary[n]["discounted_return"]["mean"] for n in names]
    lows = [summary[n]["discounted_return"]["ci95"][0] for n in names]
    highs = [summary[n]["discounted_return"]["ci95"][1] for n in names]
    err = [[0 if math.isnan(lo) else m - lo for m, lo in zip(means, lows)],  # NaN: one episode, no CI
           [0 if math.isnan(hi) else hi - m for m, hi in zip(means, highs)]]
    secs = [summary[n]["decision_seconds"]["mean"] for n in names]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.bar(names, means, yerr=err, capsize=6, color="#4c72b0")
    left.set_ylabel("discounted return (mean, 95% CI)")
    left.axhline(0, color="black", linewidth=0.8)
    left.set_title("return")
    right.bar(names, secs, color="#dd8452")
    right.set_yscale("log")
    right.set_ylabel("seconds per decision (mean, log)")
    right.set_title("decision time")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def cmd_render(args: argparse.Namespace) -> int:
    import gymnasium

    import restaurant_marl

    cfg = load_config(args.config, args.tables)
    params = _policy_params([args.policy], args.horizon, 0.95)[args.policy]
    policy = policies.make(args.policy, cfg, **params)
    env = gymnasium.make(restaurant_marl.ENV_ID, config=cfg, render_mode="rgb_array")
    obs, info = env.reset(seed=args.seed)
    policy.reset(seed=args.seed)
    frames, done = [env.render()], False
    while not done:
        obs, _, term, trunc, info = env.step(policy.act(obs, info))
        frames.append(env.render())
        done = term or trunc
    restaurant_marl.save_gif(frames, args.out, fps=args.fps)
    print(f"wrote {args.out}: {len(frames)} frames, {info['tick']} ticks")
    return 0


def cmd_policies(_: argparse.Namespace) -> int:
    for name, entry in policies.available().items():
        params = ", ".join(f"{k}={v!r}" for k, v in entry["parameters"].items())
        print(f"{name:<14} {entry['description']}\n{'':<14} parameters: {params or '-'}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    commands = {"evaluate": cmd_evaluate, "render": cmd_render, "policies": cmd_policies}
    try:
        return commands[args.command](args)
    except UsageError as err:
        parser.print_usage(sys.stderr)
        print(f"restaurant-marl: error: {err}", file=sys.stderr)
        return 2
    except ImportError as err:  # an optional extra is missing: say which
        print(f"restaurant-marl: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
