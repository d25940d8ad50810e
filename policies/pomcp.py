"""POMCP (Silver & Veness 2010), pomdp_py 1.3.5's, on this library's simulator: the generic planner.

``pip install ".[pomdp]"`` first. Importing this module does not import pomdp_py; building a
:class:`PomcpPlanner` does, and says what to install (``ImportError``) when it is missing.

| POMCP needs | here |
|---|---|
| a state | a ``CoordinatorState`` (hidden sats included; hashable) in a ``pomdp_py.State``, ticks from the root |
| transition, observation, reward | one ``BlackboxModel``: the planner's ``Coordinator``, ``set_state`` then ``step`` |
| observation | the robot's cell, every table's observed variables, the ASK readings; never a sat (M12, M13) |
| reward | the decision's tick rewards discounted from its first tick (M7) |
| legal actions | M5's mask less the GOTOs that do not fit in the ticks left (M7; NOOP always fits) |
| rollout policy | ``"fcfs"`` (default; a GOTO that does not fit is NOOP) or ``"random"`` (uniform, over those) |
| particle belief | the exact belief (B1, B2): each simulation draws every table's sat, the rest as observed |

**Discounting and depth count ticks (M7).** In pomdp_py 1.3.5 a generative model returns
``(s', o, r, n_steps)``, and POUCT (POMCP's search) discounts what follows by
``discount ** n_steps`` and adds ``n_steps`` to the depth, in the tree and in rollouts. The model
returns the decision's ticks as ``n_steps`` and ``discounted(tick_rewards, discount)`` as ``r``:
a simulated return is exactly ``sum_t discount**t r_t`` over ticks and ``max_depth`` counts ticks,
the semi-MDP as it is, nothing folded into the rewards. With only the actions that fit, the
search estimates the ``V_h`` of ``exhaustive`` (``h = max_depth``): the root's values are
sample means of returns under UCB1's exploration, below ``V_h`` until the search has many
simulations per action. pomdp_py keeps values and the discount in 32-bit floats, so
``q_values`` carry about 7 significant digits.

**Particle deprivation: the particles are drawn from the exact belief at every decision, and
every plan grows a fresh tree.** pomdp_py's ``POMCP.update`` takes the next belief from the
particles that reached the observed child at depth 1 of the tree: a child after a 2- or 3-tick
GOTO sits at depth 2 or 3 and never gets one, and with ASK readings it holds a share of the
simulations. (On the default restaurant, at ``num_sims`` 200 and 1000, fewer than ``num_sims / 10``
particles reached the observed child after 26% of the real decisions, every one a multi-tick GOTO
that left none; with ASK, after 31-33%.) The robot's exact belief
is at hand (``Policy.act`` keeps it, B1), so a particle filter has nothing to add: drawing from
it is exact, never deprived, and makes ``plan(belief)`` a function of the belief and the
generator alone, as it is for the other planners. What this gives up is the reused subtree: the
last plan's simulations below the action taken and the observation seen.

**Randomness (E2).** Every draw of a search comes from the planner's generator (``seed``,
``reset(seed)``): the states drawn from the belief, the random rollouts, and the seed the
simulation coordinator is re-seeded with at each plan. pomdp_py's ``random`` is never used
(its particle sampling and its random rollout are replaced), and UCB1 breaks ties by the
order of the legal actions, so the same seed and beliefs give the same actions. A belief carries
no tick, so a search counts ticks from 0 and, like the exact planners, does not see the episode's
truncation (``max_ticks``) coming.

**Exploration constant.** UCB1's ``c`` must be of the order of the returns' spread (hundreds
here). The default, :func:`default_exploration`, is ``5 * (sat_max + 1) * (1 - discount**h) /
(1 - discount)`` for a depth of ``h`` ticks: the return of the largest tick reward (a SERVE at
sat' = 0, M11) every tick, 385 on the default restaurant at ``h = 20``; 25, 100 and 1000 did
worse there (``docs/planners.md``).
"""
from __future__ import annotations

import functools
import time
from importlib import metadata
from types import SimpleNamespace
from typing import Any, Callable, NamedTuple

import numpy as np

from restaurant_marl import NOOP, BeliefState, Coordinator, CoordinatorState, RestaurantConfig, TableBelief, action_name
from restaurant_marl.rewards import discounted, max_serve_reward
from restaurant_marl.table import EMPTY
from restaurant_marl.validate import check_choice, check_int, check_real, fail, is_real

from .base import MAX_HORIZON, Planner, PlanResult, best_action
from .baselines import FCFSPolicy

__all__ = ["PomcpPlanner", "sample_states", "default_exploration", "ROLLOUTS", "INSTALL_HINT"]

ROLLOUTS = ("fcfs", "random")
INSTALL_HINT = 'pip install ".[pomdp]"'
SUPPORTED = ((1, 3, 5), (1, 4))  # pomdp-py >= 1.3.5, < 1.4: the extra's range (n_steps semantics)
PARTICLE_BATCH = 1000  # states drawn from the belief at a time (fewer when num_sims is smaller)
BUDGET_CHUNK = 10  # simulations between deadline checks under a time budget
LEGAL_CACHE_LIMIT = 200_000  # entries of the legal-action and rollout caches before they are cleared


def default_exploration(config: RestaurantConfig, discount: float, depth: int) -> float:
    """UCB1's default constant: the discounted return of the largest tick reward (M11) every tick
    of ``depth`` ticks, ``5 (sat_max + 1) (1 - discount**depth) / (1 - discount)``."""
    ticks = depth if discount == 1.0 else (1.0 - discount ** depth) / (1.0 - discount)
    return max_serve_reward(config.sat_max) * ticks


def sample_states(config: RestaurantConfig, belief: BeliefState, count: int,
                  rng: np.random.Generator) -> list[CoordinatorState]:
    """``count`` true states drawn from the exact belief (B1, B2): each table's sat independently
    from its distribution, the observed variables and the robot's cell as the belief has them,
    tick 0 (the plan's root), no ASK reading."""
    columns = []
    for tb in belief.tables:
        probs = np.asarray(tb.sat, dtype=np.float64)
        support = np.flatnonzero(probs)
        if len(support) == 1:  # a point mass: no draw
            columns.append(np.full(count, support[0]))
        else:
            columns.append(rng.choice(len(probs), size=count, p=probs / probs.sum()))
    sats = np.stack(columns, axis=1).tolist()
    terminated = config.arrival_prob == 0.0 and all(tb.obs == EMPTY for tb in belief.tables)  # E1
    readings = (-1,) * config.n_tables
    return [CoordinatorState(config, belief.robot, tuple(row), belief.tables, 0, terminated, False, readings)
            for row in sats]


@functools.lru_cache(maxsize=1)
def _pomdp() -> SimpleNamespace:
    """pomdp_py and this module's subclasses of its types, built on first use."""
    try:
        import pomdp_py
    except ImportError as err:
        raise ImportError(f"the pomcp policy needs pomdp_py: {INSTALL_HINT} (pomdp-py>=1.3.5,<1.4)") from err
    try:
        version = metadata.version("pomdp-py")
    except metadata.PackageNotFoundError:  # a source checkout on the path: trust it
        version = "1.3.5"
    parts = tuple(int(p) for p in version.split(".")[:3] if p.isdigit())
    if not SUPPORTED[0] <= parts < SUPPORTED[1]:
        raise ImportError(f"the pomcp policy needs pomdp-py>=1.3.5,<1.4, found {version}: {INSTALL_HINT}")
    return SimpleNamespace(pomdp_py=pomdp_py, **_model_types(pomdp_py))


def _model_types(pomdp_py: Any) -> dict[str, type]:
    """The model's pomdp_py types: thin wrappers that hand every call to a :class:`_Simulation`."""

    class State(pomdp_py.State):
        """A ``CoordinatorState`` and what the robot observes of it (M12): equal, hashed as the state."""

        def __init__(self, coord: CoordinatorState, view: tuple) -> None:
            self.coord = coord
            self.view = view  # (robot cell, every table's observed variables)

        def __hash__(self) -> int:
            return hash(self.coord)

        def __eq__(self, other: object) -> bool:
            return isinstance(other, State) and other.coord == self.coord

        def __deepcopy__(self, memo: dict) -> State:  # immutable: pomdp_py deep-copies beliefs
            return self

    class Action(pomdp_py.Action):
        def __init__(self, index: int, name: str) -> None:
            self.index, self.name = index, name

        def __hash__(self) -> int:
            return self.index

        def __eq__(self, other: object) -> bool:
            return isinstance(other, Action) and other.index == self.index

        def __repr__(self) -> str:
            return self.name

    class Observation(pomdp_py.Observation):
        """The robot's observation (M12, M13): its cell, every table's observed variables, the readings."""

        def __init__(self, key: tuple) -> None:
            self.key, self._hash = key, hash(key)

        def __hash__(self) -> int:
            return self._hash

        def __eq__(self, other: object) -> bool:
            return isinstance(other, Observation) and other.key == self.key

    class Particles(pomdp_py.Particles):
        """States drawn from the exact belief, one per simulation: ``draw(count)`` gives fresh
        independent draws, a batch at a time, and each is handed out once (E2: no ``random``)."""

        def __init__(self, draw: Callable[[int], list], first: int) -> None:
            self._draw, self._batch, self._next = draw, draw(first), 0
            super().__init__(self._batch)

        def random(self) -> State:
            if self._next == len(self._batch):
                self._batch, self._next = self._draw(PARTICLE_BATCH), 0
            self._next += 1
            return self._batch[self._next - 1]

        def __deepcopy__(self, memo: dict) -> Particles:  # pomdp_py copies it into the root, only to read
            return self

    class Generative(pomdp_py.BlackboxModel):
        def __init__(self, simulation: _Simulation) -> None:
            self.simulation = simulation

        def sample(self, state: State, action: Action) -> tuple:
            return self.simulation.sample(state, action)

    class Actions(pomdp_py.RolloutPolicy):
        """The policy model (the legal actions that fit) and the rollout policy, in one."""

        def __init__(self, simulation: _Simulation) -> None:
            self.simulation = simulation

        def get_all_actions(self, state: State | None = None, history: tuple | None = None) -> list:
            if state is None:  # pomdp_py 1.3.5 always expands a node with the state that reached it
                raise ValueError("pomcp: the legal actions depend on the state (its cell, observed variables, tick)")
            return self.simulation.legal(state)

        def rollout(self, state: State, history: tuple | None = None) -> Action:
            return self.simulation.rollout(state)

    return {"State": State, "Action": Action, "Observation": Observation, "Particles": Particles,
            "Generative": Generative, "Actions": Actions}


class SimCounts(NamedTuple):
    """What one search did: simulations run, and whether the time budget stopped it."""

    simulations: int
    timed_out: bool


class _Simulation:
    """The generative model on the library's rules: one coordinator, stepped from any state (M6-M14)."""

    def __init__(self, planner: PomcpPlanner, types: SimpleNamespace) -> None:
        cfg = planner.config
        self.config, self.model, self.types, self.discount = cfg, planner.model, types, planner.discount
        self.rollout_kind, self.rng = planner.rollout, planner.rng
        self.coordinator = Coordinator(cfg, seed=0)  # re-seeded from the planner's generator each plan
        self.fcfs = FCFSPolicy(cfg)
        self.actions = [types.Action(a, action_name(cfg, a)) for a in range(cfg.n_actions)]
        self.horizon = 0
        self._legal: dict[tuple, list] = {}
        self._fcfs: dict[tuple, int] = {}

    def start(self, belief: BeliefState, horizon: int, simulations: int | None, rng: np.random.Generator) -> Any:
        """A new plan from ``belief``: the coordinator's generator re-seeded from ``rng``, and the
        particles that hand every simulation its own state drawn from the belief."""
        self.horizon, self.rng = horizon, rng
        self.coordinator.reset(seed=int(rng.integers(2**63 - 1)))
        if len(self._legal) + len(self._fcfs) > LEGAL_CACHE_LIMIT:
            self._legal.clear()
            self._fcfs.clear()
        view = (belief.robot, tuple(tb.obs for tb in belief.tables))
        State = self.types.State

        def draw(count: int) -> list:
            return [State(s, view) for s in sample_states(self.config, belief, count, rng)]

        return self.types.Particles(draw, min(simulations or PARTICLE_BATCH, PARTICLE_BATCH))

    def sample(self, state: Any, action: Any) -> tuple:
        """``(s', o, r, ticks)``: one decision (M7); ``r`` its tick rewards discounted from its first tick."""
        coord = state.coord
        if coord.tick >= self.horizon or coord.terminated or coord.truncated:
            # Nothing counts from here (past the depth, or the episode over: E1): end the simulation.
            return state, self.types.Observation((state.view, coord.readings)), 0.0, self.horizon + 1
        sim = self.coordinator
        sim.set_state(coord)
        step = sim.step(action.index)
        after = sim.get_state()
        view = (after.robot, tuple(b.obs for b in after.beliefs))
        return (self.types.State(after, view), self.types.Observation((view, after.readings)),
                discounted(step.tick_rewards, self.discount), step.ticks)

    def legal(self, state: Any) -> list:
        """The legal actions (M5) that fit in the ticks left (M7): they depend on the robot's cell, the
        observed variables and the tick, which every state of a search node shares."""
        key = (state.view, min(3, max(0, self.horizon - state.coord.tick)))  # a GOTO takes at most 3 ticks
        found = self._legal.get(key)
        if found is None:
            belief = _view_belief(self.config, state.view)
            found = [self.actions[a] for a in self.model.legal_actions(belief)
                     if a == NOOP or self.model.duration(belief, a) <= key[1]]
            self._legal[key] = found
        return found

    def rollout(self, state: Any) -> Any:
        legal = self.legal(state)
        if self.rollout_kind == "random":
            return legal[int(self.rng.integers(len(legal)))]
        action = self._fcfs.get(state.view)
        if action is None:
            action = self._fcfs[state.view] = self.fcfs.act_belief(_view_belief(self.config, state.view))
        chosen = self.actions[action]
        return chosen if chosen in legal else self.actions[NOOP]  # a GOTO that does not fit (M7)


def _view_belief(config: RestaurantConfig, view: tuple) -> BeliefState:
    """A belief with the view's cell and observed variables (legality and FCFS read nothing else)."""
    any_sat = (1.0,) + (0.0,) * config.sat_max
    return BeliefState(view[0], tuple(TableBelief(obs, any_sat) for obs in view[1]))


class PomcpPlanner(Planner):
    """POMCP (pomdp_py): Monte-Carlo tree search over sampled states, UCB1, ticks discounted (M7).

    ``num_sims`` simulations per decision (or None with a ``time_budget``: as many as fit), each
    from a state sampled from the exact belief, ``max_depth`` ticks deep (the horizon), rolled
    out with ``rollout`` ("fcfs" or "random"). ``exploration_const`` is UCB1's c (default:
    :func:`default_exploration`, the scale of the returns). ``time_budget`` (seconds) stops a
    plan early, on top of ``num_sims``. ``value`` is the root's sample estimate of the best
    action's value, not a bound (``lower=-inf``, ``upper=inf``); ``q_values`` hold the root's
    visited actions; ``nodes`` counts simulations. Needs ``pip install ".[pomdp]"``.
    """

    name = "pomcp"
    default_horizon = 20
    max_unbudgeted_horizon = MAX_HORIZON  # cost is bounded by num_sims, not exponential in the depth

    def __init__(self, config: RestaurantConfig, num_sims: int | None = 1000, exploration_const: float | None = None,
                 rollout: str = "fcfs", discount: float = 0.95, max_depth: int = 20, time_budget: float | None = None,
                 seed: int | None = None) -> None:
        owner = self.name
        if num_sims is not None:
            num_sims = check_int(owner, "num_sims", num_sims, 1, allowed="None (with a time_budget) or an int >= 1")
        elif time_budget is None:
            fail(owner, "num_sims", num_sims, "an int >= 1, or None together with a time_budget in seconds")
        if exploration_const is not None:
            exploration_const = check_real(owner, "exploration_const", exploration_const, 0.0,
                                           allowed="None (scaled to the rewards) or a number >= 0")
        self.rollout = check_choice(owner, "rollout", rollout, ROLLOUTS)
        max_depth = check_int(owner, "max_depth", max_depth, 1, MAX_HORIZON, f"an int in [1, {MAX_HORIZON}] (ticks)")
        if time_budget is not None and not (is_real(time_budget) and time_budget > 0):
            fail(owner, "time_budget", time_budget, "None or a number of seconds > 0")
        self.num_sims, self.exploration_const = num_sims, exploration_const
        super().__init__(config, horizon=max_depth, discount=discount, time_budget=time_budget, seed=seed)
        self._types = _pomdp()  # after every check: a bad argument is reported with or without the extra
        self.max_depth = self.horizon
        self._simulation = _Simulation(self, self._types)
        self._actions = self._types.Actions(self._simulation)
        self._generative = self._types.Generative(self._simulation)
        self._searches: dict[tuple[int, int], Any] = {}  # pomdp_py's POMCP per (depth, simulations)

    def _plan(self, belief: BeliefState, horizon: int, start: float) -> PlanResult:
        sim = self._simulation
        particles = sim.start(belief, horizon, self.num_sims, self.rng)
        agent = self._types.pomdp_py.Agent(particles, self._actions, blackbox_model=self._generative)
        counts = self._search(agent, horizon, start)
        q = {a.index: float(node.value) for a, node in agent.tree.children.items() if node.num_visits > 0}
        action = best_action(q) if q else NOOP
        value = q.get(action, 0.0)
        return PlanResult(action, value, q, counts.simulations, time.perf_counter() - start,
                          timed_out=counts.timed_out, depth=horizon)

    def _search(self, agent: Any, horizon: int, start: float) -> SimCounts:
        """Run the simulations on ``agent``'s tree: ``num_sims`` of them, or as many as the time
        budget allows (pomdp_py's ``planning_time``, checked after every simulation), or, with both,
        chunks of ``BUDGET_CHUNK`` until either ends (pomdp_py stops on one criterion only; the tree
        persists on the agent between calls). A plan runs at least one chunk."""
        if self.time_budget is None:
            self._pomcp(horizon, self.num_sims).plan(agent)
            return SimCounts(self.num_sims, False)
        deadline = self._deadline(start)
        if self.num_sims is None:
            pomcp = self._pomcp(horizon, seconds=max(1e-6, deadline - time.perf_counter()))
            pomcp.plan(agent)
            return SimCounts(pomcp.last_num_sims, True)
        done = 0
        while done < self.num_sims and (done == 0 or time.perf_counter() < deadline):
            chunk = min(BUDGET_CHUNK, self.num_sims - done)
            self._pomcp(horizon, chunk).plan(agent)
            done += chunk
        return SimCounts(done, done < self.num_sims)

    def _pomcp(self, horizon: int, sims: int = -1, seconds: float = -1.0) -> Any:
        """pomdp_py's POMCP for this depth, stopping after ``sims`` simulations or ``seconds``; the
        ones by count are kept (their parameters are all they hold)."""
        found = self._searches.get((horizon, sims)) if seconds < 0 else None
        if found is None:
            c = self.exploration_const
            c = default_exploration(self.config, self.discount, horizon) if c is None else c
            found = self._types.pomdp_py.POMCP(
                max_depth=horizon, num_sims=sims, planning_time=seconds, discount_factor=self.discount,
                exploration_const=c, num_visits_init=0, value_init=0, rollout_policy=self._actions)
            if seconds < 0:
                self._searches[(horizon, sims)] = found
        return found
