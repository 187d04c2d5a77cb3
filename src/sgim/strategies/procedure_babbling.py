"""Procedure babbling: autonomous exploration of the procedure space (IM-PB, paper section 4.1).

For a goal w_g of task T the learner first chooses the subgoal spaces: ``length``
spaces among the other tasks (repetition allowed: a drawing is (pen, pen)),
drawn from the learned hierarchy H (:meth:`sgim.hierarchy.Hierarchy.draw`:
dense at first, pruned by experience).  Let (P, d) be the known procedure of
those spaces whose outcome in Omega_T is least costly for w_g (d its
normalised distance).  With probability competence(d) = exp(-d / kappa) --
local when a close solution exists -- the learner perturbs P's subgoals with
Gaussian noise of standard deviation ``noise`` (normalised units, clipped to
the unit box); otherwise it tries new subgoals, each an outcome the learner
has reached in its space (uniform among them: a subgoal it has means for;
measured after 8,000 IM-PB episodes on Setup1, 34 % of the pen outcomes
reached lie on the paper, against 6 % of the pen's box, so a new (pen, pen)
procedure draws on the paper 30 times as often as with uniform subgoals; in a
space the environment observes relative to its start, a displacement reached,
from where the space starts in the current context).
The procedure is then executed through the learner's own means
(:meth:`sgim.procedures.Resolver.execute`) within ``max_primitives``; a
subgoal with no known means gets one random primitive.  So each
decomposition competes on the goals it can reach near where it has reached
before, and H learns from these competences which one serves T.
"""

from __future__ import annotations

import numpy as np

from ..competence import competence
from ..spaces import Procedure, perturb_procedure
from .base import Attempt, Strategy
from .random_action import random_compound


def run_procedure(learner, procedure: Procedure, max_primitives: int, rng: np.random.Generator) -> Attempt:
    """``procedure`` executed through the learner's means (one random primitive for a subgoal with no known
    means), as an attempt recording how each subgoal was resolved; a task set that reaches subgoals closed
    loop (``closed_loop_procedures``, SGIM-SAHT's) resolves them itself as it executes them."""
    space = learner.env.action_space
    if getattr(learner.task_set, "closed_loop_procedures", False):
        return Attempt(np.zeros((0, space.dim)), procedure=procedure, info={"rng": rng})
    done = learner.resolver.execute(procedure, max_primitives, fallback=lambda n: random_compound(space, 1, rng))
    return Attempt(done.actions, procedure=procedure, means=done.means)


class ProcedureBabbling(Strategy):
    """sigma_procedure: spaces from H, then perturb the best known procedure of those spaces or try new
    subgoals (see the module docstring)."""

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
        names = learner.hierarchy.draw(task, [t for t in learner.tasks if t != task], rng)
        found = learner.resolver.best_procedure(task, goal, names)
        if found is not None and rng.random() < competence(found[1], learner.scale):
            procedure = perturb_procedure(found[0], learner.env.outcome_spaces, self.noise, rng)
        else:
            procedure = Procedure(names, tuple(learner.memory.reached_sample(n, rng, learner.context) for n in names))
        return run_procedure(learner, procedure, self.max_primitives, rng)
