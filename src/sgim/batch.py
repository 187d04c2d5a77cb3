"""Batched episodes (``learner.batch = B > 1``): Alg. 1 with its lines 1 to 3 run B episodes at a time.

At the start of each batch (episodes kB to kB + B - 1 of the run) the learner

* chooses B (strategy, task, goal) from the interest map as it stands (line 1),
* proposes their B attempts from the memory as it stands: one inverse-model
  query per task for the goal-directed action exploration (line 2),
* executes them in turn, in one vectorised pass where the environment has one
  (:meth:`~sgim.envs.base.Environment.execute_many`, line 3),

and then learns from the episodes in order, as lines 4 to 6 do: competence,
memory (columns written by slices, each NN index fed as by one episode at a
time), interest map (one update per episode, splits included).  A dynamic task
set (CHIME) runs one episode at a time: its models learn from each primitive as
it runs and its closed-loop plans from what they learned, so the learner
refuses ``learner.batch > 1`` for it.

The trade-off: within a batch, goal choice and the inverse model do not see the
batch's own episodes.  Batches are aligned on the episode count, so how a run
is cut (evaluation points, checkpoints, a resume) does not change its episodes;
the planned batch is part of the learner's state (a run that stops inside a batch has
executed the rest of it without learning from it yet).  ``B = 1`` is Alg. 1 exactly
(:meth:`sgim.learner.Learner.step`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .competence import competence, normalised_distance
from .strategies import Attempt


@dataclass
class PlannedEpisodes:
    """Episodes chosen and executed, not yet learned from: ``next`` is the first of them still to learn from."""

    strategies: list[str]
    tasks: list[str | None]
    goals: list[np.ndarray | None]
    attempts: list[Attempt]
    outcomes: dict[str, np.ndarray]   # {space: (B, dim)}
    changed: dict[str, np.ndarray]    # {space: (B,) bool}
    next: int = 0

    @property
    def left(self) -> int:
        return len(self.attempts) - self.next


def plan(learner, size: int) -> PlannedEpisodes:
    """Alg. 1 lines 1 to 3 for ``size`` episodes, from the learner as it stands."""
    choices = learner._select_many(size)
    attempts: list[Attempt | None] = [None] * size
    groups: dict[str, list[int]] = {}
    for i, (strategy, _, _) in enumerate(choices):
        groups.setdefault(strategy.name, []).append(i)
    for name, idx in groups.items():
        strategy = learner.strategies[name]
        own = not strategy.needs_goal
        made = strategy.attempt_many(learner, [None if own else choices[i][1] for i in idx],
                                     [None if own else choices[i][2] for i in idx], learner.rng_explore)
        for i, a in zip(idx, made):
            attempts[i] = a
    if any(a.run is not None for a in attempts):
        raise ValueError("a closed-loop attempt cannot run in a batch (learner.batch must be 1)")
    outcomes, changed = learner.env.execute_many([a.actions for a in attempts])
    return PlannedEpisodes([c[0].name for c in choices], [c[1] for c in choices], [c[2] for c in choices],
                           attempts, outcomes, changed)


def learn(learner, planned: PlannedEpisodes, m: int) -> None:
    """Alg. 1 lines 4 to 6 for the next ``m`` planned episodes, in order."""
    lo, hi = planned.next, planned.next + m
    strategies = [learner.strategies[s] for s in planned.strategies[lo:hi]]
    tasks, goals = planned.tasks[lo:hi], planned.goals[lo:hi]
    comps = np.full(m, np.nan)
    raw_goals: list[np.ndarray | None] = [None] * m
    for task in dict.fromkeys(t for t in tasks if t is not None):
        idx = np.array([j for j, t in enumerate(tasks) if t == task])
        space = learner.env.outcome_spaces[task]
        raw = space.denormalise(np.array([goals[j] for j in idx]))
        comps[idx] = competence(normalised_distance(space, raw, planned.outcomes[task][lo + idx]), learner.scale)
        for j, g in zip(idx.tolist(), raw):
            raw_goals[j] = g
    attempts = planned.attempts[lo:hi]
    learner.memory.add_many(
        [a.actions for a in attempts], {k: v[lo:hi] for k, v in planned.outcomes.items()},
        {k: v[lo:hi] for k, v in planned.changed.items()},
        strategy=[learner._code[s.name] for s in strategies],
        task=[-1 if t is None else learner._task_code.get(t, -1) for t in tasks], goal=raw_goals,
        competence=comps, teacher=[learner._teacher_code.get(a.teacher, -1) for a in attempts],
        procedure=[a.procedure for a in attempts])
    for strategy, task, goal, c in zip(strategies, tasks, goals, comps.tolist()):
        if task is not None:
            learner.interest.update(strategy.name, task, goal, c)
    planned.next = hi
    learner.episode += m
