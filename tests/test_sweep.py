"""`restaurant-marl sweep` and `report` (issue 173): grids, backends, the database, resuming."""

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import policies
from policies.baselines import FCFSPolicy
from policies.lab import cli
from policies.lab.backends import ProcessBackend, SerialBackend
from policies.lab.grid import GridError, parse_grid
from policies.lab.store import DB_NAME
from policies.lab.sweep import run_sweep

SMALL = {"scenario": {"n_tables": [1, 2], "max_ticks": 30},
         "run": {"policies": ["fcfs", "mtp:horizon=3"], "seeds": [4, 3], "discount": 0.9}}
RESULT_COLUMNS = 'scenario, policy, seed, status, discounted_return, "return", ticks, decisions, terminated'


def rows(folder: Path) -> list[tuple]:
    with sqlite3.connect(folder / DB_NAME) as db:
        return sorted(db.execute(f"SELECT {RESULT_COLUMNS} FROM episodes"))


def sweep_command(grid: Path, out: Path) -> list[str]:
    """The sweep command line run as its own process (for tests that signal it)."""
    return [sys.executable, "-m", "policies.lab.cli", "sweep", str(grid), "--out", str(out), "--workers", "2", "--quiet"]


def wait_for_rows(driver: subprocess.Popen, out: Path, at_least: int, timeout: float = 120) -> None:
    """Until the running sweep has stored ``at_least`` rows (or ended, or the timeout passed)."""
    deadline = time.time() + timeout
    while time.time() < deadline and driver.poll() is None:
        if (out / DB_NAME).exists() and len(rows(out)) >= at_least:
            return
        time.sleep(0.2)


def write_grid(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


class FailsOnSeed5(FCFSPolicy):
    """fcfs, except that episode seed 5 raises: a policy bug in the middle of a sweep."""

    def reset(self, seed=None):
        if seed == 5:
            raise RuntimeError("a policy bug on seed 5")
        super().reset(seed)


class KillsItsWorkerOnce(FCFSPolicy):
    """fcfs, except that the first episode of seed 4 kills its worker process (SIGKILL)."""

    marker = ""

    def reset(self, seed=None):
        if seed == 4 and self.marker and not os.path.exists(self.marker):
            Path(self.marker).touch()
            os.kill(os.getpid(), signal.SIGKILL)
        super().reset(seed)


# -- the grid ---------------------------------------------------------------------------------
def test_a_grid_is_the_product_of_its_lists():
    grid = parse_grid({"scenario": {"n_tables": [2, 3], "enable_ask": [False, True], "grid": [9, 9],
                                    "penalty_bases": {"sweep": [[2.0], [1.5]]}},
                       "run": {"policies": ["fcfs"], "seeds": 3}})
    assert len(grid.scenarios) == 8 and grid.n_tasks == 24 and grid.seeds == range(3)
    assert grid.scenarios[0].grid == (9, 9)  # a list-valued field is fixed unless {sweep = [...]}
    assert [c.n_tables for c in grid.scenarios[:4]] == [2, 2, 2, 2]
    assert grid.points[-1] == {"n_tables": 3, "enable_ask": True, "penalty_bases": [1.5]}
    assert grid.discount == 0.95 and grid.params["fcfs"] == {}


@pytest.mark.parametrize("document, named", [
    ({"scenario": {"n_tabels": [2]}, "run": {"policies": ["fcfs"], "seeds": 2}}, "n_tabels"),
    ({"scenario": {"n_tables": [2, 0]}, "run": {"policies": ["fcfs"], "seeds": 2}}, "n_tables"),
    ({"scenario": {}, "run": {"policies": ["fcfs", "nope"], "seeds": 2}}, "nope"),
    ({"scenario": {}, "run": {"policies": ["mtp:horizon=0"], "seeds": 2}}, "horizon"),
    ({"scenario": {}, "run": {"policies": ["fcfs"], "seeds": 0}}, "seeds"),
    ({"scenario": {}, "run": {"policies": ["fcfs"], "seeds": [1, 2, 3]}}, "seeds"),
    ({"scenario": {}, "run": {"policies": ["fcfs"], "seeds": 2, "discount": 2}}, "discount"),
    ({"scenario": {}, "run": {"policies": ["fcfs"], "seeds": 2, "episodes": 2}}, "episodes"),
    ({"scenario": {"n_tables": []}, "run": {"policies": ["fcfs"], "seeds": 2}}, "n_tables"),
    ({"scenario": {}, "run": {"policies": [], "seeds": 2}}, "policies"),
    ({"scenario": {}}, "[run]"),
    ({"scenario": {}, "run": {"policies": ["fcfs"], "seeds": 2}, "extra": {}}, "extra"),
    ({"scenario": {"enable_ask": True}, "run": {"policies": ["optimal"], "seeds": 2}}, "optimal"),
    ({"scenario": {}, "run": {"policies": ["fcfs,random"], "seeds": 2}}, "one spec per item"),
    ({"scenario": {}, "run": {"policies": ["fcfs"], "seeds": [2**63 - 1, 2]}}, "seeds"),
    ({"scenario": {f: list(range(1, 11)) for f in ("n_tables", "sat_max", "penalty_time_cap", "max_ticks", "time_max")},
      "run": {"policies": ["fcfs"], "seeds": 10}}, "at most 10000 scenarios"),
])
def test_a_bad_grid_is_refused_with_the_field_named(document, named):
    with pytest.raises(GridError, match=named.replace("[", r"\[").replace("]", r"\]")):
        parse_grid(document)


def test_the_command_refuses_a_bad_grid_before_any_work(tmp_path, capsys):
    path = write_grid(tmp_path / "g.toml", """
        [scenario]
        n_tables = [2, -1]
        [run]
        policies = ["fcfs"]
        seeds = 2
    """)
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "n_tables" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# -- backends: the same rows ------------------------------------------------------------------
def test_the_same_rows_on_one_and_two_processes(tmp_path):
    grid = parse_grid(SMALL)
    one = run_sweep(grid, tmp_path / "a", SerialBackend())
    two = run_sweep(grid, tmp_path / "b", ProcessBackend(2))
    assert one == two == {"tasks": 12, "skipped": 0, "ok": 12, "failed": 0}
    assert rows(tmp_path / "a") == rows(tmp_path / "b") and len(rows(tmp_path / "a")) == 12


@pytest.mark.ray
def test_the_same_rows_on_a_local_ray(tmp_path):
    pytest.importorskip("ray")
    from policies.lab.backends import RayBackend

    grid = parse_grid(SMALL)
    run_sweep(grid, tmp_path / "a", SerialBackend())
    assert run_sweep(grid, tmp_path / "r", RayBackend(2))["ok"] == 12
    assert rows(tmp_path / "a") == rows(tmp_path / "r")


def test_ray_with_authentication_turned_off_is_refused(monkeypatch):
    from policies.lab.backends import RayBackend

    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")
    with pytest.raises(ValueError, match="RAY_AUTH_MODE"):
        RayBackend(2)


# -- resuming ---------------------------------------------------------------------------------
def test_a_rerun_skips_what_is_done_and_a_changed_grid_adds_only_new_tasks(tmp_path):
    grid = parse_grid(SMALL)
    assert run_sweep(grid, tmp_path, SerialBackend())["ok"] == 12
    assert run_sweep(grid, tmp_path, SerialBackend()) == {"tasks": 12, "skipped": 12, "ok": 0, "failed": 0}
    wider = parse_grid({**SMALL, "run": {**SMALL["run"], "seeds": [4, 5]}})
    assert run_sweep(wider, tmp_path, SerialBackend()) == {"tasks": 20, "skipped": 12, "ok": 8, "failed": 0}
    assert len(rows(tmp_path)) == 20


def test_another_discount_is_refused_for_the_same_database(tmp_path):
    run_sweep(parse_grid(SMALL), tmp_path, SerialBackend())
    with pytest.raises(ValueError, match="discount"):
        run_sweep(parse_grid({**SMALL, "run": {**SMALL["run"], "discount": 0.5}}), tmp_path, SerialBackend())


@pytest.mark.slow
def test_a_driver_killed_midway_and_rerun_ends_with_one_row_per_task(tmp_path):
    path = write_grid(tmp_path / "g.toml", """
        [scenario]
        n_tables = [2, 3]
        [run]
        policies = ["fcfs", "mtp:horizon=5"]
        seeds = 12
    """)
    out = tmp_path / "out"
    command = sweep_command(path, out)
    driver = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    wait_for_rows(driver, out, 10)
    assert driver.poll() is None, "the sweep ended before it could be killed: make the grid bigger"
    os.kill(driver.pid, signal.SIGKILL)  # the driver alone, mid-sweep: its workers notice and exit
    driver.wait()
    time.sleep(2)  # the workers' guard polls every 0.5 s; an orphan would hold the folder's lock
    partial = len(rows(out))
    assert 10 <= partial < 48
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"{partial} already done" in done.stdout
    final = rows(out)
    assert len(final) == 48 and len({r[:3] for r in final}) == 48 and all(r[3] == "ok" for r in final)
    fresh = tmp_path / "fresh"
    subprocess.run(sweep_command(path, fresh), check=True, capture_output=True, timeout=600)
    assert rows(fresh) == final  # nothing lost, nothing run twice: the same rows as an uninterrupted sweep


# -- failures ---------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", [SerialBackend(), ProcessBackend(2)], ids=["serial", "processes"])
def test_an_episode_that_raises_is_recorded_and_the_rest_finish(backend, registry, tmp_path):
    policies.register("fails-on-5", FailsOnSeed5)
    grid = parse_grid({"scenario": {"n_tables": 2, "max_ticks": 20}, "run": {"policies": ["fails-on-5"], "seeds": 8}})
    assert run_sweep(grid, tmp_path, backend) == {"tasks": 8, "skipped": 0, "ok": 7, "failed": 1}
    with sqlite3.connect(tmp_path / DB_NAME) as db:
        seed, status, error, ret = db.execute(
            "SELECT seed, status, error, discounted_return FROM episodes WHERE status = 'failed'").fetchone()
    assert (seed, status, ret) == (5, "failed", None)
    assert "RuntimeError: a policy bug on seed 5" in error and "Traceback" in error
    assert run_sweep(grid, tmp_path, backend)["failed"] == 1  # a rerun retries it, keeping one row
    assert len(rows(tmp_path)) == 8


def test_a_killed_worker_is_replaced_and_its_episode_run_again(registry, tmp_path):
    KillsItsWorkerOnce.marker = str(tmp_path / "killed")
    policies.register("kills-once", KillsItsWorkerOnce)
    grid = parse_grid({"scenario": {"n_tables": 2, "max_ticks": 20}, "run": {"policies": ["kills-once"], "seeds": 8}})
    assert run_sweep(grid, tmp_path / "out", ProcessBackend(2)) == {"tasks": 8, "skipped": 0, "ok": 8, "failed": 0}
    assert (tmp_path / "killed").exists()  # the worker really died
    assert len(rows(tmp_path / "out")) == 8


def test_evaluate_reports_a_failing_policy_without_our_traceback(registry, tmp_path, capsys):
    policies.register("fails-on-5", FailsOnSeed5)
    code = cli.main(["evaluate", "--policies", "fails-on-5", "--episodes", "6", "--workers", "1", "--quiet",
                     "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 1 and "seed 5" in err and "a policy bug on seed 5" in err


# -- the report -------------------------------------------------------------------------------
def test_report_prints_each_scenario_and_writes_the_plot(tmp_path, capsys):
    path = write_grid(tmp_path / "g.toml", """
        [scenario]
        n_tables = [1, 2]
        max_ticks = 30
        [run]
        policies = ["fcfs", "mtp:horizon=3"]
        seeds = [4, 3]
        discount = 0.9
    """)
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    assert "12 run now" in capsys.readouterr().out
    assert cli.main(["report", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "== n_tables=1 ==" in text and "== n_tables=2 ==" in text
    assert text.count("paired fcfs - mtp:horizon=3") == 2  # every policy against the best
    assert (tmp_path / "out" / "report.png").stat().st_size > 1000


def test_report_of_a_folder_without_a_database_is_a_usage_error(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path)]) == 2
    assert DB_NAME in capsys.readouterr().err


def test_ray_flags_are_checked_before_any_work(tmp_path, capsys, monkeypatch):
    grid = write_grid(tmp_path / "g.toml", """
        [run]
        policies = ["fcfs"]
        seeds = 2
    """)
    assert cli.main(["sweep", str(grid), "--out", str(tmp_path / "a"), "--ray-address", "x:1"]) == 2
    assert "--ray-address needs --backend ray" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # the [ray] extra not installed
    assert cli.main(["sweep", str(grid), "--out", str(tmp_path / "b"), "--backend", "ray"]) == 1
    assert 'pip install ".[ray]"' in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.ray
def test_evaluate_on_ray_gives_the_rows_of_processes(tmp_path):
    """evaluate is the one-scenario case of the same machinery: --backend ray there too."""
    pytest.importorskip("ray")
    import csv

    def rows_of(folder):
        with open(folder / "episodes.csv") as f:
            return [{k: v for k, v in row.items() if k != "mean_decision_seconds"} for row in csv.DictReader(f)]

    argv = ["evaluate", "--tables", "2", "--policies", "fcfs,mtp:horizon=3", "--episodes", "3", "--quiet"]
    assert cli.main([*argv, "--workers", "2", "--out", str(tmp_path / "p")]) == 0
    assert cli.main([*argv, "--workers", "2", "--backend", "ray", "--out", str(tmp_path / "r")]) == 0
    assert rows_of(tmp_path / "p") == rows_of(tmp_path / "r")


def test_the_report_follows_the_grids_order_and_names_every_scenario_apart(tmp_path, capsys):
    """Scenarios in the grid's order (not the database's text order); a fixed field changed between
    two grids joins the headings, so no two scenarios share one."""
    first = {"scenario": {"n_tables": [2, 3, 12], "max_ticks": 12}, "run": {"policies": ["fcfs"], "seeds": 2}}
    run_sweep(parse_grid(first), tmp_path, SerialBackend())
    second = {"scenario": {"n_tables": [2], "max_ticks": 12, "enable_ask": True}, "run": {"policies": ["fcfs"], "seeds": 2}}
    run_sweep(parse_grid(second), tmp_path, SerialBackend())
    assert cli.main(["report", str(tmp_path)]) == 0
    headings = [line for line in capsys.readouterr().out.splitlines() if line.startswith("==")]
    assert headings == ["== n_tables=2, enable_ask=false ==", "== n_tables=3, enable_ask=false ==",
                        "== n_tables=12, enable_ask=false ==", "== n_tables=2, enable_ask=true =="]


@pytest.mark.parametrize("content", [b"not a database at all", b""])
def test_a_results_file_that_is_no_sweep_database_is_refused(content, tmp_path, capsys):
    grid = write_grid(tmp_path / "g.toml", """
        [run]
        policies = ["fcfs"]
        seeds = 2
    """)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / DB_NAME).write_bytes(content)
    if content:
        assert cli.main(["sweep", str(grid), "--out", str(tmp_path / "out")]) == 2
        assert "not a sweep's results database" in capsys.readouterr().err
    assert cli.main(["report", str(tmp_path / "out")]) == 2
    assert "not a sweep's results database" in capsys.readouterr().err
    assert (tmp_path / "out" / DB_NAME).read_bytes() == content  # report only reads


def test_an_empty_out_and_an_unreachable_ray_address_are_refused_before_any_work(tmp_path, capsys, monkeypatch):
    grid = write_grid(tmp_path / "g.toml", """
        [run]
        policies = ["fcfs"]
        seeds = 2
    """)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["sweep", str(grid), "--out", ""]) == 2
    assert "--out is empty" in capsys.readouterr().err
    assert not (tmp_path / DB_NAME).exists()
    pytest.importorskip("ray")
    assert cli.main(["sweep", str(grid), "--out", "x", "--backend", "ray", "--ray-address", "127.0.0.1:1"]) == 2
    assert "nothing answers" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_sigterm_stops_a_sweep_like_ctrl_c_and_the_rerun_finishes(tmp_path):
    path = write_grid(tmp_path / "g.toml", """
        [scenario]
        n_tables = [3, 6]
        [run]
        policies = ["mtp:horizon=4"]
        seeds = 8
    """)
    out = tmp_path / "out"
    command = sweep_command(path, out)
    driver = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for_rows(driver, out, 1)
    driver.send_signal(signal.SIGTERM)
    assert driver.wait(timeout=60) == 130 and "interrupted" in driver.stderr.read()
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)  # no orphan holds the lock
    assert done.returncode == 0, done.stderr
    assert len(rows(out)) == 16
