"""Procedures: a goal decomposed into subgoals of other outcome spaces (paper section 3.1).

A procedure is a succession of subgoals ``(w_1, ..., w_L)``, each in an outcome
space.  Executing it resolves each subgoal to the learner's best known means
and concatenates their primitives (Fig. 4 of the paper: to draw from a to b,
move the pen to a, then move it to b).

Means and their cost
    A means of n primitives predicted to reach distance d of its goal costs
    ``d * gamma^n`` (:func:`sgim.competence.length_cost`).  For a subgoal the
    candidates are

    * an action: the least-cost compound action among the k nearest outcomes
      reached in that space (the action-level inverse model);
    * a procedure: the least-cost of the k nearest outcomes reached in that
      space *by a procedure*, whose subgoals are resolved again, recursively.

    The cheaper wins.  Resolution has a budget of primitives (``max_primitives``):
    subgoal i of L may use at most ``budget - used - (L - 1 - i)``
    primitives, so the total never exceeds the budget, and a means that would
    exceed it gives way to the best one within it (searched past the k nearest
    when none of them fits, :meth:`sgim.memory.Memory.best_means`).  The budget
    shrinks at each level of recursion, so resolution terminates.

Procedure trees
    Executing a procedure gives a :class:`Resolution`: the compound action and,
    per subgoal, what resolved it (the episode whose compound action was
    replayed, a nested Resolution, or nothing known).  The memory records the
    tree with the episode, and the procedure credited with a means for a goal of
    T is the node of the recorded tree that decomposes T
    (:meth:`sgim.memory.Memory.credit`), whichever goal the episode was run for.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

from .competence import length_cost
from .spaces import Procedure


@dataclass
class Means:
    """How the learner reaches a goal: a compound action, its predicted cost, and the procedure it comes
    from (re-resolved now, or the one credited with the recorded episode's outcome), if any.  ``source``
    is what a procedure records for it: the episode id whose compound action it is, or the
    :class:`Resolution` of the procedure re-resolved.

    ``run``, when given, is a closed-loop means (CHIME's plans): ``run(env, context) -> (actions,
    observation)`` acts in ``env`` after its reset and returns what it executed; ``actions`` is then
    only what it would do from the learner's own current world."""

    actions: np.ndarray
    cost: float
    procedure: Procedure | None = None
    run: object = None
    source: object = None


@dataclass(frozen=True)
class Resolution:
    """A procedure as executed: its compound action and, per subgoal, what resolved it (an episode id, a
    nested Resolution, or None: nothing known, a random primitive)."""

    procedure: Procedure
    means: tuple
    actions: np.ndarray


class Resolver:
    """Turns goals into means through the memory's action and procedure inverse models, in the context at hand
    (``context``, set by the learner at each reset; None without context spaces: the memory's contextual
    inverse model, :mod:`sgim.memory.episodes`)."""

    context: dict | None = None

    def __init__(self, memory, k: int, gamma: float) -> None:
        self.memory = memory
        self.k = int(k)
        self.gamma = float(gamma)

    def best_action(self, space: str, goal_u: np.ndarray, budget: int, credit: bool = False) -> Means | None:
        """The least-cost known compound action within ``budget`` primitives.  With ``credit``, ``procedure``
        is the procedure credited with that episode's outcome in ``space`` (:meth:`Memory.credit`)."""
        ids, costs, actions = self.memory.best_compounds(space, goal_u, self.k, self.gamma, budget, context=self.context)
        if ids[0] < 0:
            return None
        i = int(ids[0])
        return Means(actions[0], float(costs[0]), self.memory.credit(i, space) if credit else None, source=i)

    def best_actions(self, space: str, goals_u: np.ndarray, budget: int, context: dict | None = None) -> list[Means | None]:
        """:meth:`best_action` with credit for many goals at once (one batched NN query: the test phase), in
        ``context`` when given."""
        ids, costs, actions = self.memory.best_compounds(space, np.atleast_2d(goals_u), self.k, self.gamma, budget,
                                                         context=context)
        return [None if i < 0 else Means(a, float(c), self.memory.credit(int(i), space), source=int(i))
                for i, c, a in zip(ids, costs, actions)]

    def best_procedure(self, space: str, goal_u: np.ndarray,
                       spaces: tuple[str, ...] | None = None) -> tuple[Procedure, float] | None:
        """The credited procedure (of subgoal spaces ``spaces`` when given) whose outcome in ``space`` is
        nearest ``goal_u`` by cost d * gamma^n, and its d."""
        found = self.memory.best_procedure(space, goal_u, self.k, self.gamma, spaces)
        if found is None:
            return None
        episode, d = found
        return self.memory.credit(episode, space), d

    def resolve(self, space: str, goal_u: np.ndarray, budget: int) -> Means | None:
        """Best means for a normalised goal of ``space`` within ``budget`` primitives (None if none known)."""
        action = self.best_action(space, goal_u, budget)
        if budget < 2:
            return action
        found = self.best_procedure(space, goal_u)
        # a procedure of L subgoals costs at least d * gamma^L: skip resolving one that cannot win
        if found is not None and (action is None or length_cost(found[1], len(found[0]), self.gamma) < action.cost):
            procedure, d = found
            done = self.execute(procedure, budget)
            if done is not None:
                cost = float(length_cost(d, len(done.actions), self.gamma))
                if action is None or cost < action.cost:
                    return Means(done.actions, cost, procedure, source=done)
        return action

    def execute(self, procedure: Procedure, budget: int, fallback=None) -> Resolution | None:
        """``procedure`` executed: each subgoal resolved within what the budget leaves.

        ``fallback(n_left)`` supplies primitives for a subgoal with no known
        means; without it such a procedure gives None.  In context, each subgoal is resolved where the
        ones before it left its space (its start taken as their subgoal: ``memory.frames``).
        """
        with self.kept_context():
            return self._execute(procedure, budget, fallback)

    @contextlib.contextmanager
    def kept_context(self):
        """Within: :meth:`left_at` moves the context at hand subgoal by subgoal; after, it is put back."""
        start = self.context
        try:
            yield
        finally:
            self.context = start

    def left_at(self, name: str, goal: np.ndarray) -> None:
        """After a subgoal of ``name`` (raw ``goal``): the next ones are resolved where it left its space (its
        start in the context taken as the goal, ``memory.frames``); nothing without context or frame."""
        if self.context is not None and name in self.memory.frames:
            self.context = {**self.context, self.memory.frames[name]: np.asarray(goal, float)}

    def _execute(self, procedure: Procedure, budget: int, fallback) -> Resolution | None:
        parts: list[np.ndarray] = []
        sources: list = []
        used = 0
        L = len(procedure)
        for i, (name, goal) in enumerate(zip(procedure.spaces, procedure.goals)):
            allowed = budget - used - (L - 1 - i)
            if allowed < 1:
                return None
            u = self.memory.spaces[name].normalise(goal)
            means = self.resolve(name, u, allowed)
            if means is None:
                if fallback is None:
                    return None
                part, source = fallback(allowed), None
            else:
                part, source = means.actions, means.source
            parts.append(part)
            sources.append(source)
            used += len(part)
            self.left_at(name, goal)
        return Resolution(procedure, tuple(sources), np.concatenate(parts))
