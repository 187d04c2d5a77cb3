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
    exceed it gives way to the best shorter one.  The budget shrinks at each
    level of recursion, so resolution terminates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .competence import length_cost
from .spaces import Procedure


@dataclass
class Means:
    """How the learner reaches a goal: a compound action, its predicted cost, and the procedure it comes
    from (re-resolved now, or the one whose execution recorded this compound action), if any.

    ``run``, when given, is a closed-loop means (CHIME's plans): ``run(env, context) -> (actions,
    observation)`` acts in ``env`` after its reset and returns what it executed; ``actions`` is then
    only what it would do from the learner's own current world."""

    actions: np.ndarray
    cost: float
    procedure: Procedure | None = None
    run: object = None


class Resolver:
    """Turns goals into means through the memory's action and procedure inverse models."""

    def __init__(self, memory, k: int, gamma: float) -> None:
        self.memory = memory
        self.k = int(k)
        self.gamma = float(gamma)

    def best_action(self, space: str, goal_u: np.ndarray, budget: int, credit: bool = False) -> Means | None:
        """The least-cost known compound action.  With ``credit``, ``procedure`` names the procedure that
        produced it when that procedure decomposes ``space`` into other spaces."""
        ids, costs, _ = self.memory.best_means(space, goal_u, self.k, self.gamma, budget)
        if ids[0] < 0:
            return None
        i = int(ids[0])
        procedure = self.memory.procedure(i) if credit else None
        if procedure is not None and space in procedure.spaces:
            procedure = None
        return Means(self.memory.compound(i), float(costs[0]), procedure)

    def best_actions(self, space: str, goals_u: np.ndarray, budget: int) -> list[Means | None]:
        """:meth:`best_action` with credit for many goals at once (one batched NN query: the test phase)."""
        ids, costs, _ = self.memory.best_means(space, np.atleast_2d(goals_u), self.k, self.gamma, budget)
        out: list[Means | None] = []
        for i, c in zip(ids, costs):
            if i < 0:
                out.append(None)
                continue
            procedure = self.memory.procedure(int(i))
            if procedure is not None and space in procedure.spaces:
                procedure = None
            out.append(Means(self.memory.compound(int(i)), float(c), procedure))
        return out

    def best_procedure(self, space: str, goal_u: np.ndarray) -> tuple[Procedure, float] | None:
        """The known procedure whose outcome in ``space`` is nearest ``goal_u`` by cost d * gamma^n, and its d."""
        found = self.memory.best_procedure(space, goal_u, self.k, self.gamma)
        if found is None:
            return None
        episode, d = found
        return self.memory.procedure(episode), d

    def resolve(self, space: str, goal_u: np.ndarray, budget: int) -> Means | None:
        """Best means for a normalised goal of ``space`` within ``budget`` primitives (None if none known)."""
        action = self.best_action(space, goal_u, budget)
        if budget < 2:
            return action
        found = self.best_procedure(space, goal_u)
        # a procedure of L subgoals costs at least d * gamma^L: skip resolving one that cannot win
        if found is not None and (action is None or length_cost(found[1], len(found[0]), self.gamma) < action.cost):
            procedure, d = found
            actions = self.execute(procedure, budget)
            if actions is not None:
                cost = float(length_cost(d, len(actions), self.gamma))
                if action is None or cost < action.cost:
                    return Means(actions, cost, procedure)
        return action

    def execute(self, procedure: Procedure, budget: int, fallback=None) -> np.ndarray | None:
        """The compound action of ``procedure``: each subgoal resolved within what the budget leaves.

        ``fallback(n_left)`` supplies primitives for a subgoal with no known
        means; without it such a procedure gives None.
        """
        parts: list[np.ndarray] = []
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
                part = fallback(allowed)
            else:
                part = means.actions
            parts.append(part)
            used += len(part)
        return np.concatenate(parts)
