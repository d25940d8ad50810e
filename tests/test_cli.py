"""End-to-end tests of the `restaurant-marl` command on tiny settings, errors included."""

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd=None):
    exe = shutil.which("restaurant-marl")
    cmd = [exe] if exe else [sys.executable, "-m", "policies.cli"]
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, cwd=cwd or ROOT,
                          timeout=300)


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_policies_lists_every_policy_and_its_parameters():
    out = run("policies")
    assert out.returncode == 0
    for name in ("random", "fcfs", "greedy", "exhaustive", "mtp", "mtp-adaptive"):
        assert name in out.stdout
    assert "horizon=8" in out.stdout


def test_evaluate_writes_results_csv_plot_and_trace(tmp_path):
    out = run("evaluate", "--tables", 2, "--episodes", 2, "--policies", "fcfs,mtp", "--horizon", 2,
              "--seed", 5, "--out", tmp_path, "--trace")
    assert out.returncode == 0, out.stderr
    assert "paired mtp - fcfs" in out.stdout
    report = json.loads((tmp_path / "results.json").read_text())
    assert report["config"]["n_tables"] == 2 and report["versions"]["numpy"]
    for name in ("fcfs", "mtp"):
        s = report["policies"][name]
        assert s["episodes"] == 2
        for key in ("discounted_return", "return"):
            assert set(s[key]) >= {"mean", "std", "ci95"} and len(s[key]["ci95"]) == 2
        assert set(s["decision_seconds"]) == {"mean", "p50", "p95", "max"}
        assert "total_waiting_penalty" in s and "mean_leave_satisfaction" in s
    episodes = rows(tmp_path / "episodes.csv")
    assert [(r["policy"], r["seed"]) for r in episodes] == [("fcfs", "5"), ("fcfs", "6"), ("mtp", "5"), ("mtp", "6")]
    assert {"policy", "seed", "discounted_return", "return", "ticks", "decisions",
            "mean_decision_seconds"} <= set(episodes[0])
    assert (tmp_path / "comparison.png").stat().st_size > 1000
    trace = rows(tmp_path / "trace.csv")
    assert trace and {"tick", "action", "reward", "table_0_belief"} <= set(trace[0])


def test_workers_two_give_the_same_rows_as_one(tmp_path):
    args = ["evaluate", "--tables", 2, "--episodes", 3, "--policies", "random,fcfs,mtp", "--horizon", 2, "--quiet"]
    one = run(*args, "--workers", 1, "--out", tmp_path / "one")
    two = run(*args, "--workers", 2, "--out", tmp_path / "two")
    assert one.returncode == two.returncode == 0, one.stderr + two.stderr
    timing = {"mean_decision_seconds"}  # a measurement of this machine, not a result
    strip = lambda rs: [{k: v for k, v in r.items() if k not in timing} for r in rs]  # noqa: E731
    assert strip(rows(tmp_path / "one" / "episodes.csv")) == strip(rows(tmp_path / "two" / "episodes.csv"))


def test_scenario_file_fields_are_used(tmp_path):
    scenario = tmp_path / "small.toml"
    scenario.write_text('n_tables = 2\nenable_ask = true\ntable_positions = [[1, 1], [4, 4]]\nmax_ticks = 40\n')
    out = run("evaluate", "--config", scenario, "--episodes", 1, "--policies", "fcfs", "--out", tmp_path / "o",
              "--quiet")
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "o" / "results.json").read_text())
    assert report["config"]["enable_ask"] is True and report["config"]["table_positions"] == [[1, 1], [4, 4]]


@pytest.mark.parametrize("content,message", [
    ("n_tabels = 2\n", "unknown RestaurantConfig field.*n_tabels.*valid fields: n_tables"),
    ("n_tables = 0\n", "RestaurantConfig.n_tables=0 is invalid"),
    ("n_tables = \n", "not valid TOML"),
])
def test_bad_scenarios_exit_2_with_a_clear_message(tmp_path, content, message):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(content)
    out = run("evaluate", "--config", scenario, "--episodes", 1, "--out", tmp_path / "o")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "usage:" in out.stderr
    import re
    assert re.search(message, out.stderr), out.stderr


@pytest.mark.parametrize("args,message", [
    (["evaluate", "--policies", "fcfs,oracle"], "unknown policy 'oracle'"),
    (["evaluate", "--episodes", "0"], "must be >= 1"),
    (["evaluate", "--discount", "1.5"], "must be in"),
    (["evaluate", "--config", "/nonexistent.toml"], "cannot read scenario"),
    (["evaluate", "--episodes", "many"], "invalid int value"),
    (["fly"], "invalid choice"),
    (["render", "--out", "x.gif"], "required"),
    ([], "required"),
])
def test_bad_command_lines_exit_2_without_a_traceback(tmp_path, args, message):
    out = run(*args, "--out", tmp_path / "o") if args and args[0] == "evaluate" else run(*args)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert message in out.stderr and "Traceback" not in out.stderr


def test_render_writes_a_gif(tmp_path):
    out = run("render", "--policy", "fcfs", "--tables", 2, "--seed", 1, "--out", tmp_path / "ep.gif")
    assert out.returncode == 0, out.stderr
    from PIL import Image
    with Image.open(tmp_path / "ep.gif") as gif:
        assert gif.n_frames > 5 and min(gif.size) >= 400


def test_a_missing_optional_extra_is_named_not_a_traceback(tmp_path, monkeypatch, capsys):
    import policies.cli as cli
    monkeypatch.setitem(sys.modules, "PIL", None)  # as if Pillow were not installed
    code = cli.main(["render", "--policy", "fcfs", "--tables", "1", "--out", str(tmp_path / "x.gif")])
    err = capsys.readouterr().err
    assert code == 1 and "pip install" in err and "Traceback" not in err
