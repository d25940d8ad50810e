"""The `pomcp` planner (pomdp_py's POMCP on the simulator): legality, seeds, depth and discounting in
ticks, the particles, parameters, and the command line. Needs the extra: pip install ".[pomdp]"."""

import json
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pomdp_py = pytest.importorskip("pomdp_py")

import policies  # noqa: E402
from policies import pomcp  # noqa: E402
from restaurant_marl import (NOOP, BeliefModel, BeliefState, Coordinator, Kind, RestaurantConfig,  # noqa: E402
                             TableBelief, encode_action)
from restaurant_marl.rewards import discounted  # noqa: E402
from restaurant_marl.spaces import robot_observation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FOOD_READY = (0, 0, 2, 3, 1, 0, 1, 5)  # want-food, cook 2 (M9: SERVE brings the food), waiting


def episode_actions(config, planner, seed, planner_seed=0):
    """One seeded episode through ``Policy.act`` on the robot's observation; every action checked legal."""
    coord = Coordinator(config, seed=seed)
    planner.reset(seed=planner_seed)
    actions = []
    while not coord.done:
        action = planner.act(robot_observation(coord), {})
        assert coord.action_mask()[action], (action, coord.action_mask())
        actions.append(action)
        coord.step(action)
    return actions


def served_belief(config, sat):
    """One table, the robot at it, the food ready (SERVE legal), satisfaction distributed as ``sat``."""
    return BeliefState(config.table_positions[0], (TableBelief(FOOD_READY, tuple(sat)),))


@pytest.mark.parametrize("enable_ask, rollout", [(False, "fcfs"), (True, "random")])
def test_M5_pomcp_acts_legally_over_a_whole_episode(enable_ask, rollout):
    cfg = RestaurantConfig(enable_ask=enable_ask)
    planner = policies.make("pomcp", cfg, num_sims=30, rollout=rollout)
    actions = episode_actions(cfg, planner, seed=4, planner_seed=1)
    assert len(actions) > 10 and len(set(actions)) > 3


def test_E2_the_same_seed_gives_the_same_actions_whatever_python_random_does():
    cfg = RestaurantConfig(enable_ask=True)
    random.seed(1)
    first = episode_actions(cfg, policies.make("pomcp", cfg, num_sims=30, rollout="random"), 3, planner_seed=7)
    random.seed(2)
    planner = policies.make("pomcp", cfg, num_sims=30, rollout="random")
    assert episode_actions(cfg, planner, 3, planner_seed=7) == first
    assert episode_actions(cfg, planner, 3, planner_seed=7) == first  # reset(seed) starts the generator again


def test_E2_another_seed_draws_other_simulations():
    cfg = RestaurantConfig(n_tables=1)
    belief = served_belief(cfg, (0.7, 0.3, 0.0, 0.0, 0.0, 0.0))
    plans = [policies.make("pomcp", cfg, num_sims=100, seed=s).plan(belief) for s in (0, 0, 1)]
    assert plans[0].q_values == plans[1].q_values
    assert plans[0].q_values != plans[2].q_values  # the actions may agree, the estimates differ


@pytest.mark.parametrize("field, value", [
    ("num_sims", 0), ("num_sims", -5), ("num_sims", 2.5), ("num_sims", True), ("num_sims", "100"),
    ("num_sims", None),  # without a time_budget nothing would stop the search
    ("exploration_const", -1.0), ("exploration_const", float("nan")), ("exploration_const", "big"),
    ("rollout", "greedy"), ("rollout", None), ("discount", 0.0), ("discount", 1.5),
    ("max_depth", 0), ("max_depth", 101), ("max_depth", 3.0), ("time_budget", 0), ("time_budget", "1s"),
    ("seed", -1)])
def test_V1_bad_pomcp_parameters_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"pomcp\.{field}="):
        policies.make("pomcp", RestaurantConfig(), **{field: value})


def test_V1_plan_checks_its_belief_and_horizon():
    planner = policies.make("pomcp", RestaurantConfig(), num_sims=5)
    with pytest.raises(ValueError, match="belief"):
        planner.plan("not a belief")
    with pytest.raises(ValueError, match=r"pomcp\.horizon=0"):
        planner.plan(BeliefModel(planner.config).initial_belief(), horizon=0)


def test_B1_states_drawn_from_a_belief_reproduce_its_sat_distribution():
    """20,000 seeded draws: each frequency within 0.015 of its probability (over 4 standard errors,
    sqrt(p (1 - p) / n) <= 0.0036), impossible sats never drawn, tables independent (B2)."""
    cfg = RestaurantConfig(n_tables=3)
    sats = [(0.1, 0.2, 0.3, 0.4, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.5, 0.5), (0.0,) * 5 + (1.0,)]
    obs = [(0, 0, 0, 1, 1, 0, 0, 4), (1, 0, 0, 4, 1, 2, 0, 0), (0, 0, 0, 1, 1, 0, 0, 0)]
    belief = BeliefState((2, 3), tuple(TableBelief(o, s) for o, s in zip(obs, sats)))
    n = 20_000
    states = pomcp.sample_states(cfg, belief, n, np.random.default_rng(0))
    drawn = np.array([s.sats for s in states])
    for i, p in enumerate(sats):
        freq = np.bincount(drawn[:, i], minlength=len(p)) / n
        assert np.all(np.abs(freq - p) <= 0.015), (i, freq, p)
        assert np.all(freq[np.array(p) == 0.0] == 0.0)
    joint = np.mean((drawn[:, 0] == 3) & (drawn[:, 1] == 5))
    assert abs(joint - 0.4 * 0.5) <= 0.015
    assert all(s.robot == (2, 3) and s.beliefs == belief.tables and s.tick == 0 and s.readings == (-1,) * 3
               and not s.terminated for s in states)


@pytest.mark.parametrize("enable_ask", [False, True])
def test_M7_pomcp_picks_the_serve_exhaustive_finds_optimal(enable_ask):
    """One table, food ready, satisfaction 0: serving now is worth 33 more than anything else (h = 3)."""
    cfg = RestaurantConfig(n_tables=1, enable_ask=enable_ask)
    belief = served_belief(cfg, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    best = policies.make("exhaustive", cfg, horizon=3).plan(belief)
    assert best.action == encode_action(cfg, Kind.SERVE, 0)
    for seed in range(3):
        plan = policies.make("pomcp", cfg, num_sims=300, max_depth=3, seed=seed).plan(belief)
        assert plan.action == best.action
        assert plan.value <= best.value  # a mean of returns under exploration, below the optimum here
    assert policies.make("pomcp", cfg, num_sims=300, seed=0).plan(belief).action == best.action  # depth 20


def test_M7_max_depth_counts_ticks_and_admits_only_actions_that_fit():
    """From the door the GOTOs take 1, 2 and 3 ticks (M6); the root tries every action that fits."""
    cfg = RestaurantConfig()
    belief = BeliefModel(cfg).initial_belief()
    gotos = [encode_action(cfg, Kind.GOTO, i) for i in range(3)]
    for depth in (1, 2, 3):
        plan = policies.make("pomcp", cfg, num_sims=20, max_depth=depth, seed=0).plan(belief)
        assert set(plan.q_values) == {NOOP, *gotos[:depth]} and plan.depth == depth


def test_M7_a_decision_is_discounted_tick_by_tick_from_its_first_tick():
    """GOTO(2) takes all 3 ticks of a depth-3 plan and its rewards are certain: its estimate is its
    exact value, ``discounted(tick_rewards)``, as exhaustive values it (pomdp_py rounds to float32)."""
    cfg = RestaurantConfig()
    model = BeliefModel(cfg)
    belief = model.initial_belief()
    goto = encode_action(cfg, Kind.GOTO, 2)
    step = model.step(belief, goto)
    exact = policies.make("exhaustive", cfg, horizon=3).plan(belief).q_values[goto]
    assert step.ticks == 3 and exact == pytest.approx(discounted(step.tick_rewards, 0.95))
    estimate = policies.make("pomcp", cfg, num_sims=50, max_depth=3, seed=0).plan(belief).q_values[goto]
    assert estimate == pytest.approx(exact, rel=1e-6)


def test_M7_pomdp_py_discounts_what_follows_a_decision_by_gamma_to_its_ticks():
    """The installed pomdp_py reads a generative model's n_steps (pomcp's semi-MDP rests on it): one
    3-step action earning 1, discount 0.5, depth 7 counts decisions at depths 0, 3 and 6."""
    class S(pomdp_py.State):
        def __init__(self, t):
            self.t = t

        def __hash__(self):
            return self.t

        def __eq__(self, other):
            return isinstance(other, S) and other.t == self.t

    class A(pomdp_py.Action):
        def __hash__(self):
            return 0

        def __eq__(self, other):
            return isinstance(other, A)

    class Seen(pomdp_py.Observation):
        def __init__(self, t):
            self.t = t

        def __hash__(self):
            return self.t

        def __eq__(self, other):
            return isinstance(other, Seen) and other.t == self.t

    act = A()

    class Model(pomdp_py.BlackboxModel):
        def sample(self, state, action):
            return S(state.t + 3), Seen(state.t + 3), 1.0, 3

    class Only(pomdp_py.RolloutPolicy):
        def get_all_actions(self, state=None, history=None):
            return [act]

        def rollout(self, state, history=None):
            return act

    only = Only()
    agent = pomdp_py.Agent(pomdp_py.Particles([S(0)]), only, blackbox_model=Model())
    pomdp_py.POMCP(max_depth=7, num_sims=20, discount_factor=0.5, rollout_policy=only).plan(agent)
    assert agent.tree[act].value == pytest.approx(1 + 0.5**3 + 0.5**6, rel=1e-6)


def test_plan_reports_a_sample_estimate_of_legal_actions_not_a_bound():
    cfg = RestaurantConfig(enable_ask=True)
    coord = Coordinator(cfg, seed=0)
    coord.step(encode_action(cfg, Kind.GOTO, 0))
    belief = coord.belief_state()
    plan = policies.make("pomcp", cfg, num_sims=40, seed=0).plan(belief)
    legal = set(BeliefModel(cfg).legal_actions(belief))
    assert plan.action in plan.q_values and set(plan.q_values) <= legal and len(plan.q_values) > 1
    assert plan.value == plan.q_values[plan.action] == max(plan.q_values.values())
    assert (plan.lower, plan.upper, plan.nodes, plan.depth, plan.timed_out) == (-np.inf, np.inf, 40, 20, False)


def test_time_budget_stops_a_plan_alone_or_on_top_of_num_sims():
    cfg = RestaurantConfig()
    belief = BeliefModel(cfg).initial_belief()
    alone = policies.make("pomcp", cfg, num_sims=None, time_budget=0.05, seed=0).plan(belief)
    both = policies.make("pomcp", cfg, num_sims=10**6, time_budget=0.05, seed=0).plan(belief)
    sims_first = policies.make("pomcp", cfg, num_sims=20, time_budget=30.0, seed=0).plan(belief)
    assert alone.timed_out and alone.nodes >= 1 and alone.seconds < 1.0
    assert both.timed_out and 1 <= both.nodes < 10**6 and both.seconds < 1.0
    assert not sims_first.timed_out and sims_first.nodes == 20


def test_default_exploration_is_the_scale_of_the_returns():
    cfg = RestaurantConfig()
    assert pomcp.default_exploration(cfg, 0.95, 20) == pytest.approx(30 * (1 - 0.95**20) / 0.05)  # about 385
    assert pomcp.default_exploration(cfg, 1.0, 20) == 600.0
    assert policies.available(cfg)["pomcp"]["parameters"] == {
        "num_sims": 1000, "exploration_const": None, "rollout": "fcfs", "discount": 0.95, "max_depth": 20,
        "time_budget": None, "seed": None}


def test_without_pomdp_py_pomcp_says_what_to_install_and_the_cli_exits_1(tmp_path, monkeypatch, capsys):
    import policies.lab.cli as cli
    monkeypatch.setitem(sys.modules, "pomdp_py", None)  # as if the extra were not installed
    pomcp._pomdp.cache_clear()
    try:
        with pytest.raises(ImportError, match=r'pip install "\.\[pomdp\]"'):
            policies.make("pomcp")
        code = cli.main(["evaluate", "--policies", "fcfs,pomcp", "--episodes", "1", "--out", str(tmp_path)])
    finally:
        pomcp._pomdp.cache_clear()
    err = capsys.readouterr().err
    assert code == 1 and 'pip install ".[pomdp]"' in err and "Traceback" not in err


def test_the_command_line_evaluates_pomcp_end_to_end(tmp_path):
    exe = shutil.which("restaurant-marl")
    cmd = [exe] if exe else [sys.executable, "-m", "policies.lab.cli"]
    out = subprocess.run(cmd + ["evaluate", "--policies", "fcfs,pomcp:num_sims=50", "--episodes", "2", "--tables",
                                "2", "--out", str(tmp_path), "--quiet"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "results.json").read_text())
    assert report["policies"]["pomcp:num_sims=50"]["episodes"] == 2
