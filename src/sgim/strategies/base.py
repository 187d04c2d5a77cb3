"""Strategies sigma: ways to collect data (paper section 2.1: sigma : D -> {(s, a, w)}).

Every strategy has the same verb, ``attempt(learner, task, goal, rng) ->
Attempt``: given the chosen task and normalised goal (None for goal-less
strategies) it proposes what to execute.  ``cost`` divides its interest in
the interest map; ``needs_goal`` says whether the interest map chooses goals
for it.  ``name`` is unique in a learner (the interest map's key); ``kind``
is what the episode log shows (``mimic_action`` for every teacher's mimicry,
the teacher being logged beside it).  A goal-less strategy ``in_regions``
is offered by the interest map in every task's regions like a goal
strategy: chosen with a task and goal, and measured at that goal (the
rise of competence there, SGIM-ACTS), though its attempt ignores them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..spaces import Procedure


@dataclass
class Attempt:
    """What a strategy proposes: a compound action, and how it was made: the procedure executed, if any,
    with ``means``, what resolved each of its subgoals (:class:`sgim.procedures.Resolution`).

    ``run``, when given, executes the attempt in closed loop instead:
    ``run(env, context) -> (actions, observation)`` acts after the reset (one
    primitive at a time, observing in between) and returns the compound action
    it executed and the final observation; ``actions`` is then replaced by it.

    ``decomposition``: for an attempt that executed no recorded procedure, the subgoal spaces it is
    evidence for in H (a sgim-saht plan through a model T <- C: (C, .., C)); H counts its competence,
    whether it reached its goal or not."""

    actions: np.ndarray
    procedure: Procedure | None = None
    means: tuple | None = None
    teacher: str | None = None
    info: dict = field(default_factory=dict)
    run: Callable | None = None
    decomposition: tuple[str, ...] | None = None


class Strategy:
    """Base class: a named data-collection heuristic with a cost."""

    name: str = ""
    needs_goal: bool = True
    in_regions: bool = False
    teacher = None

    @property
    def kind(self) -> str:
        return self.name

    def __init__(self, cost: float = 1.0) -> None:
        if not cost > 0:
            raise ValueError(f"strategy {self.name!r}: cost must be > 0, got {cost}")
        self.cost = float(cost)

    def applies_to(self, task: str) -> bool:
        """Whether the interest map should offer this strategy for ``task``."""
        return True

    def attempt(self, learner, task: str | None, goal: np.ndarray | None, rng: np.random.Generator) -> Attempt:
        raise NotImplementedError

    def attempt_many(self, learner, tasks: list, goals: list, rng: np.random.Generator) -> list[Attempt]:
        """The attempts of several episodes of a batch (``learner.batch``), all from the learner as it stands;
        the default makes them one by one."""
        return [self.attempt(learner, t, g, rng) for t, g in zip(tasks, goals)]
        raise NotImplementedError
