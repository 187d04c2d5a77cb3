"""Socially guided strategies: ask a teacher, then explore around its answer (paper section 5).

* ``mimic_action`` (mimicry of an action): request the teacher's demonstrated
  compound action for w_g and perturb its parameters as action exploration
  does (Gaussian, ``noise`` of the range, clipped);
* ``emulate_procedure`` (mimicry of a procedure): request the demonstrated
  procedure for w_g, perturb its subgoals (Gaussian, ``noise`` in normalised
  units, clipped) and execute it through the learner's own means.

There is one such strategy per teacher and kind it offers, named
``<kind>:<teacher>`` in the interest map, offered only for the teacher's
spaces: who, what and when to imitate is chosen by interest.  Its cost is
the teacher's, so the interest map weighs progress against the price of
asking.
"""

from __future__ import annotations

from ..spaces import perturb_procedure
from .action_exploration import perturb
from .base import Attempt, Strategy
from .procedure_babbling import run_procedure


class Imitation(Strategy):
    """A strategy that asks ``teacher``: one per teacher, offered only for the teacher's spaces."""

    def __init__(self, teacher, noise: float, max_primitives: int) -> None:
        super().__init__(teacher.cost)
        self.teacher = teacher
        self.name = f"{self.kind}:{teacher.name}"
        self.noise = float(noise)
        self.max_primitives = int(max_primitives)

    def applies_to(self, task: str) -> bool:
        return task in self.teacher.spaces


class MimicAction(Imitation):
    """sigma_mimic: the teacher's compound action for the goal, perturbed."""

    kind = "mimic_action"  # type: ignore[assignment]

    def attempt(self, learner, task, goal, rng):
        demo = self.teacher.answer(task, goal, "action")[: self.max_primitives]
        return Attempt(perturb(demo, learner.env.action_space, self.noise, rng), teacher=self.teacher.name)


class EmulateProcedure(Imitation):
    """sigma_emulate: the teacher's procedure for the goal, subgoals perturbed, executed by the learner's means."""

    kind = "emulate_procedure"  # type: ignore[assignment]

    def attempt(self, learner, task, goal, rng):
        procedure = perturb_procedure(self.teacher.answer(task, goal, "procedure"), learner.env.outcome_spaces,
                                      self.noise, rng)
        attempt = run_procedure(learner, procedure, self.max_primitives, rng)
        attempt.teacher = self.teacher.name
        return attempt
