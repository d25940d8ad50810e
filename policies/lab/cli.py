"""The ``restaurant-marl`` command: ``evaluate``, ``render``, ``train``, ``sweep``, ``report``, ``policies``.

    restaurant-marl evaluate [--tables N] [--config scenario.toml] [--policies SPEC,SPEC,...] [--episodes E]
                             [--seed S] [--horizon H] [--time-budget SECONDS] [--discount G] [--workers W]
                             [--backend processes|ray] [--ray-address ADDR] [--out DIR] [--trace] [--quiet]
    restaurant-marl render --policy SPEC [--seed S] [--tables N] [--config scenario.toml] [--horizon H]
                           [--time-budget SECONDS] [--fps F] [--max-frames M] --out episode.gif
    restaurant-marl train [--tables N] [--config scenario.toml] [--steps S] [--seed S] [--episodes E]
                          [--evaluations K] [--discount G] [--workers W] [--out DIR] [--quiet]
    restaurant-marl sweep grid.toml --out DIR [--backend processes|ray] [--workers W] [--ray-address ADDR] [--quiet]
    restaurant-marl report DIR
    restaurant-marl policies [--tables N] [--config scenario.toml]

A policy is a spec, ``name[:key=value[:key=value...]]`` (:mod:`policies.lab.specs`): ``--policies
fcfs,mtp:horizon=6,mtp:horizon=10`` compares three, each its own row, labelled by its spec;
``--horizon``, ``--discount`` and ``--time-budget`` are defaults a spec's own key overrides.

Every argument is checked, and every policy built once, before any episode runs: a bad command
line, spec, scenario or output path prints the usage and a message naming it, exit status 2,
never a traceback. Outputs are renamed into place only when complete, under a lock on the output
folder, and an evaluation's folder holds only that run's files (:mod:`policies.lab.outputs`).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import policies
from restaurant_marl import RestaurantConfig
from restaurant_marl.render import check_render_mode

from . import evaluate as ev
from . import report
from .outputs import OutputError, OutputLock, prepare_output_dir, remove_stale, write_all
from .scenario import ScenarioError, load_config
from .backends import BACKENDS
from .specs import PolicySpec, parse_spec, parse_specs

DEFAULT_POLICIES = "fcfs,whittle,mtp,mtp-adaptive"
EVALUATE_OUTPUTS = ("results.json", "episodes.csv", "trace.csv", "comparison.png")
MAX_GIF_FPS = 100  # GIF frame delays are whole hundredths of a second


class UsageError(Exception):
    """A bad command line or scenario: reported with the usage, exit status 2."""


@dataclass(frozen=True)
class EvaluateRun:
    """A checked ``evaluate`` command line: everything the run needs."""

    config: RestaurantConfig
    names: list[str]  # the specs as given: the results' labels
    params: dict[str, dict[str, Any]]  # per spec, what it is built with
    episodes: int
    seed: int
    discount: float
    workers: int
    out: Path
    trace: bool
    quiet: bool
    backend: Any = None  # policies.lab.backends: where the episodes run


@dataclass(frozen=True)
class RenderRun:
    """A checked ``render`` command line."""

    config: RestaurantConfig
    policy: str  # the registered name
    params: dict[str, Any]
    seed: int
    fps: int
    out: Path
    max_frames: int


# -- the command line -------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="restaurant-marl", description="Evaluate and watch robot-waiter policies.")
    sub = parser.add_subparsers(dest="command", required=True)
    e = sub.add_parser("evaluate", help="compare policies on paired seeds; write results.json, "
                                         "episodes.csv and comparison.png")
    e.set_defaults(command_parser=e)  # a usage error prints this command's usage
    _config_args(e)
    e.add_argument("--policies", default=DEFAULT_POLICIES,
                   help="comma-separated specs name[:key=value...], e.g. fcfs,mtp:horizon=6,mtp:horizon=10: each "
                        "its own row; a spec's keys override --horizon, --discount, --time-budget "
                        f"(default {DEFAULT_POLICIES})")
    e.add_argument("--episodes", type=int, default=100, help="episodes per policy (default 100)")
    e.add_argument("--seed", type=int, default=0, help="episode k uses seed S + k for every policy (default 0)")
    e.add_argument("--horizon", type=int, default=None, help="planners' horizon in ticks (default: each planner's own)")
    e.add_argument("--time-budget", type=float, default=None,
                   help="planners' seconds per decision (default: each planner's own; mtp and exhaustive: none)")
    e.add_argument("--discount", type=float, default=0.95, help="per-tick discount for returns and planners (0.95)")
    e.add_argument("--workers", type=int, default=None,
                   help="processes (default and at most: the usable cores); results are identical")
    e.add_argument("--out", default="results", help="output folder (default ./results); files of earlier "
                                                     "runs that this run does not write are removed")
    _backend_args(e)
    e.add_argument("--trace", action="store_true", help="also write trace.csv, one row per decision")
    e.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    r = sub.add_parser("render", help="draw one episode of a policy as a GIF")
    r.set_defaults(command_parser=r)
    _config_args(r)
    r.add_argument("--policy", required=True,
                   help="a policy spec name[:key=value...], e.g. mtp:horizon=6 (see `restaurant-marl policies`)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--horizon", type=int, default=None)
    r.add_argument("--time-budget", type=float, default=None, help="planners' seconds per decision")
    r.add_argument("--fps", type=int, default=4, help=f"frames per second, 1 .. {MAX_GIF_FPS} (default 4)")
    r.add_argument("--max-frames", type=int, default=1000,
                   help="draw at most this many frames (default 1000, about 0.3 MB each while the GIF is written)")
    r.add_argument("--out", required=True, help="the GIF to write, e.g. episode.gif")
    t = sub.add_parser("train", help="train MaskablePPO on the batched env (needs the [rl] extra); write "
                                      "model.zip, learning_curve.png, train.json, results.json")
    t.set_defaults(command_parser=t)
    _config_args(t)
    t.add_argument("--steps", type=int, default=150_000, help="environment steps (decisions) to train (150000)")
    t.add_argument("--seed", type=int, default=0, help="the training seed (default 0); training episodes never use "
                                                       "the held-out seeds")
    t.add_argument("--episodes", type=int, default=100,
                   help="held-out seeds 0 .. E-1 of the final table against fcfs and mtp (default 100)")
    t.add_argument("--evaluations", type=int, default=10, help="points of the learning curve (default 10)")
    t.add_argument("--discount", type=float, default=0.95, help="per-tick discount of returns and training (0.95)")
    t.add_argument("--workers", type=int, default=None, help="processes for the fcfs and mtp episodes (default: cores)")
    t.add_argument("--out", default="train", help="output folder (default ./train)")
    t.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    w = sub.add_parser("sweep", help="run a grid of scenarios x policies x seeds into DIR/results.sqlite; "
                                      "rerun to resume")
    w.set_defaults(command_parser=w)
    w.add_argument("grid", help="the grid file (TOML: [scenario] fields, [run] policies, seeds, discount)")
    w.add_argument("--out", required=True, help="output folder: results.sqlite is created or resumed there")
    w.add_argument("--workers", type=int, default=None,
                   help="episodes in parallel (default: this machine's usable cores)")
    _backend_args(w)
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    o = sub.add_parser("report", help="print a sweep's tables and write DIR/report.png")
    o.set_defaults(command_parser=o)
    o.add_argument("folder", help="a sweep's output folder (holding results.sqlite)")
    p = sub.add_parser("policies", help="list the policies and their parameters (defaults for the given config)")
    p.set_defaults(command_parser=p)
    _config_args(p)
    return parser


def _backend_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=BACKENDS, default="processes",
                   help="processes on this machine (default) or ray (the [ray] extra); the results are the same")
    p.add_argument("--ray-address", default=None,
                   help="with --backend ray: join this Ray cluster (HOST:6379) instead of starting a local Ray")


def _backend(args: argparse.Namespace):
    """The backend of ``--backend``, ``--workers`` and ``--ray-address``, checked (Ray importable,
    authentication on) before any work."""
    from .backends import make_backend

    if args.ray_address is not None and args.backend != "ray":
        raise UsageError("--ray-address needs --backend ray")
    workers = args.workers if args.backend == "ray" else _capped(args.workers)
    try:
        return make_backend(args.backend, workers, args.ray_address)
    except ValueError as err:
        raise UsageError(str(err)) from None


def _config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tables", type=int, default=None, help="number of tables (default 3, or the scenario's)")
    p.add_argument("--config", default=None, help="a TOML scenario of RestaurantConfig fields")


# -- checks: every one before any work --------------------------------------------------------
def _validated_evaluate(args: argparse.Namespace) -> EvaluateRun:
    _at_least("--episodes", args.episodes, 1)
    _at_least("--seed", args.seed, 0)
    _workers(args)
    _discount(args)
    if args.time_budget is not None and not 0 < args.time_budget < math.inf:
        raise UsageError(f"--time-budget {args.time_budget} must be a number of seconds > 0")
    config = _config(args)
    defaults = {"discount": args.discount, "horizon": args.horizon, "time_budget": args.time_budget}
    specs = _specs(parse_specs, args.policies)
    params = {spec.label: _built(spec, config, defaults) for spec in specs}
    _horizon(args.horizon)
    backend = _backend(args)
    return EvaluateRun(config, list(params), params, args.episodes, args.seed, args.discount, backend.workers,
                       Path(args.out), args.trace, args.quiet, backend)


def _validated_train(args: argparse.Namespace):
    for flag, value, minimum in (("--steps", args.steps, 1), ("--seed", args.seed, 0), ("--episodes", args.episodes, 2),
                                 ("--evaluations", args.evaluations, 1)):
        _at_least(flag, value, minimum)
    _workers(args)
    _discount(args)
    _out(args)
    config = _config(args)
    try:
        from . import train
    except ImportError as err:
        raise ImportError(f"train needs the [rl] extra (sb3-contrib and torch): pip install \".[rl]\" ({err})") from None
    return train, train.TrainRun(config, args.steps, args.seed, Path(args.out), args.discount, args.evaluations,
                                 episodes=args.episodes, workers=_capped(args.workers), quiet=args.quiet)


def _validated_render(args: argparse.Namespace) -> RenderRun:
    _at_least("--seed", args.seed, 0)
    _at_least("--fps", args.fps, 1)
    _at_least("--max-frames", args.max_frames, 2)
    if args.fps > MAX_GIF_FPS:
        raise UsageError(f"--fps {args.fps} must be at most {MAX_GIF_FPS} (GIF delays are hundredths of a second)")
    out = Path(args.out)
    if out.suffix.lower() != ".gif":
        raise UsageError(f"--out {out} must end in .gif (render writes a GIF)")
    try:
        if out.is_dir():
            raise UsageError(f"--out {out} is a folder; give the GIF's file name")
    except OSError as err:  # a name too long, a loop of links
        raise UsageError(f"--out {out}: {err.strerror or err}") from None
    config = _config(args)
    spec = _specs(parse_spec, args.policy)
    params = _built(spec, config, {"discount": 0.95, "horizon": args.horizon, "time_budget": args.time_budget})
    _horizon(args.horizon)
    try:
        check_render_mode("rgb_array", config)
    except ValueError as err:
        raise UsageError(str(err)) from None
    return RenderRun(config, spec.name, params, args.seed, args.fps, out, args.max_frames)


def _at_least(flag: str, value: int, minimum: int) -> None:
    if value < minimum:
        raise UsageError(f"{flag} {value} must be >= {minimum}")


def _workers(args: argparse.Namespace) -> None:
    """``--workers``: the usable cores when not given, at least 1."""
    if args.workers is None:
        args.workers = _usable_cores()
    _at_least("--workers", args.workers, 1)


def _discount(args: argparse.Namespace) -> None:
    if not 0 < args.discount <= 1:
        raise UsageError(f"--discount {args.discount} must be in (0, 1]")


def _out(args: argparse.Namespace) -> None:
    if not args.out.strip():
        raise UsageError("--out is empty: give the output folder")


def _horizon(horizon: int | None) -> None:
    """``--horizon`` is refused when < 1 even if no named policy takes it (the planners' own
    checks, run first by :func:`_built`, give the fuller message when one does)."""
    if horizon is not None:
        _at_least("--horizon", horizon, 1)


def _config(args: argparse.Namespace) -> RestaurantConfig:
    try:
        return load_config(args.config, args.tables)
    except ScenarioError as err:
        raise UsageError(str(err)) from None


def _specs(parse: Callable[[str], Any], text: str) -> Any:
    """``parse(text)``, a malformed spec (empty, repeated, a key without '=') as a usage error."""
    try:
        return parse(text)
    except ValueError as err:
        raise UsageError(str(err)) from None


def _built(spec: PolicySpec, config: RestaurantConfig, defaults: dict[str, Any]) -> dict[str, Any]:
    """The parameters ``spec`` is built with: the command line's ``defaults`` that its policy takes,
    overridden by the spec's own keys, after building it once with them: a name, a parameter or
    a value the library refuses stops the run before its first episode."""
    accepted = policies.available(config).get(spec.name, {"parameters": {}})["parameters"]
    params = {key: value for key, value in defaults.items() if key in accepted and value is not None}
    params.update(spec.params)
    try:
        policies.make(spec.name, config, **params)
    except (ValueError, TypeError) as err:
        known = spec.name in policies.REGISTRY or spec.label != spec.name
        raise UsageError(f"policy {spec.label!r}: {err}" if known else str(err)) from None
    return params


def _usable_cores() -> int:
    """The cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def _capped(workers: int) -> int:
    cores = _usable_cores()
    if workers <= cores:
        return workers
    print(f"restaurant-marl: --workers {workers} capped at {cores}, the usable cores", file=sys.stderr)
    return cores


# -- the commands ----------------------------------------------------------------------------
def _progress(total: int, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return lambda it: tqdm(it, total=total, desc="episodes", unit="ep", file=sys.stderr)


def cmd_evaluate(args: argparse.Namespace) -> int:
    run = _validated_evaluate(args)
    folder = prepare_output_dir(run.out, EVALUATE_OUTPUTS)
    with OutputLock(folder):
        results = ev.evaluate(run.config, run.names, run.episodes, run.seed, run.discount, run.params, run.workers,
                              run.trace, progress=_progress(len(run.names) * run.episodes, run.quiet),
                              backend=run.backend)
        content = report.make_report(run.config, run.episodes, run.seed, run.discount, run.params, results, run.names)
        written = write_all(folder, _writers(content, results, run.trace))
        remove_stale(folder, EVALUATE_OUTPUTS, written)
    if not run.quiet:
        print(report.format_table(content["policies"], content["paired_differences"], run.discount))
        print(f"wrote {', '.join(str(folder / name) for name in written)}")
    return 0


def _writers(content: dict[str, Any], results: list[ev.EpisodeResult],
             trace: bool) -> dict[str, Callable[[Path], None]]:
    """Each output file of an evaluation and how to write it, in the order they are reported."""
    writers = {"results.json": lambda path: path.write_text(report.results_json(content), encoding="utf-8"),
               "episodes.csv": lambda path: report.write_csv(path, [r.row() for r in results]),
               "comparison.png": lambda path: report.plot(path, content["policies"])}
    if trace:
        writers["trace.csv"] = lambda path: report.write_csv(
            path, [dict(policy=r.policy, seed=r.seed, **row) for r in results for row in r.trace])
    return writers


def cmd_train(args: argparse.Namespace) -> int:
    train, run = _validated_train(args)
    folder = prepare_output_dir(run.out, train.TRAIN_OUTPUTS)
    with OutputLock(folder):
        try:
            outcome = train.train(run)
        except KeyboardInterrupt:
            kept = folder / "checkpoint.zip"
            if kept.exists():
                print(f"the last checkpoint is {kept}", file=sys.stderr)
            raise
    if not run.quiet:
        final = outcome["report"]
        seconds = outcome["train"]["training_seconds"]
        steps = outcome["train"]["steps_trained"]
        print(f"trained {steps} steps (--steps {run.steps}, in whole rollouts) in {seconds:.0f} s; held-out seeds "
              f"0..{run.episodes - 1}:")
        print(report.format_table(final["policies"], final["paired_differences"], run.discount))
        print(f"wrote {', '.join(str(folder / name) for name in train.TRAIN_OUTPUTS)}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .grid import GridError, load_grid
    from .sweep import run_sweep

    _workers(args)
    try:
        grid = load_grid(args.grid)
    except GridError as err:
        raise UsageError(str(err)) from None
    _out(args)
    backend = _backend(args)
    folder = prepare_output_dir(Path(args.out), ("results.sqlite", "report.png"))
    with OutputLock(folder):
        try:
            counts = run_sweep(grid, folder, backend, progress=not args.quiet and sys.stderr.isatty())
        except ValueError as err:  # not a sweep's database, or one of another discount: before any episode
            raise UsageError(str(err)) from None
    print(f"{counts['tasks']} episodes in the grid: {counts['skipped']} already done, {counts['ok']} run now, "
          f"{counts['failed']} failed; `restaurant-marl report {folder}` tabulates them")
    return 1 if counts["failed"] else 0


def cmd_report(args: argparse.Namespace) -> int:
    from .store import StoreError
    from .sweep import format_report, load_report, plot_report

    folder = Path(args.folder)
    try:
        content = load_report(folder)
    except StoreError as err:
        raise UsageError(str(err)) from None
    print(format_report(content))
    if content["episodes"]:
        written = write_all(folder, {"report.png": lambda path: plot_report(path, content)})
        print(f"wrote {', '.join(str(folder / name) for name in written)}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    import gymnasium

    import restaurant_marl

    run = _validated_render(args)
    prepare_output_dir(run.out.parent, (run.out.name,))
    policy = policies.make(run.policy, run.config, **run.params)
    env = gymnasium.make(restaurant_marl.ENV_ID, config=run.config, render_mode="rgb_array")
    played = {"frames": 0, "tick": 0, "done": False}

    def frames():
        """The episode's frames as they are drawn, at most ``max_frames``: never all in memory."""
        obs, info = env.reset(seed=run.seed)
        policy.reset(seed=run.seed)
        while True:
            played["frames"] += 1
            yield env.render()
            if played["done"] or played["frames"] >= run.max_frames:
                return
            obs, _, term, trunc, info = env.step(policy.act(obs, info))
            played["tick"], played["done"] = info["tick"], term or trunc

    restaurant_marl.save_gif(frames(), str(run.out), fps=run.fps)  # atomic: an earlier GIF survives a failure
    cut = "" if played["done"] else f" (the first {played['frames'] - 1} decisions: --max-frames {run.max_frames})"
    print(f"wrote {run.out}: {played['frames']} frames, {played['tick']} ticks{cut}")
    return 0


def cmd_policies(args: argparse.Namespace) -> int:
    config = _config(args)
    source = f"scenario {args.config}" if args.config else "the default config"
    print(f"defaults for {config.n_tables} tables ({source}); a planner's default horizon depends on the "
          f"config (--tables, --config)")
    for name, entry in policies.available(config).items():
        params = ", ".join(f"{k}={v!r}" for k, v in entry["parameters"].items())
        print(f"{name:<14} {entry['description']}\n{'':<14} parameters: {params or '-'}")
    return 0


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM (a scheduler's stop, `kill`) ends a command like Ctrl-C, so it stops its workers,
    keeps its checkpoint and closes its database; the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    commands = {"evaluate": cmd_evaluate, "render": cmd_render, "train": cmd_train, "sweep": cmd_sweep,
                "report": cmd_report, "policies": cmd_policies}
    try:
        with _terminate_as_interrupt():
            return commands[args.command](args)
    except (UsageError, OutputError) as err:  # OutputError: --out unusable or in use, found before the work
        args.command_parser.print_usage(sys.stderr)
        print(f"restaurant-marl: error: {err}", file=sys.stderr)
        return 2
    except ev.EpisodeError as err:  # a policy raised in an episode: its traceback, not ours
        print(f"restaurant-marl: error: {err}", file=sys.stderr)
        return 1
    except ImportError as err:  # an optional extra is missing: say which
        print(f"restaurant-marl: error: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # the disk filled, a file vanished: earlier outputs are intact
        print(f"restaurant-marl: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
