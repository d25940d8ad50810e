"""End-to-end tests of the `restaurant-marl` command on tiny settings, errors included."""

import csv
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd=None):
    exe = shutil.which("restaurant-marl")
    cmd = [exe] if exe else [sys.executable, "-m", "policies.lab.cli"]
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


def test_policies_reports_the_default_horizon_of_the_given_config(tmp_path):
    twelve = run("policies", "--tables", 12)
    assert twelve.returncode == 0, twelve.stderr
    mtp_line = twelve.stdout.split("\nmtp ")[1].splitlines()[1]
    assert "horizon=6" in mtp_line and "depends on the config" in twelve.stdout
    scenario = tmp_path / "ask.toml"
    scenario.write_text("enable_ask = true\n")
    ask = run("policies", "--config", scenario)
    assert ask.returncode == 0 and "horizon=5" in ask.stdout.split("\nmtp ")[1].splitlines()[1]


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


@pytest.mark.parametrize("content,expected", [
    ('n_tables = 2\nenable_ask = true\ntable_positions = [[1, 1], [4, 4]]\nmax_ticks = 40\n',
     {"n_tables": 2, "enable_ask": True, "table_positions": [[1, 1], [4, 4]], "max_ticks": 40}),
    ("[restaurant]\nn_tables = 2\nmax_ticks = 30\n", {"n_tables": 2, "max_ticks": 30}),
], ids=["top-level", "restaurant-table"])
def test_scenario_file_fields_are_used(tmp_path, content, expected):
    scenario = tmp_path / "small.toml"
    scenario.write_text(content)
    out = run("evaluate", "--config", scenario, "--episodes", 1, "--policies", "fcfs", "--out", tmp_path / "o",
              "--quiet")
    assert out.returncode == 0, out.stderr
    config = json.loads((tmp_path / "o" / "results.json").read_text())["config"]
    assert {key: config[key] for key in expected} == expected


@pytest.mark.parametrize("content,message", [
    ("n_tabels = 2\n", "unknown RestaurantConfig field.*n_tabels.*valid fields: n_tables"),
    ("n_tables = 0\n", "RestaurantConfig.n_tables=0 is invalid"),
    ("n_tables = \n", "not valid TOML"),
    (b"n_tables = 2\n\xff\xfe", "not UTF-8"),
    ("penalty_bases = [1e300, 1.7, 1.4]\n", "RestaurantConfig.penalty_bases=.* is invalid"),
    ("n_tables = 2\n[restaurant]\nmax_ticks = 30\n", r"keys \['n_tables'\] sit beside the \[restaurant\] table"),
    ("restaurant = 3\n", "'restaurant' must be a table"),
])
def test_bad_scenarios_exit_2_with_a_clear_message(tmp_path, content, message):
    scenario = tmp_path / "bad.toml"
    scenario.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = run("evaluate", "--config", scenario, "--episodes", 1, "--out", tmp_path / "o")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "usage:" in out.stderr and str(scenario) in out.stderr
    assert re.search(message, out.stderr), out.stderr
    assert not (tmp_path / "o").exists()  # refused before any work


@pytest.mark.parametrize("args,message", [
    (["evaluate", "--policies", "fcfs,oracle"], "unknown policy 'oracle'"),
    (["evaluate", "--episodes", "0"], "must be >= 1"),
    (["evaluate", "--discount", "1.5"], "must be in"),
    (["evaluate", "--config", "/nonexistent.toml"], "cannot read scenario"),
    (["evaluate", "--episodes", "many"], "invalid int value"),
    (["evaluate", "--seed", "-1"], "--seed -1 must be >= 0"),
    (["evaluate", "--workers", "0"], "--workers 0 must be >= 1"),
    (["evaluate", "--policies", "mtp", "--horizon", "0"], "policy 'mtp': .*horizon=0 is invalid"),
    (["evaluate", "--policies", "fcfs", "--horizon", "0"], "--horizon 0 must be >= 1"),
    (["evaluate", "--policies", "fcfs", "--time-budget", "-1"], "--time-budget -1.0 must be a number of seconds > 0"),
    (["evaluate", "--policies", "whittle", "--time-budget", "nan"], "--time-budget nan must be"),
    (["evaluate", "--tables", "0"], "RestaurantConfig.n_tables=0 is invalid"),
    (["evaluate", "--policies", "fcfs,,fcfs"], "has an empty name"),
    (["evaluate", "--policies", "fcfs,"], "has an empty name"),
    (["evaluate", "--policies", "fcfs,greedy,fcfs"], "names fcfs more than once"),
    (["fly"], "invalid choice"),
    (["render", "--out", "x.gif"], "required"),
    ([], "required"),
])
def test_bad_command_lines_exit_2_without_a_traceback(tmp_path, args, message):
    out = run(*args, "--out", tmp_path / "o") if args and args[0] == "evaluate" else run(*args)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert re.search(message, out.stderr) and "Traceback" not in out.stderr, out.stderr
    assert not (tmp_path / "o").exists()  # refused before any work


@pytest.mark.parametrize("args,message", [
    (["--fps", "0"], "--fps 0 must be >= 1"),
    (["--fps", "-2"], "--fps -2 must be >= 1"),
    (["--seed", "-1"], "--seed -1 must be >= 0"),
    (["--policy", "mtp", "--horizon", "0"], "policy 'mtp': .*horizon=0 is invalid"),
    (["--policy", "oracle"], "unknown policy 'oracle'"),
])
def test_bad_render_arguments_exit_2_before_the_episode(tmp_path, args, message):
    out = run("render", "--policy", "fcfs", "--tables", 2, *args, "--out", tmp_path / "ep.gif")
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert re.search(message, out.stderr) and "usage:" in out.stderr and "Traceback" not in out.stderr, out.stderr
    assert not (tmp_path / "ep.gif").exists()


def test_render_refuses_an_output_that_is_not_a_gif(tmp_path):
    out = run("render", "--policy", "fcfs", "--tables", 2, "--out", tmp_path / "ep.txt")
    assert out.returncode == 2 and "must end in .gif" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "ep.txt").exists()


def test_a_bad_render_leaves_an_existing_gif_untouched(tmp_path):
    gif = tmp_path / "good.gif"
    assert run("render", "--policy", "fcfs", "--tables", 2, "--out", gif).returncode == 0
    before = gif.read_bytes()
    out = run("render", "--policy", "fcfs", "--tables", 2, "--seed", 3, "--fps", 0, "--out", gif)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert gif.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["good.gif"]


def test_evaluate_refuses_an_out_that_is_an_existing_file(tmp_path):
    target = tmp_path / "results"
    target.write_text("mine")
    out = run("evaluate", "--tables", 2, "--episodes", 2, "--policies", "fcfs", "--out", target)
    assert out.returncode == 2 and "usage:" in out.stderr and "Traceback" not in out.stderr
    assert f"{target} is an existing file" in out.stderr and target.read_text() == "mine"


def test_evaluate_refuses_an_out_it_cannot_create(tmp_path):
    parent = tmp_path / "read-only"
    parent.mkdir()
    parent.chmod(0o500)
    try:
        if os.access(parent, os.W_OK):
            pytest.skip("running as root: permissions are not enforced")
        out = run("evaluate", "--tables", 2, "--episodes", 2, "--policies", "fcfs", "--out", parent / "sub")
    finally:
        parent.chmod(0o700)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"cannot write to output folder {parent / 'sub'}" in out.stderr


def test_evaluate_refuses_an_out_inside_a_file(tmp_path):
    (tmp_path / "file").write_text("mine")
    out = run("evaluate", "--tables", 2, "--episodes", 2, "--policies", "fcfs", "--out", tmp_path / "file" / "sub")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"cannot write to output folder {tmp_path / 'file' / 'sub'}" in out.stderr


def test_workers_beyond_the_usable_cores_are_capped_with_a_note(tmp_path):
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if cores >= 1000:
        pytest.skip("a machine with 1000 cores")
    out = run("evaluate", "--tables", 2, "--episodes", 2, "--policies", "fcfs", "--workers", 1000, "--quiet",
              "--out", tmp_path / "o")
    assert out.returncode == 0, out.stderr
    assert out.stderr.strip() == f"restaurant-marl: --workers 1000 capped at {cores}, the usable cores"
    assert len(rows(tmp_path / "o" / "episodes.csv")) == 2


def test_render_writes_a_gif(tmp_path):
    out = run("render", "--policy", "fcfs", "--tables", 2, "--seed", 1, "--out", tmp_path / "ep.gif")
    assert out.returncode == 0, out.stderr
    from PIL import Image
    with Image.open(tmp_path / "ep.gif") as gif:
        assert gif.n_frames > 5 and min(gif.size) >= 400


def test_a_missing_optional_extra_is_named_not_a_traceback(tmp_path, monkeypatch, capsys):
    import policies.lab.cli as cli
    monkeypatch.setitem(sys.modules, "PIL", None)  # as if Pillow were not installed
    code = cli.main(["render", "--policy", "fcfs", "--tables", "1", "--out", str(tmp_path / "x.gif")])
    err = capsys.readouterr().err
    assert code == 1 and "pip install" in err and "Traceback" not in err


def _strict_json(text):
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")
    return json.loads(text, parse_constant=refuse)


def test_one_episode_writes_strict_json_with_null_ci_and_a_schema(tmp_path):
    out = run("evaluate", "--tables", 2, "--episodes", 1, "--policies", "fcfs,greedy", "--quiet",
              "--out", tmp_path)
    assert out.returncode == 0, out.stderr
    report = _strict_json((tmp_path / "results.json").read_text())
    assert report["policies"]["fcfs"]["discounted_return"]["ci95"] == [None, None]
    assert report["paired_differences"]["greedy - fcfs"]["ci95"] == [None, None]
    schema = report["schema"]
    assert schema["version"] == 1 and "null" in schema["policies"] and "null" in schema["paired_differences"]
    assert set(report) - {"schema"} <= set(schema)  # every field group is described


def test_a_run_without_trace_removes_the_earlier_trace_but_not_the_users_files(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "trace.csv.bak").write_text("mine too")
    args = ["evaluate", "--tables", 2, "--episodes", 2, "--policies", "fcfs", "--quiet", "--out", tmp_path]
    assert run(*args, "--trace").returncode == 0 and (tmp_path / "trace.csv").exists()
    out = run(*args)
    assert out.returncode == 0, out.stderr
    visible = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    assert visible == ["comparison.png", "episodes.csv", "notes.txt", "results.json", "trace.csv.bak"]
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_failed_evaluation_leaves_the_earlier_files_intact(tmp_path, monkeypatch, capsys):
    import policies.lab.cli as cli
    args = ["evaluate", "--tables", "2", "--episodes", "2", "--policies", "fcfs", "--quiet", "--out", str(tmp_path)]
    assert cli.main(args + ["--trace"]) == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def broken_plot(path, summary):
        path.write_bytes(b"half a png")
        raise RuntimeError("the plot failed")
    monkeypatch.setattr(cli.report, "plot", broken_plot)
    with pytest.raises(RuntimeError, match="the plot failed"):
        cli.main(args[:-2] + ["--seed", "7", "--out", str(tmp_path)])  # other seeds, no trace
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # no temp file left either


def test_a_second_run_into_a_folder_in_use_is_refused(tmp_path):
    from policies.lab.outputs import OutputLock
    with OutputLock(tmp_path):  # as if another run were writing there
        out = run("evaluate", "--tables", 2, "--episodes", 2, "--policies", "fcfs", "--out", tmp_path)
    assert out.returncode == 2 and "usage:" in out.stderr and "Traceback" not in out.stderr
    assert f"another restaurant-marl run is writing to {tmp_path}" in out.stderr
    assert not (tmp_path / "results.json").exists()


def _refused(out, message):
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert "Traceback" not in out.stderr and re.search(message, out.stderr), out.stderr


def test_render_stops_at_max_frames_and_refuses_floors_it_cannot_draw(tmp_path):
    out = run("render", "--policy", "fcfs", "--tables", 2, "--max-frames", 6, "--out", tmp_path / "ep.gif")
    assert out.returncode == 0 and "(the first 5 decisions: --max-frames 6)" in out.stdout, out.stderr
    from PIL import Image
    with Image.open(tmp_path / "ep.gif") as gif:
        assert gif.n_frames == 6
    scenario = tmp_path / "big.toml"
    scenario.write_text("grid = [300, 300]\n")
    _refused(run("render", "--policy", "fcfs", "--config", scenario, "--out", tmp_path / "big.gif"),
             r"grid=\(300, 300\).*at most 200")
    _refused(run("render", "--policy", "fcfs", "--max-frames", 1, "--out", tmp_path / "one.gif"), "--max-frames 1")


def test_scenarios_with_a_bom_read_and_too_deep_ones_are_refused(tmp_path):
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbfn_tables = 2\nmax_ticks = 20\n")
    assert run("evaluate", "--config", bom, "--episodes", 1, "--policies", "fcfs", "--quiet",
               "--out", tmp_path / "o").returncode == 0
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    _refused(run("evaluate", "--config", deep, "--out", tmp_path / "p"), "nests its tables too deeply")


def test_outputs_taken_by_folders_or_names_too_long_are_refused_before_any_episode(tmp_path):
    (tmp_path / "o" / "results.json").mkdir(parents=True)
    (tmp_path / "o" / "episodes.csv").write_text("earlier")
    _refused(run("evaluate", "--tables", 2, "--episodes", 1, "--policies", "fcfs", "--out", tmp_path / "o"),
             "results.json exists and is not a file")
    assert (tmp_path / "o" / "episodes.csv").read_text() == "earlier"
    _refused(run("render", "--policy", "fcfs", "--out", tmp_path / ("x" * 300 + ".gif")), "File name too long")


def test_time_budget_reaches_the_planners(tmp_path):
    args = ("evaluate", "--tables", 2, "--episodes", 1, "--policies", "fcfs,mtp", "--horizon", 30, "--quiet")
    _refused(run(*args, "--out", tmp_path / "a"), r"mtp\.horizon=30 .*without a time_budget")
    out = run(*args, "--time-budget", 0.01, "--out", tmp_path / "b")
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "b" / "results.json").read_text())
    assert report["policy_parameters"]["mtp"]["time_budget"] == 0.01 and "time_budget" not in \
        report["policy_parameters"]["fcfs"]
    _refused(run(*args, "--time-budget", 0, "--out", tmp_path / "c"), r"--time-budget 0.0 must be a number of seconds > 0")


# -- policy specs: name[:key=value...] ---------------------------------------------------------
def test_specs_of_one_policy_are_rows_with_their_own_parameters(tmp_path):
    specs = ["fcfs", "mtp:horizon=2", "mtp:horizon=3"]
    out = run("evaluate", "--tables", 2, "--episodes", 2, "--policies", ",".join(specs), "--out", tmp_path)
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "results.json").read_text())
    assert list(report["policies"]) == list(report["policy_parameters"]) == specs
    assert [report["policy_parameters"][s].get("horizon") for s in specs] == [None, 2, 3]
    assert list(report["paired_differences"]) == ["mtp:horizon=2 - fcfs", "mtp:horizon=3 - fcfs",
                                                  "mtp:horizon=3 - mtp:horizon=2"]
    assert [r["policy"] for r in rows(tmp_path / "episodes.csv")] == [s for s in specs for _ in range(2)]
    assert re.search(r"^mtp:horizon=3 +2 ", out.stdout, re.M) and "paired mtp:horizon=3 - mtp:horizon=2" in out.stdout


def test_a_specs_own_keys_override_the_command_line_defaults(tmp_path):
    out = run("evaluate", "--tables", 2, "--episodes", 1, "--horizon", 2, "--quiet", "--out", tmp_path,
              "--policies", "mtp, mtp:horizon=3:discount=0.9, mtp-adaptive:time_budget=0.5")
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "results.json").read_text())
    assert report["policy_parameters"] == {
        "mtp": {"discount": 0.95, "horizon": 2},
        "mtp:horizon=3:discount=0.9": {"discount": 0.9, "horizon": 3},
        "mtp-adaptive:time_budget=0.5": {"discount": 0.95, "horizon": 2, "time_budget": 0.5}}
    assert report["discount"] == 0.95  # returns are still discounted by --discount


@pytest.mark.parametrize("spec,message", [
    ("fcfs,mtp:horizon=2,mtp:horizon=2", "names mtp:horizon=2 more than once"),
    ("mtp:horizon=2:discount=0.9,mtp:discount=0.9: horizon=2",
     "names mtp:horizon=2:discount=0.9 and mtp:discount=0.9: horizon=2 more than once"),
    ("fcfs,,mtp:horizon=2", "has an empty name"),
    (":horizon=2", "policy spec ':horizon=2' has an empty name"),
    ("mtp:horizon", "policy spec 'mtp:horizon': 'horizon' is not key=value"),
    ("mtp:", "policy spec 'mtp:': '' is not key=value"),
    ("mtp:=3", "policy spec 'mtp:=3': '=3' is not key=value"),
    ("mtp:horizon=2:horizon=3", "policy spec 'mtp:horizon=2:horizon=3' gives horizon more than once"),
    ("mtp:horizon={}", r"policy spec 'mtp:horizon=\{\}': horizon=\{\} is not a number"),
    ("mtp:hrizon=3", r"policy 'mtp:hrizon=3': policy 'mtp' has no parameter\(s\) \['hrizon'\]"),
    ("fcfs:horizon=3", r"policy 'fcfs:horizon=3': policy 'fcfs' has no parameter\(s\) \['horizon'\]"),
    ("mtp:horizon=0", r"policy 'mtp:horizon=0': mtp\.horizon=0 is invalid"),
    ("mtp:horizon=abc", r"policy 'mtp:horizon=abc': mtp\.horizon='abc' is invalid"),
    ("mtp:horizon=2.0", r"policy 'mtp:horizon=2.0': mtp\.horizon=2\.0 is invalid"),
    ("oracle:depth=1", "policy 'oracle:depth=1': unknown policy 'oracle'"),
])
def test_bad_policy_specs_exit_2_before_any_episode(tmp_path, capsys, spec, message):
    import policies.lab.cli as cli
    assert cli.main(["evaluate", "--tables", "2", "--episodes", "1", "--policies", spec,
                     "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "usage:" in err and re.search(message, err), err
    assert not (tmp_path / "o").exists()


def test_render_takes_a_spec(tmp_path, capsys):
    import policies.lab.cli as cli
    gif = tmp_path / "ep.gif"
    args = ["render", "--tables", "2", "--max-frames", "4", "--out", str(gif), "--policy"]
    assert cli.main(args + ["mtp:horizon=0"]) == 2 and not gif.exists()
    assert "policy 'mtp:horizon=0': mtp.horizon=0 is invalid" in capsys.readouterr().err
    assert cli.main(args + ["mtp:horizon=2"]) == 0 and gif.exists()
