"""Procedure babbling: autonomous exploration of the procedure space (IM-PB, paper section 4.1).

For a goal w_g of task T, let (P, d) be the known procedure whose outcome in
Omega_T is least costly for w_g (d its normalised distance).  With
probability competence(d) = exp(-d / kappa) -- local when a close solution
exists -- the learner perturbs P's subgoals with Gaussian noise of standard
deviation ``noise`` (normalised units, clipped to the unit box); otherwise it
draws a random procedure: ``length`` spaces uniformly among the other tasks
(repetition allowed: a drawing is (pen, pen)) and a uniform subgoal in each.
The procedure is then executed through the learner's own means
(:meth:`sgim.procedures.Resolver.execute`) within ``max_primitives``; a
subgoal with no known means gets one random primitive.
"""

from __future__ import annotations

import numpy as np

from ..competence import competence
from ..spaces import Procedure, perturb_procedure
from .base import Attempt, Strategy
from .random_action import random_compound


def run_procedure(learner, procedure: Procedure, max_primitives: int, rng: np.random.Generator) -> np.ndarray:
    """The compound action of ``procedure`` through the learner's means; one random primitive for a subgoal
    with no known means."""
    space = learner.env.action_space
    return learner.resolver.execute(procedure, max_primitives, fallback=lambda n: random_compound(space, 1, rng))


class ProcedureBabbling(Strategy):
    """sigma_procedure: perturb the best known procedure, or try a random one (see the module docstring)."""

    name = "procedure_babbling"

    def __init__(self, length: int, noise: float, max_primitives: int, cost: float = 1.0) -> None:
        super().__init__(cost)
        if length < 2:
            raise ValueError(f"procedure.length must be >= 2, got {length}")
        if max_primitives < length:
            raise ValueError(f"explore.max_primitives ({max_primitives}) must be >= procedure.length ({length})")
        self.length = int(length)
        self.noise = float(noise)
        self.max_primitives = int(max_primitives)

    def attempt(self, learner, task, goal, rng):
        spaces = learner.env.outcome_spaces
        found = learner.resolver.best_procedure(task, goal)
        if found is not None and rng.random() < competence(found[1], learner.scale):
            procedure, mode = perturb_procedure(found[0], spaces, self.noise, rng), "local"
        else:
            others = [t for t in learner.tasks if t != task]
            names = tuple(others[int(i)] for i in rng.integers(len(others), size=self.length))
            procedure = Procedure(names, tuple(spaces[n].sample(rng) for n in names))
            mode = "random"
        return Attempt(run_procedure(learner, procedure, self.max_primitives, rng), procedure=procedure,
                       info={"mode": mode})
