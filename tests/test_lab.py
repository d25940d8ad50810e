"""Unit tests of policies.lab: atomic outputs, the folder lock, stale files, streamed evaluation."""

import itertools
import json
import math
import os
from concurrent.futures import Executor, Future
from pathlib import Path

import numpy as np
import pytest

import policies
from policies.lab import evaluate as ev
from policies.lab import outputs
from policies.lab.outputs import (OutputError, OutputLock, atomic_path, atomic_write_text, prepare_output_dir,
                                  remove_stale, write_all)
from policies.lab.report import results_json
from restaurant_marl import RestaurantConfig

ROOT = Path(__file__).resolve().parents[1]
TINY = RestaurantConfig(n_tables=2, max_ticks=20)


def names(folder):
    return sorted(p.name for p in folder.iterdir())


# -- atomic writes ---------------------------------------------------------------------------
def test_atomic_path_renames_the_finished_file_into_place(tmp_path):
    target = tmp_path / "results.json"
    target.write_text("old")
    with atomic_path(target) as temp:
        assert temp.parent == tmp_path and temp != target and temp.suffix == ".json"
        temp.write_text("new")
        assert target.read_text() == "old"  # untouched until the block succeeds
    assert target.read_text() == "new" and names(tmp_path) == ["results.json"]


def test_atomic_path_removes_the_temporary_file_and_keeps_the_old_one_on_failure(tmp_path):
    target = tmp_path / "results.json"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as temp:
            temp.write_text("half")
            raise KeyboardInterrupt
    assert target.read_text() == "old" and names(tmp_path) == ["results.json"]


def test_atomic_write_text_replaces_the_content(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "one")
    atomic_write_text(tmp_path / "a.txt", "two \u00e9")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "two \u00e9" and names(tmp_path) == ["a.txt"]


def test_write_all_renames_nothing_when_one_writer_fails(tmp_path):
    (tmp_path / "a.txt").write_text("old a")

    def broken(path):
        path.write_text("half")
        raise RuntimeError("disk full")
    with pytest.raises(RuntimeError):
        write_all(tmp_path, {"a.txt": lambda p: p.write_text("new a"), "b.txt": broken})
    assert names(tmp_path) == ["a.txt"] and (tmp_path / "a.txt").read_text() == "old a"
    assert write_all(tmp_path, {"a.txt": lambda p: p.write_text("new a")}) == ["a.txt"]
    assert (tmp_path / "a.txt").read_text() == "new a"


def test_save_gif_keeps_the_earlier_gif_when_writing_fails(tmp_path, monkeypatch):
    from PIL import Image

    import restaurant_marl
    gif = tmp_path / "ep.gif"
    frames = [np.zeros((8, 8, 3), np.uint8), np.full((8, 8, 3), 255, np.uint8)]
    restaurant_marl.save_gif(frames, str(gif))
    before = gif.read_bytes()

    def half_save(self, fp, *args, **kwargs):
        (open(fp, "wb") if isinstance(fp, (str, os.PathLike)) else fp).write(b"GIF89a-half")
        raise OSError("disk full")
    monkeypatch.setattr(Image.Image, "save", half_save)
    with pytest.raises(OSError, match="disk full"):
        restaurant_marl.save_gif(frames, str(gif))
    assert gif.read_bytes() == before and names(tmp_path) == ["ep.gif"]


# -- the output folder -----------------------------------------------------------------------
def test_prepare_output_dir_creates_nested_folders_and_refuses_a_file(tmp_path):
    assert prepare_output_dir(tmp_path / "a" / "b").is_dir()
    assert names(tmp_path / "a" / "b") == []  # the write probe is gone
    (tmp_path / "f").write_text("mine")
    with pytest.raises(OutputError, match="is an existing file"):
        prepare_output_dir(tmp_path / "f")


def test_remove_stale_removes_only_known_names_this_run_did_not_write(tmp_path):
    for name in ("results.json", "trace.csv", "notes.txt"):
        (tmp_path / name).write_text("x")
    (tmp_path / "comparison.png").mkdir()  # not a file: left alone
    removed = remove_stale(tmp_path, ["results.json", "trace.csv", "comparison.png"], ["results.json"])
    assert removed == ["trace.csv"] and names(tmp_path) == ["comparison.png", "notes.txt", "results.json"]


@pytest.mark.parametrize("flock", [True, False], ids=["flock", "exclusive-create"])
def test_output_lock_refuses_a_second_holder_until_released(tmp_path, monkeypatch, flock):
    if not flock:
        monkeypatch.setattr(outputs, "fcntl", None)  # the fallback of platforms without fcntl
    elif outputs.fcntl is None:
        pytest.skip("no fcntl on this platform")
    with OutputLock(tmp_path):
        with pytest.raises(OutputError, match=f"another restaurant-marl run is writing to {tmp_path}"):
            OutputLock(tmp_path).acquire()
    with OutputLock(tmp_path):  # released: free again
        pass
    assert (tmp_path / outputs.LOCK_NAME).exists() == flock  # the fallback removes its lock file


# -- results.json ----------------------------------------------------------------------------
def test_results_json_writes_non_finite_numbers_as_null():
    text = results_json({"ci95": [math.nan, math.inf], "mean": -math.inf, "n": 1, "cell": (1, 2)})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in JSON")) == {
        "ci95": [None, None], "mean": None, "n": 1, "cell": [1, 2]}


# -- streamed evaluation ---------------------------------------------------------------------
class InlineExecutor(Executor):
    """Runs each submitted task at once; records how many were submitted."""

    def __init__(self):
        self.submitted = 0

    def submit(self, fn, *args, **kwargs):
        self.submitted += 1
        future = Future()
        future.set_result(fn(*args, **kwargs))
        return future


def counted(tasks, pulled):
    for task in tasks:
        pulled.append(task)
        yield task


def test_iter_results_pulls_at_most_the_window_before_the_first_result():
    pulled = []
    tasks = counted(ev.episode_tasks(TINY, ["fcfs"], episodes=10 ** 9), pulled)
    stream = ev.iter_results(tasks, workers=3, executor=InlineExecutor())
    first = next(stream)
    assert len(pulled) == 6 and first.seed == 0  # window = 2 * workers
    assert [next(stream).seed for _ in range(3)] == [1, 2, 3] and len(pulled) == 9
    stream.close()


def test_results_come_in_task_order_and_equal_across_workers():
    tasks = lambda: ev.episode_tasks(TINY, ["greedy", "fcfs"], episodes=3, seed=4)  # noqa: E731
    inline = ev.run_tasks(tasks(), workers=2, executor=InlineExecutor())
    pooled = ev.run_tasks(tasks(), workers=2)
    assert [(r.policy, r.seed) for r in inline] == [("greedy", 4), ("greedy", 5), ("greedy", 6),
                                                    ("fcfs", 4), ("fcfs", 5), ("fcfs", 6)]
    assert [r.row() | {"mean_decision_seconds": 0} for r in pooled] == \
        [r.row() | {"mean_decision_seconds": 0} for r in inline]


def test_episode_tasks_are_generated_lazily():
    tasks = ev.episode_tasks(TINY, ["fcfs", "mtp"], episodes=10 ** 12, seed=5, params={"mtp": {"horizon": 2}})
    assert [(t.policy, t.seed) for t in itertools.islice(tasks, 3)] == [("fcfs", 5), ("fcfs", 6), ("fcfs", 7)]


def test_an_episode_keeps_its_decision_times_as_a_compact_array():
    result = ev.run_episode(ev.Task(TINY, "fcfs", (), seed=0, discount=0.95))
    assert isinstance(result.decision_seconds, np.ndarray) and result.decision_seconds.dtype == np.float32
    assert result.decision_seconds.shape == (result.decisions,) and not hasattr(result, "__dict__")


# -- policies.available ----------------------------------------------------------------------
@pytest.mark.parametrize("config", [RestaurantConfig(), RestaurantConfig(n_tables=12),
                                    RestaurantConfig(n_tables=25), RestaurantConfig(enable_ask=True)],
                         ids=["N=3", "N=12", "N=25", "ask"])
def test_available_reports_the_horizon_make_would_use(config):
    for name, entry in policies.available(config).items():
        if "horizon" in entry["parameters"]:
            assert entry["parameters"]["horizon"] == policies.make(name, config).horizon, name
    assert policies.available()["mtp"]["parameters"]["horizon"] == policies.make("mtp").horizon
