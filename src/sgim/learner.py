"""The learner: one loop for every algorithm (paper Alg. 1, SGIM-SAHT).

    loop
      sigma, T, w_g <- select strategy, task and goal      (interest map R)
      a             <- sigma.attempt(w_g)                   (compound action, maybe via a procedure)
      w             <- environment.execute(a)               (every outcome space)
      comp(w_g)     <- competence(d(w_g, w_T))
      D             <- D + episode                          (memory, NN inverse models)
      R             <- update(sigma, T, w_g, comp(w_g))     (progress, splits)

Algorithms differ only by the strategies and task set they configure
(:mod:`sgim.algorithms`).  All randomness comes from the run's seed through
``numpy.random.SeedSequence(seed).spawn``: one generator for selection, one
for the strategies, one for the environment.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .competence import competence, normalised_distance
from .envs.base import Environment
from .interest import InterestMap
from .memory import Memory
from .procedures import Means, Resolver
from .strategies import Strategy


class Learner:
    """Runs Alg. 1 on ``env`` with ``strategies`` over the task set ``tasks`` (default: every outcome space)."""

    def __init__(self, env: Environment, strategies: list[Strategy], config: dict, seed: int,
                 tasks: list[str] | None = None) -> None:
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
        self.interest: InterestMap | None = None
        if goal_strategies:
            self.interest = InterestMap(
                {s.name: s.cost for s in goal_strategies}, self.rng_select,
                split_threshold=config["interest.split_threshold"], window=config["interest.window"],
                candidate_cuts=config["interest.candidate_cuts"], p_interest=config["interest.p_interest"],
                p_random=config["interest.p_random"], p_poor=config["interest.p_poor"],
                poor_noise=config["interest.poor_noise"])
            for task in self.tasks:
                self.interest.add_task(task, env.outcome_spaces[task].dim,
                                       [s.name for s in goal_strategies if s.applies_to(task)])
        self._goalless = [s for s in strategies if not s.needs_goal]
        self._code = {s.name: kinds.index(s.kind) for s in strategies}
        self._teacher_code = {name: i for i, name in enumerate(self.memory.teacher_names)}
        self._task_code = {name: i for i, name in enumerate(self.memory.names)}
        self.k = int(config["explore.neighbours"])
        self.gamma = float(config["competence.gamma"])
        self.scale = float(config["competence.scale"])
        self.resolver = Resolver(self.memory, self.k, self.gamma)
        self.episode = 0

    # ------------------------------------------------------------------ the loop
    def step(self) -> None:
        """One episode of Alg. 1."""
        strategy, task, goal = self._select()                                    # line 1
        attempt = strategy.attempt(self, task, goal, self.rng_explore)           # line 2
        self.env.reset()
        obs = self.env.execute(attempt.actions)                                  # line 3
        comp = np.nan
        if task is not None:
            space = self.env.outcome_spaces[task]                                # line 4
            comp = float(competence(normalised_distance(space, space.denormalise(goal), obs.outcomes[task]), self.scale))
        self.memory.add(attempt.actions, obs.outcomes, obs.changed, strategy=self._code[strategy.name],  # line 5
                        task=self._task_code.get(task, -1),
                        goal=None if goal is None else self.env.outcome_spaces[task].denormalise(goal),
                        competence=comp, procedure=attempt.procedure,
                        teacher=self._teacher_code.get(attempt.teacher, -1))
        if task is not None:
            self.interest.update(strategy.name, task, goal, comp)                # line 6
        self.episode += 1

    def run(self, episodes: int, callback: Callable[["Learner"], None] | None = None) -> "Learner":
        """Run ``episodes`` episodes; ``callback(self)`` after each one."""
        for _ in range(int(episodes)):
            self.step()
            if callback is not None:
                callback(self)
        return self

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
        space = self.env.outcome_spaces[task]
        return self.resolver.best_actions(task, space.normalise(np.atleast_2d(goals)), self.max_primitives)

    def exploit(self, task: str, goals: np.ndarray) -> list[np.ndarray | None]:
        """The learner's best means for raw goals of ``task`` (no noise, no learning): compound actions or None."""
        return [None if m is None else m.actions for m in self.exploit_means(task, goals)]
