"""Goal-directed action exploration (SAGG-RIAC's exploration of the action space).

For a goal w_g of task T: among the k nearest outcomes reached in Omega_T,
take the episode whose cost d * gamma^n is least, and perturb its compound
action (of at most ``max_primitives`` primitives) with Gaussian noise of
standard deviation ``noise * (high - low)`` per parameter, clipped to the
action bounds.  With probability ``random_rate``, or when nothing is known in
Omega_T yet, try a random primitive instead: longer sequences come from
perturbing known ones and, in IM-PB and SGIM-PB, from procedures.
"""

from __future__ import annotations

import numpy as np

from .base import Attempt, Strategy
from .random_action import random_compound


def perturb(actions: np.ndarray, action_space, noise: float, rng: np.random.Generator) -> np.ndarray:
    """a + N(0, (noise * range)^2), clipped to the action box."""
    return action_space.clip(actions + rng.normal(0.0, 1.0, actions.shape) * (noise * action_space.range))


class ActionExploration(Strategy):
    """sigma_action: perturb the best known action for the goal (see the module docstring)."""

    name = "action_exploration"

    def __init__(self, noise: float, random_rate: float, max_primitives: int, cost: float = 1.0) -> None:
        super().__init__(cost)
        self.noise = float(noise)
        self.random_rate = float(random_rate)
        self.max_primitives = int(max_primitives)

    def attempt(self, learner, task, goal, rng):
        space = learner.env.action_space
        if rng.random() >= self.random_rate:
            ids, _, bases = learner.best_actions(task, goal, self.max_primitives)
            if ids[0] >= 0:
                return Attempt(perturb(bases[0], space, self.noise, rng), info={"from_episode": int(ids[0])})
        return Attempt(random_compound(space, 1, rng))

    def attempt_many(self, learner, tasks, goals, rng):
        """:meth:`attempt` for a batch: one inverse-model query per task, and the noise of every perturbed
        action in one draw."""
        space = learner.env.action_space
        explore = rng.random(len(tasks)) >= self.random_rate
        bases: dict[int, int] = {}
        for task in dict.fromkeys(tasks):
            idx = [i for i, t in enumerate(tasks) if t == task and explore[i]]
            if idx:
                ids, _, _ = learner.best_actions(task, np.array([goals[i] for i in idx]), self.max_primitives)
                bases.update((i, int(e)) for i, e in zip(idx, ids) if e >= 0)
        out: list[Attempt | None] = [None] * len(tasks)
        if bases:
            known = list(bases)
            sources = [bases[i] for i in known]
            lengths = learner.memory.n_primitives[sources].tolist()
            # the known compound actions padded to the longest, perturbed at once, each cut back to its length
            rows = perturb(learner.memory.actions[sources, : max(lengths)], space, self.noise, rng)
            for i, source, n, r in zip(known, sources, lengths, rows):
                out[i] = Attempt(r[:n], info={"from_episode": source})
        return [a if a is not None else Attempt(random_compound(space, 1, rng)) for a in out]
