"""The learner: one loop for every algorithm (paper Alg. 1, SGIM-SAHT).

    loop
      sigma, T, w_g <- select strategy, task and goal      (interest map R)
      a             <- sigma.attempt(w_g)                   (compound action, maybe via a procedure)
      w             <- environment.execute(a)               (every outcome space)
      comp(w_g)     <- competence(d(w_g, w_T))
      D             <- D + episode                          (memory, NN inverse models)
      R             <- update(sigma, T, w_g, comp(w_g))     (progress, splits)

Algorithms differ only by the strategies and task set they configure
(:mod:`sgim.algorithms`).  Three optional hooks serve dynamic task sets
(CHIME, :mod:`sgim.chime`), each a no-op for the static algorithms:

* closed-loop execution: an :class:`~sgim.strategies.Attempt` with ``run`` is
  executed by ``run(env, context)`` after the reset (step by step, observing
  between primitives) and returns the compound action it executed and the final
  observation; the episode is recorded as one episode all the same;
* ``models`` (Alg. 1 line 5, "update M_T, L_T, H"): an object whose
  ``update(learner, episode)`` runs after each episode and may add tasks with
  :meth:`Learner.add_task`; it answers ``exploit_means`` / ``exploit``;
* a goal-less strategy with ``own_interest`` is chosen by the interest map
  like the others: the map holds a one-dimensional pseudo-task named after the
  strategy, fed with ``strategy.interest_measure(learner)`` after each of its
  episodes (its goal is ignored).

With ``learner.batch`` = B > 1, lines 1 to 3 run B episodes at a time and lines 4
to 6 then learn from them in order (:mod:`sgim.batch`); B = 1 is the loop above.
All randomness comes from the run's seed through
``numpy.random.SeedSequence(seed).spawn``: one generator for selection, one
for the strategies, one for the environment.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from . import batch
from .competence import goal_competence
from .config import ConfigError, integer
from .envs.base import Environment
from .interest import InterestMap
from .memory import Memory
from .procedures import Means, Resolver
from .strategies import Strategy


class Learner:
    """Runs Alg. 1 on ``env`` with ``strategies`` over the task set ``tasks`` (default: every outcome space)."""

    models = None   # CHIME's dynamic task set; the default also serves checkpoints written before it existed
    batch = 1       # learner.batch; the defaults also serve checkpoints written before it existed
    _planned = None

    def __init__(self, env: Environment, strategies: list[Strategy], config: dict, seed: int,
                 tasks: list[str] | None = None, models=None) -> None:
        if not strategies:
            raise ValueError("a learner needs at least one strategy")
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
        self.memory = Memory(env.outcome_spaces, env.action_space.dim, self.max_primitives, kinds,
                             procedure_length=int(config.get("procedure.length", 2)))
        self.memory.teacher_names = list(dict.fromkeys(s.teacher.name for s in strategies if s.teacher is not None))
        self.tasks = list(env.outcome_spaces) if tasks is None else list(tasks)
        goal_strategies = [s for s in strategies if s.needs_goal]
        measured = [s for s in strategies if not s.needs_goal and s.own_interest]
        self.interest: InterestMap | None = None
        if goal_strategies or measured:
            self.interest = InterestMap(
                {s.name: s.cost for s in goal_strategies + measured}, self.rng_select,
                split_threshold=config["interest.split_threshold"], window=config["interest.window"],
                candidate_cuts=config["interest.candidate_cuts"], p_interest=config["interest.p_interest"],
                p_random=config["interest.p_random"], p_poor=config["interest.p_poor"],
                poor_noise=config["interest.poor_noise"])
            for task in self.tasks:
                self.interest.add_task(task, env.outcome_spaces[task].dim,
                                       [s.name for s in goal_strategies if s.applies_to(task)])
            for s in measured:
                self.interest.add_task(s.name, 1, [s.name])
        self._goal_strategies = goal_strategies
        self._goalless = [s for s in strategies if not s.needs_goal]
        self._code = {s.name: kinds.index(s.kind) for s in strategies}
        self._teacher_code = {name: i for i, name in enumerate(self.memory.teacher_names)}
        self._task_code = {name: i for i, name in enumerate(self.memory.names)}
        self.k = int(config["explore.neighbours"])
        self.gamma = float(config["competence.gamma"])
        self.scale = float(config["competence.scale"])
        self.resolver = Resolver(self.memory, self.k, self.gamma)
        self.episode = 0
        self.batch = int(config.get("learner.batch", 1))
        if self.batch > 1 and (models is not None or measured):
            raise ConfigError(f"learner.batch must be 1 for a dynamic task set (CHIME), got {self.batch}: its models "
                              "learn from each primitive as it runs, and its plans from what they learned")
        self._planned: batch.PlannedEpisodes | None = None
        self.models = models
        if models is not None:
            models.start(self)

    # ------------------------------------------------------------------ the loop
    def step(self) -> None:
        """One episode of Alg. 1 (with ``learner.batch`` > 1: the next episode of the batch, see :mod:`sgim.batch`)."""
        if self.batch > 1:
            self._advance(1)
            return
        strategy, task, goal = self._select()                                    # line 1
        own = not strategy.needs_goal                                            # own interest: task = strategy
        attempt = strategy.attempt(self, None if own else task, None if own else goal, self.rng_explore)  # line 2
        context = self.env.reset()
        if attempt.run is None:
            obs = self.env.execute(attempt.actions)                              # line 3
        else:
            attempt.actions, obs = attempt.run(self.env, context)               # line 3, closed loop
        comp, raw_goal = np.nan, None
        if own and task is not None:
            comp = float(strategy.interest_measure(self))
        elif task is not None:
            space = self.env.outcome_spaces[task]                                # line 4
            raw_goal = space.denormalise(goal)
            comp = goal_competence(space, raw_goal, obs.outcomes[task], self.scale)
        episode = self.memory.add(attempt.actions, obs.outcomes, obs.changed,                  # line 5
                                  strategy=self._code[strategy.name], task=-1 if own else self._task_code.get(task, -1),
                                  goal=raw_goal, competence=np.nan if own else comp, procedure=attempt.procedure,
                                  teacher=self._teacher_code.get(attempt.teacher, -1))
        if self.models is not None:
            self.models.update(self, episode)                                    # line 5: M_T, L_T, H
        if task is not None:
            self.interest.update(strategy.name, task, goal, comp)                # line 6
        self.episode += 1

    def run(self, episodes: int, callback: Callable[["Learner"], None] | None = None) -> "Learner":
        """Run ``episodes`` episodes (an integer >= 0); ``callback(self)`` after each one."""
        episodes = integer("episodes", episodes, 0)
        if self.batch > 1 and callback is None:
            self._advance(episodes)
            return self
        for _ in range(episodes):
            self.step()
            if callback is not None:
                callback(self)
        return self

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
                                   [s.name for s in self._goal_strategies if s.applies_to(task)])

    def _select_many(self, n: int) -> list[tuple[Strategy, str | None, np.ndarray | None]]:
        """``n`` (strategy, task, goal) from the interest map as it stands (a batch)."""
        if self.interest is None:
            return [(self._goalless[i], None, None) for i in self.rng_select.integers(len(self._goalless), size=n).tolist()]
        return [(self.strategies[c.strategy], c.task, c.goal) for c in self.interest.select_many(n)]

    def _select(self):
        if self.interest is None:
            s = self._goalless[int(self.rng_select.integers(len(self._goalless)))]
            return s, None, None
        choice = self.interest.select()
        return self.strategies[choice.strategy], choice.task, choice.goal

    # ----------------------------------------------------------------- inverse
    def best_actions(self, task: str, goals_u: np.ndarray, max_primitives: int | None = None):
        """Inverse model L_T at the action level: for each normalised goal, the known episode of least
        cost d * gamma^n among its k nearest outcomes.  Returns (episode ids, costs, distances)."""
        return self.memory.best_means(task, goals_u, self.k, self.gamma, max_primitives)

    def exploit_means(self, task: str, goals: np.ndarray) -> list[Means | None]:
        """Test phase: for each raw goal of ``task``, the known means of least cost d * gamma^n, without
        noise; None when nothing is known.

        Every executed procedure left its compound action and outcomes in memory, so the best known
        procedure *as executed* is one of the candidates; a means is credited to the procedure that
        recorded it.  Procedures are not re-resolved here: a re-resolved procedure's outcome is a
        guess, a recorded one is known."""
        if self.models is not None:
            return self.models.exploit_means(self, task, goals)
        space = self.env.outcome_spaces[task]
        return self.resolver.best_actions(task, space.normalise(np.atleast_2d(goals)), self.max_primitives)

    def exploit(self, task: str, goals: np.ndarray) -> list[np.ndarray | None]:
        """The learner's best means for raw goals of ``task`` (no noise, no learning): compound actions or None."""
        if self.models is not None:
            return self.models.exploit(self, task, goals)
        return [None if m is None else m.actions for m in self.exploit_means(task, goals)]
