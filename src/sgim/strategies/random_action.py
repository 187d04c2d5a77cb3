"""Random exploration: a random compound action (the Random baseline)."""

from __future__ import annotations

import numpy as np

from .base import Attempt, Strategy


def random_compound(action_space, max_primitives: int, rng: np.random.Generator) -> np.ndarray:
    """A compound action of n ~ U{1..max_primitives} primitives, each uniform in the action box."""
    n = int(rng.integers(1, max_primitives + 1))
    return action_space.sample(rng, n)


class RandomAction(Strategy):
    """sigma_random: n ~ U{1..max_primitives}, [a_1 .. a_n] uniform in A^n; no goal."""

    name = "random_action"
    needs_goal = False

    def __init__(self, max_primitives: int, cost: float = 1.0) -> None:
        super().__init__(cost)
        self.max_primitives = int(max_primitives)

    def attempt(self, learner, task, goal, rng):
        return Attempt(random_compound(learner.env.action_space, self.max_primitives, rng))
