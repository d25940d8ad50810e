"""policies.register: a policy from outside the package, run by make, available, evaluate and the CLI."""

import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import policies
from policies import FCFSPolicy, GreedyPolicy, Policy
from policies.lab import cli
from policies.lab import evaluate as ev
from restaurant_marl import RestaurantConfig

TINY = RestaurantConfig(n_tables=2, max_ticks=20)


class LowestLegal(Policy):
    """The lowest legal action (NOOP), or the lowest but NOOP with skip_noop: a policy of a user's own."""

    name = "lowest-legal"

    def __init__(self, config: RestaurantConfig, skip_noop: bool = False, seed: int | None = None) -> None:
        self.skip_noop = skip_noop
        super().__init__(config, seed)

    def act_belief(self, belief) -> int:
        legal = np.flatnonzero(self.model.action_mask(belief))
        return int(legal[1] if self.skip_noop and len(legal) > 1 else legal[0])


class SeedFirst(Policy):
    def __init__(self, seed: int | None, config: RestaurantConfig) -> None:  # make could not call it
        super().__init__(config, seed)


def known(name: str) -> bool:
    """Whether this process's registry holds ``name`` (run in a worker)."""
    return name in policies.REGISTRY


def untimed(results):
    return [r.row() | {"mean_decision_seconds": 0} for r in results]


def test_make_and_available_see_a_registered_policy(registry):
    policies.register("lowest-legal", LowestLegal)
    assert type(policies.make("lowest-legal", TINY)) is LowestLegal
    assert policies.make("lowest-legal", TINY, skip_noop=True).skip_noop is True
    entry = policies.available(TINY)["lowest-legal"]
    assert entry["parameters"] == {"skip_noop": False, "seed": None} and entry["description"].startswith("The lowest")
    with pytest.raises(ValueError, match=r"policy 'lowest-legal' has no parameter\(s\) \['horizon'\]"):
        policies.make("lowest-legal", TINY, horizon=3)


def test_a_taken_name_is_refused_unless_replace_is_given(registry):
    with pytest.raises(ValueError, match=r"policies\.register\.name='fcfs' is invalid: allowed a name not yet "
                                         r"taken \(it is FCFSPolicy's\); pass replace=True"):
        policies.register("fcfs", LowestLegal)
    assert registry["fcfs"] is FCFSPolicy
    policies.register("lowest-legal", LowestLegal)
    policies.register("lowest-legal", LowestLegal)  # the same class again: nothing changes
    with pytest.raises(ValueError, match="not yet taken"):
        policies.register("lowest-legal", GreedyPolicy)
    with pytest.raises(ValueError, match=r"policies\.register\.replace=1 is invalid: allowed True or False"):
        policies.register("fcfs", LowestLegal, replace=1)
    policies.register("fcfs", LowestLegal, replace=True)
    assert type(policies.make("fcfs", TINY)) is LowestLegal and registry["lowest-legal"] is LowestLegal


@pytest.mark.parametrize("cls,allowed", [
    (int, "a subclass of policies.Policy"), (LowestLegal(TINY), "a subclass of policies.Policy"),
    (None, "a subclass of policies.Policy"), (SeedFirst, "takes config first"),
])
def test_register_refuses_a_class_make_could_not_build(registry, cls, allowed):
    with pytest.raises(ValueError, match=rf"policies\.register\.cls=.* is invalid: allowed .*{allowed}"):
        policies.register("mine", cls)
    assert "mine" not in registry


@pytest.mark.parametrize("name", ["", "a,b", "a:b", "a=b", "my policy", "tab\t", 3, None])
def test_register_refuses_a_name_a_cli_spec_could_not_hold(registry, name):
    with pytest.raises(ValueError, match=r"policies\.register\.name=.* is invalid: allowed a non-empty str"):
        policies.register(name, LowestLegal)
    assert name not in registry


def test_evaluate_runs_a_registered_policy_and_its_specs_in_worker_processes(registry):
    policies.register("lowest-legal", LowestLegal)
    names = ["fcfs", "lowest-legal", "lowest-legal:skip_noop=True"]
    pooled = ev.evaluate(TINY, names, episodes=2, workers=2)
    inline = ev.evaluate(TINY, names, episodes=2, workers=1)
    assert untimed(pooled) == untimed(inline)
    assert [r.policy for r in pooled] == [n for n in names for _ in range(2)]
    assert pooled[2].discounted_return != pooled[4].discounted_return  # the spec's parameter reached it


def test_spawn_workers_rebuild_what_the_user_registered(registry):
    policies.register("lowest-legal", LowestLegal)
    policies.register("greedy", LowestLegal, replace=True)
    names = ["lowest-legal:skip_noop=True", "greedy"]
    inline = ev.evaluate(TINY, names, episodes=2, workers=1)
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert pool.submit(known, "lowest-legal").result() is False  # a spawned worker never saw register
        spawned = ev.evaluate(TINY, names, episodes=2, workers=2, executor=pool)
    assert untimed(spawned) == untimed(inline)  # "greedy" ran the replacement there too


def test_the_command_evaluates_and_renders_a_registered_policy(registry, tmp_path, capsys):
    policies.register("lowest-legal", LowestLegal)
    spec = "lowest-legal:skip_noop=True"
    code = cli.main(["evaluate", "--tables", "2", "--episodes", "2", "--policies", f"fcfs,{spec}", "--workers", "2",
                     "--quiet", "--out", str(tmp_path)])
    assert code == 0, capsys.readouterr().err
    report = json.loads((tmp_path / "results.json").read_text())
    assert list(report["policies"]) == ["fcfs", spec] and report["policy_parameters"][spec] == {"skip_noop": True}
    gif = tmp_path / "ep.gif"
    assert cli.main(["render", "--policy", spec, "--tables", "2", "--max-frames", "3", "--out", str(gif)]) == 0
    assert gif.stat().st_size > 0
