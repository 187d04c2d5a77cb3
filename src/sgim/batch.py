"""Batched episodes (``learner.batch = B > 1``): Alg. 1 with its lines 1 to 3 run B episodes at a time.

At the start of each batch (episodes kB to kB + B - 1 of the run) the learner

* chooses B (strategy, task, goal) from the interest map as it stands (line 1),
* proposes their B attempts from the memory as it stands: one inverse-model
  query per task for the goal-directed action exploration (line 2),
* executes them in turn, in one vectorised pass where the environment has one
  (:meth:`~sgim.envs.base.Environment.execute_many`, line 3), and measures their
  competences and progress samples against the memory as it stands (line 4),

and then learns from the episodes in order through the same function as one
episode does (:meth:`sgim.learner.Learner.learn`): memory (columns written by slices,
each NN index fed as by one episode at a time), hierarchy and interest map
(updates in episode order, splits included).  A dynamic task
set (CHIME) runs one episode at a time: its models learn from each primitive as
it runs and its closed-loop plans from what they learned, so the learner
refuses ``learner.batch > 1`` for it.

In an environment with context spaces lines 2 and 3 run episode by episode (each reset gives the context the
attempt is proposed in, and a persistent world's depends on the episodes before), learning still by batch.

The trade-off: within a batch, goal choice, the inverse model and the progress
measure do not see the batch's own episodes.  Batches are aligned on the episode count, so how a run
is cut (evaluation points, checkpoints, a resume) does not change its episodes;
the planned batch is part of the learner's state (a run that stops inside a batch has
executed the rest of it without learning from it yet).  ``B = 1`` is Alg. 1 exactly
(:meth:`sgim.learner.Learner.step`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .strategies import Attempt


@dataclass
class PlannedEpisodes:
    """Episodes chosen and executed, not yet learned from: ``next`` is the first of them still to learn from."""

    choices: list[tuple]              # (strategy, task, normalised goal) per episode, as Learner.select gives them
    attempts: list[Attempt]
    outcomes: dict[str, np.ndarray]   # {space: (B, dim)}
    changed: dict[str, np.ndarray]    # {space: (B,) bool}
    measured: tuple                   # Learner.measure of the B episodes, against the memory before the batch
    next: int = 0
    contexts: list | None = None      # each episode's context at its reset (an environment with context spaces)

    @property
    def left(self) -> int:
        return len(self.attempts) - self.next


def plan(learner, size: int) -> PlannedEpisodes:
    """Alg. 1 lines 1 to 3 for ``size`` episodes, from the learner as it stands."""
    choices = learner.select(size)
    if learner.env.context_spaces:
        return _plan_in_context(learner, choices)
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
    return PlannedEpisodes(choices, attempts, outcomes, changed, learner.measure(choices, attempts, outcomes, changed))


def _plan_in_context(learner, choices: list) -> PlannedEpisodes:
    """Lines 2 and 3 episode by episode in an environment with context spaces: each attempt is proposed in the
    context its reset gives (a persistent world's depends on the episodes before it)."""
    attempts, contexts, observations = [], [], []
    for strategy, task, goal in choices:
        contexts.append(learner.observe_context(learner.env.reset()))
        attempts.append(learner.attempt(strategy, task, goal))
        if attempts[-1].run is not None:
            raise ValueError("a closed-loop attempt cannot run in a batch (learner.batch must be 1)")
        observations.append(learner.env.execute(attempts[-1].actions))
    spaces = learner.env.outcome_spaces
    outcomes = {k: np.array([o.outcomes[k] for o in observations], float).reshape(len(choices), s.dim)
                for k, s in spaces.items()}
    changed = {k: np.array([o.changed[k] for o in observations], bool) for k in spaces}
    return PlannedEpisodes(choices, attempts, outcomes, changed, learner.measure(choices, attempts, outcomes, changed),
                           contexts=contexts)


def learn(learner, planned: PlannedEpisodes, m: int) -> None:
    """Alg. 1 lines 4 to 6 for the next ``m`` planned episodes, in order (:meth:`Learner.learn`)."""
    lo, hi = planned.next, planned.next + m
    learner.learn(planned.choices[lo:hi], planned.attempts[lo:hi], {k: v[lo:hi] for k, v in planned.outcomes.items()},
                  {k: v[lo:hi] for k, v in planned.changed.items()}, tuple(x[lo:hi] for x in planned.measured),
                  None if planned.contexts is None else planned.contexts[lo:hi])
    planned.next = hi
