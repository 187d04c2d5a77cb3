"""The learner: one loop for every algorithm (paper Alg. 1, SGIM-SAHT).

    loop
      sigma, T, w_g <- select strategy, task and goal      (interest map R)
      a             <- sigma.attempt(w_g)                   (compound action, maybe via a procedure drawn from H)
      w             <- environment.execute(a)               (every outcome space)
      comp(w_g), comp(w_r) <- competence at the goal and at every outcome reached
      D, H          <- D + episode, H + comp(w_g)           (memory and its NN inverse models; procedure trees)
      R             <- update(sigma, w_g and every w_r)     (progress, splits)

Algorithms differ only by the strategies and task set they configure
(:mod:`sgim.algorithms`).  Line 4 (:mod:`sgim.interest.interest_map`): the
competence comp(w_g) = exp(-d(w_g, w_T) / kappa), and at the goal and at the
outcome w_r reached in every other task's space that changed, the rise of
the learner's competence there (the progress sample of the interest map),
measured against the memory as it stood before the episode.  Line 5: the
memory records the episode with its procedure tree; the learned hierarchy H
(:class:`sgim.hierarchy.Hierarchy`) the goal's competence per procedure
spaces; the task set (:class:`TaskSet`) updates itself.

The task set is static (every outcome space; the test phase replays the
memory's best means) or dynamic (CHIME's models, :mod:`sgim.chime`); both
implement :class:`TaskSet`.  Two more hooks serve CHIME, each a no-op for
the static algorithms:

* execution (line 3) is the task set's ``execute(learner, attempt, context)``
  after the reset: an :class:`~sgim.strategies.Attempt` with ``run`` is
  executed by ``run(env, context)`` (step by step, observing between
  primitives), which returns the compound action it executed and the final
  observation; a dynamic task set runs every other attempt one primitive at a
  time too, each a transition of its models; the episode is recorded as one
  episode all the same;
* a goal-less strategy ``in_regions`` (CHIME's action-space exploration) is
  offered in every task's regions and measured like the goal strategies, at
  the goal it was chosen for and at every w_r, so that every interest is in
  the same units: the rise of the learner's competence at a point; while no
  task exists, a goal-less strategy is drawn at random.

With ``learner.batch`` = B > 1, lines 1 to 3 run B episodes at a time and lines 4
to 6 then learn from them in order (:mod:`sgim.batch`); B = 1 is the loop above,
and both measure through :meth:`Learner.measure` and learn through :meth:`Learner.learn`.
All randomness comes from the run's seed through
``numpy.random.SeedSequence(seed).spawn``: one generator for selection, one
for the strategies, one for the environment.
"""

from __future__ import annotations

import contextlib
import math
from typing import Callable, Protocol

import numpy as np

from . import batch
from .config import ConfigError, integer
from .envs.base import Environment
from .hierarchy import Hierarchy
from .interest import InterestMap, progress_sample
from .memory import Memory
from .procedures import Means, Resolver
from .strategies import Attempt, Strategy

STATE_VERSION = 4
"""The layout of a learner's state; a checkpoint of another layout is refused (:meth:`Learner._checkpoint_restore`)."""
_UNSET = object()   # an episode that failed before its reset returned


class StateLayoutError(ValueError):
    """A restored learner of another state layout (the checkpoint loader reports it in one line)."""


class TaskSet(Protocol):
    """The task set (Alg. 1 line 5, "update M_T, L_T, H") and how the learner exploits it in the test phase.
    Optional ``closed_loop_procedures``: True when :meth:`execute` resolves a procedure's subgoals as it
    reaches them (the attempt then carries the procedure and no compound action)."""

    def start(self, learner: "Learner") -> None:
        """Called once the learner is built."""

    def update(self, learner: "Learner", episode: int) -> None:
        """After each episode (its id), once it is in the memory; may add tasks with :meth:`Learner.add_task`."""

    def execute(self, learner: "Learner", attempt: Attempt, context: dict):
        """Alg. 1 line 3: run ``attempt`` in ``learner.env`` just reset to ``context``; (compound action
        executed, final observation)."""

    def exploit_means(self, learner: "Learner", task: str, goals: np.ndarray) -> list[Means | None]:
        """For each raw goal of ``task``, the learner's best means (no noise, no learning), or None."""

    def exploit(self, learner: "Learner", task: str, goals: np.ndarray) -> list[np.ndarray | None]:
        """For each raw goal of ``task``, the compound action of its best means, or None."""

    def test_phase(self):
        """Optional: a context manager within which the test phase runs, which puts back whatever its queries
        changed (:meth:`Learner.test_phase`)."""


class StaticTasks:
    """The static task set of IM-PB, SGIM-PB and the baselines: every outcome space given, nothing to update;
    the test means of a goal is the memory's least-cost d * gamma^n episode among its k nearest outcomes,
    credited to the procedure of its tree that decomposes the task (:meth:`sgim.procedures.Resolver.best_actions`).

    Every executed procedure left its compound action and outcomes in memory, so the best known procedure
    *as executed* is one of the candidates.  Procedures are not re-resolved here: a re-resolved
    procedure's outcome is a guess, a recorded one is known."""

    def start(self, learner: "Learner") -> None:
        pass

    def update(self, learner: "Learner", episode: int) -> None:
        pass

    def execute(self, learner: "Learner", attempt: Attempt, context: dict):
        """The compound action at once (a closed-loop attempt by its ``run``)."""
        if attempt.run is not None:
            return attempt.run(learner.env, context)
        return attempt.actions, learner.env.execute(attempt.actions)

    def exploit_means(self, learner: "Learner", task: str, goals: np.ndarray, context: dict | None = None) -> list[Means | None]:
        space = learner.env.outcome_spaces[task]
        return learner.resolver.best_actions(task, space.normalise(np.atleast_2d(goals)), learner.max_primitives,
                                             context=context)

    def exploit(self, learner: "Learner", task: str, goals: np.ndarray) -> list[np.ndarray | None]:
        return [None if m is None else m.actions for m in self.exploit_means(learner, task, goals)]


def _memory(env: Environment, config: dict, max_primitives: int, kinds: list[str]) -> Memory:
    """The episodic memory of a learner on ``env`` (its context spaces, frames and S_T; the contextual inverse
    model's ``context.*`` keys)."""
    return Memory(env.outcome_spaces, env.action_space.dim, max_primitives, kinds,
                  procedure_length=int(config.get("procedure.length", 2)), contexts=env.context_spaces,
                  frames=env.context_frames, model_context=env.model_context,
                  context_weight=float(config.get("context.weight", 1.0)), action_space=env.action_space,
                  forward_points=int(config.get("context.forward_points", 2)),
                  forward_step=bool(config.get("context.forward_step", True)),
                  forward_ridge=float(config.get("context.ridge", 1e-6)))


class Learner:
    """Runs Alg. 1 on ``env`` with ``strategies`` over the task set ``tasks`` (default: every outcome space)."""

    state_version = 1   # checkpoints of earlier layouts have none: they are refused on load
    _planned = None
    context = None      # the context at hand (None without context spaces; absent from older checkpoints)

    def __init__(self, env: Environment, strategies: list[Strategy], config: dict, seed: int,
                 tasks: list[str] | None = None, models: TaskSet | None = None) -> None:
        if not strategies:
            raise ValueError("a learner needs at least one strategy")
        self.state_version = STATE_VERSION
        self.env = env
        self.config = dict(config)
        self.seed = int(seed)
        self.strategies = {s.name: s for s in strategies}
        if len(self.strategies) != len(strategies):
            raise ValueError("strategy names must be unique")
        ss = np.random.SeedSequence(self.seed).spawn(3)
        self.rng_select, self.rng_explore = np.random.default_rng(ss[0]), np.random.default_rng(ss[1])
        env.reset(seed=int(ss[2].generate_state(1)[0]))
        self.max_primitives = int(config["explore.max_primitives"])
        kinds = list(dict.fromkeys(s.kind for s in strategies))
        self.memory = _memory(env, config, self.max_primitives, kinds)
        self.memory.teacher_names = list(dict.fromkeys(s.teacher.name for s in strategies if s.teacher is not None))
        self.tasks = list(env.outcome_spaces) if tasks is None else list(tasks)
        offered = ([s for s in strategies if s.needs_goal]                  # the strategies the interest map chooses
                   + [s for s in strategies if not s.needs_goal and s.in_regions])
        self.interest: InterestMap | None = None
        if offered:
            self.interest = InterestMap(
                {s.name: s.cost for s in offered}, self.rng_select,
                split_threshold=config["interest.split_threshold"], window=config["interest.window"],
                candidate_cuts=config["interest.candidate_cuts"], p_interest=config["interest.p_interest"],
                p_random=config["interest.p_random"], p_poor=config["interest.p_poor"],
                poor_noise=config["interest.poor_noise"])
            for task in self.tasks:
                self.interest.add_task(task, env.outcome_spaces[task].dim,
                                       [s.name for s in offered if s.applies_to(task)])
        self.hierarchy = Hierarchy(int(config.get("procedure.length", 2)))
        self._offered = offered
        self._goalless = [s for s in strategies if not s.needs_goal]
        self._reached = {s.name: [t for t in self.tasks if s.applies_to(t)] for s in offered}   # comp(w_r)
        self._code = {s.name: kinds.index(s.kind) for s in strategies}
        self._teacher_code = {name: i for i, name in enumerate(self.memory.teacher_names)}
        self._task_code = {name: i for i, name in enumerate(self.memory.names)}
        self.k = int(config["explore.neighbours"])
        self.gamma = float(config["competence.gamma"])
        self.scale = float(config["competence.scale"])
        self.resolver = Resolver(self.memory, self.k, self.gamma)
        self.episode = 0
        self.batch = int(config.get("learner.batch", 1))
        if self.batch > 1 and models is not None:
            raise ConfigError(f"learner.batch must be 1 for a dynamic task set (CHIME), got {self.batch}: its models "
                              "learn from each primitive as it runs, and its plans from what they learned")
        self._planned: batch.PlannedEpisodes | None = None
        self.models = models                        # the dynamic task set, None for a static one
        self.task_set: TaskSet = models if models is not None else StaticTasks()
        self.task_set.start(self)

    def _checkpoint_restore(self) -> None:
        if self.state_version != STATE_VERSION:   # the checkpoint loader reports it as a CheckpointError
            raise StateLayoutError(f"this checkpoint holds a learner of state layout {self.state_version}, this sgim "
                                  f"reads layout {STATE_VERSION} (interest map per task, procedure trees, H per task, "
                                  "every strategy in the regions): start the run again")

    # ------------------------------------------------------------------ the loop
    def step(self) -> None:
        """One episode of Alg. 1 (with ``learner.batch`` > 1: the next episode of the batch, see :mod:`sgim.batch`)."""
        if self.batch > 1:
            self._advance(1)
            return
        choice = self.select(1)                                                  # line 1
        strategy, task, goal = choice[0]
        obs, reset = None, _UNSET
        try:
            reset = self.env.reset()
            context = self.observe_context(reset)
            attempt = self.attempt(strategy, task, goal)                         # line 2, in the context
            attempt.actions, obs = self.task_set.execute(self, attempt, context)  # line 3
            outcomes = {k: v[None] for k, v in obs.outcomes.items()}
            changed = {k: np.array([v]) for k, v in obs.changed.items()}
            self.learn(choice, [attempt], outcomes, changed, self.measure(choice, [attempt], outcomes, changed))  # 4-6
        except (ValueError, TypeError, KeyError, AttributeError, IndexError) as e:
            self._blame_env(e, obs, reset)
            raise

    def _blame_env(self, error: Exception, obs, reset) -> None:
        """EnvOutputError naming what the environment returned wrong, when that is why ``error`` happened
        (else nothing: the error is the learner's own and keeps its traceback)."""
        from .envs.checker import EnvOutputError, output_problem

        if isinstance(error, ConfigError):
            return
        try:
            why = (f"{self.env.name}: reset() returned None: it returns the context (a dict, empty without context "
                   "spaces)" if reset is None else output_problem(self.env, obs, None if reset is _UNSET else reset))
        except Exception:                                   # the environment cannot even be observed
            why = None
        if why is not None:
            raise EnvOutputError(why) from None

    def run(self, episodes: int, callback: Callable[["Learner"], None] | None = None) -> "Learner":
        """Run ``episodes`` episodes (an integer >= 0); ``callback(self)`` after each one."""
        episodes = integer("episodes", episodes, 0)
        if callback is not None and not callable(callback):
            raise TypeError(f"callback must be a function of the learner (or None), got {callback!r}")
        if self.batch > 1 and callback is None:
            self._advance(episodes)
            return self
        for _ in range(episodes):
            self.step()
            if callback is not None:
                callback(self)
        return self

    def observe_context(self, context: dict) -> dict:
        """The context observed at a reset becomes the one at hand (``context``, None without context spaces):
        what the strategies' inverse models and the procedures' subgoals are resolved in."""
        if self.env.context_spaces:   # (nothing is set without: a context-free learner's state is unchanged)
            self.context = self.resolver.context = context
        return context

    def _advance(self, n: int) -> None:
        """Learn from the next ``n`` episodes of the batches (``learner.batch``), planning each batch when it starts."""
        while n > 0:
            if self._planned is None or self._planned.left == 0:
                self._planned = batch.plan(self, self.batch)
            m = min(n, self._planned.left)
            batch.learn(self, self._planned, m)
            n -= m

    def add_task(self, task: str) -> None:
        """Add the outcome space ``task`` to the task set and the interest map (a dynamic task set, CHIME)."""
        if task not in self.tasks:
            self.tasks.append(task)
            self.interest.add_task(task, self.env.outcome_spaces[task].dim,
                                   [s.name for s in self._offered if s.applies_to(task)])
            for s in self._offered:
                if s.applies_to(task):
                    self._reached[s.name].append(task)

    def remove_task(self, task: str) -> None:
        """Take the outcome space ``task`` out of the task set (a dynamic task set whose last model of it was
        dropped): no strategy aims at it or uses it as a subgoal space until :meth:`add_task` adds it again."""
        if task in self.tasks:
            self.tasks.remove(task)
            self.interest.remove_task(task)
            for reached in self._reached.values():
                if task in reached:
                    reached.remove(task)

    def select(self, n: int) -> list[tuple[Strategy, str | None, np.ndarray | None]]:
        """Alg. 1 line 1 for ``n`` episodes: (strategy, task, normalised goal) from the interest map as it
        stands; (a goal-less strategy, None, None) without one."""
        if self.interest is None or not self.interest.pairs:   # no interest map, or no task yet
            return [(self._goalless[i], None, None) for i in self.rng_select.integers(len(self._goalless), size=n).tolist()]
        return [(self.strategies[c.strategy], c.task, c.goal) for c in self.interest.select_many(n)]

    def attempt(self, strategy: Strategy, task: str | None, goal: np.ndarray | None) -> Attempt:
        """Alg. 1 line 2: what ``strategy`` proposes for the goal (a goal-less or own-interest one gets none)."""
        own = not strategy.needs_goal
        return strategy.attempt(self, None if own else task, None if own else goal, self.rng_explore)

    # --------------------------------------------------------------- learning
    def measure(self, choices: list, attempts: list[Attempt], outcomes: dict[str, np.ndarray],
                changed: dict[str, np.ndarray]) -> tuple[list[float], list, list[list]]:
        """Alg. 1 line 4 for m executed episodes (``choices`` as :meth:`select` gives them, their attempts, and
        every space's outcomes and changes as columns {space: (m, dim)}, {space: (m,)}), against the memory as
        it stands: per episode comp(w_g) (NaN without a goal), the raw goal, and the interest map's points
        (strategy, task, point, competence, progress sample) at w_g and at every w_r."""
        m = len(attempts)
        spaces = self.env.outcome_spaces
        comps = [math.nan] * m
        raw_goals: list[np.ndarray | None] = [None] * m
        points: list[list] = [[] for _ in range(m)]
        for j, (strategy, task, goal) in enumerate(choices):
            if task is None:
                continue
            space = spaces[task]
            reached = space.normalise(outcomes[task][j])
            d = math.sqrt(float(np.dot(goal - reached, goal - reached)))
            if d != d:
                d = space.diagonal
            comps[j] = c = math.exp(-d / self.scale)
            raw_goals[j] = space.denormalise(goal)
            before = math.exp(-self.memory.index[task].nearest_distance(goal) / self.scale)
            points[j].append((strategy.name, task, goal, c, progress_sample(c, before)))
            for k in self._reached[strategy.name]:
                if k != task and changed[k][j]:                        # comp(w_r): every other space reached
                    u = spaces[k].normalise(outcomes[k][j])
                    before = math.exp(-self.memory.index[k].nearest(u)[0] / self.scale)
                    points[j].append((strategy.name, k, u, 1.0, progress_sample(1.0, before)))
        return comps, raw_goals, points

    def learn(self, choices: list, attempts: list[Attempt], outcomes: dict[str, np.ndarray],
              changed: dict[str, np.ndarray], measured: tuple[list[float], list, list[list]],
              contexts: list | None = None) -> None:
        """Alg. 1 lines 5 and 6 for m executed episodes, in order, with what :meth:`measure` gave for them:
        memory, hierarchy H, task set, interest map; ``contexts``: each one's context (default: the one at hand)."""
        comps, raw_goals, points = measured
        first = self._record(choices, attempts, outcomes, changed, comps, raw_goals, contexts)    # line 5
        for j, ((strategy, task, _), attempt) in enumerate(zip(choices, attempts)):
            spaces = attempt.procedure.spaces if attempt.procedure is not None else attempt.decomposition
            if spaces is not None and task is not None and strategy.needs_goal:
                self.hierarchy.update(task, [t for t in self.tasks if t != task], spaces, comps[j])
            self.task_set.update(self, first + j)                                     # line 5: M_T, L_T, H
            for point in points[j]:
                self.interest.update(*point)                                         # line 6
        self.episode += len(attempts)

    def _record(self, choices, attempts, outcomes, changed, comps, raw_goals, contexts=None) -> int:
        """Put the m episodes in the memory; the id of the first."""
        tasks = [-1 if t is None else self._task_code.get(t, -1) for _, t, _ in choices]
        codes = [self._code[s.name] for s, _, _ in choices]
        teachers = [self._teacher_code.get(a.teacher, -1) for a in attempts]
        if self.memory.contexts or len(attempts) == 1:   # one at a time (each with its context, if any)
            if contexts is None:
                contexts = [self.context if self.memory.contexts else None] * len(attempts)
            ids = [self.memory.add(a.actions, {k: v[j] for k, v in outcomes.items()},
                                   {k: bool(v[j]) for k, v in changed.items()}, strategy=codes[j], task=tasks[j],
                                   goal=raw_goals[j], competence=comps[j], procedure=a.procedure, means=a.means,
                                   teacher=teachers[j], context=contexts[j]) for j, a in enumerate(attempts)]
            return ids[0]
        return self.memory.add_many([a.actions for a in attempts], outcomes, changed, strategy=codes, task=tasks,
                                    goal=raw_goals, competence=np.asarray(comps), teacher=teachers,
                                    procedure=[a.procedure for a in attempts],
                                    means=[a.means for a in attempts])[0]

    # ----------------------------------------------------------------- inverse
    def best_actions(self, task: str, goals_u: np.ndarray, max_primitives: int | None = None):
        """Inverse model L_T at the action level: for each normalised goal, the known episode of least
        cost d * gamma^n among its k nearest outcomes (in context, :meth:`Memory.best_compounds`).  Returns
        (episode ids, costs, compound actions)."""
        return self.memory.best_compounds(task, goals_u, self.k, self.gamma, max_primitives, context=self.context)

    def exploit_means(self, task: str, goals: np.ndarray, context: dict | None = None) -> list[Means | None]:
        """Test phase: for each raw goal of ``task``, the learner's best means, without noise; None when nothing
        is known (:meth:`TaskSet.exploit_means`); with ``context``, in that context (a static task set)."""
        if context is None:
            return self.task_set.exploit_means(self, task, goals)
        return self.task_set.exploit_means(self, task, goals, context=context)

    @property
    def contextual(self) -> bool:
        """Whether the test phase asks for means in each goal's context: a static task set in an environment
        with context spaces (a dynamic one, CHIME, plans in the context itself)."""
        return bool(self.env.context_spaces) and self.models is None

    def exploit(self, task: str, goals: np.ndarray) -> list[np.ndarray | None]:
        """The learner's best means for raw goals of ``task`` (no noise, no learning): compound actions or None;
        a test phase (:meth:`test_phase`), as the reports' and renders' queries are."""
        with self.test_phase():
            return self.task_set.exploit(self, task, goals)

    def test_phase(self):
        """The context of a test phase (evaluation, the test-phase H): what it changes in the learner is put back
        after it, so that evaluating does not change what the learner learns next (the task set's
        ``test_phase``, where it has one: CHIME's models fill caches when queried)."""
        phase = getattr(self.task_set, "test_phase", None)
        return phase() if phase is not None else contextlib.nullcontext()
