"""CHIME's two strategies (paper Table 2): action-space and outcome-space exploration; and SGIM-SAHT's
procedure babbling over the discovered tasks.

* ``action_space_exploration`` (goal-less): a random compound action of
  n ~ U{1..length} primitives, each uniform in A, executed one primitive at a
  time so that every primitive is a transition of the models' data.  It is
  chosen by interest like every strategy (``in_regions``): offered in every
  discovered task's regions, its progress there is the rise of competence
  at the goals it was chosen for (it ignores them) and at what it reached,
  in the same units as goal babbling's; before any task exists it is the
  only strategy run.
* ``outcome_space_exploration`` (goal babbling per discovered task): for a
  goal w_g of a discovered task Omega_j chosen by the interest map, plan
  towards it through the models in closed loop (:mod:`sgim.chime.planning`),
  every primitive perturbed by Gaussian noise of ``noise`` times the action
  range; one random primitive when no model proposes a step.
"""

from __future__ import annotations

import functools

import numpy as np

from ..strategies import ProcedureBabbling, random_compound
from ..strategies.base import Attempt, Strategy


class ActionSpaceExploration(Strategy):
    """sigma_action-space: random primitives, no goal; its interest is measured in the regions like the others'."""

    name = "action_space_exploration"
    needs_goal = False
    in_regions = True

    def __init__(self, models, length: int, cost: float = 1.0) -> None:
        super().__init__(cost)
        self.models = models
        self.length = int(length)

    def attempt(self, learner, task, goal, rng):
        n = int(rng.integers(1, self.length + 1))
        actions = learner.env.action_space.sample(rng, n)
        return Attempt(actions, run=functools.partial(self.models.run_actions, learner.episode, actions))


class OutcomeSpaceExploration(Strategy):
    """sigma_outcome-space: closed-loop planning towards the chosen goal of a discovered task, with noise."""

    name = "outcome_space_exploration"

    def __init__(self, models, noise: float, cost: float = 1.0) -> None:
        super().__init__(cost)
        self.models = models
        self.noise = float(noise)

    def attempt(self, learner, task, goal, rng):
        raw = learner.env.outcome_spaces[task].denormalise(goal)
        p = learner.env.action_space.dim
        return Attempt(np.zeros((0, p)), info={"plan": (task, raw)},
                       run=functools.partial(self.models.run_goal, learner.episode, task, raw, rng, self.noise))


class DiscoveredProcedureBabbling(ProcedureBabbling):
    """sigma_procedure over the discovered tasks (SGIM-SAHT): the subgoal spaces are drawn among the tasks
    discovered so far; while the task is the only one, a procedure has no subgoal space and one random
    primitive is tried instead."""

    def attempt(self, learner, task, goal, rng):
        if len(learner.tasks) < 2:
            return Attempt(random_compound(learner.env.action_space, 1, rng))
        return super().attempt(learner, task, goal, rng)
