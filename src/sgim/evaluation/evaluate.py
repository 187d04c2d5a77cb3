"""Evaluation: exploitation on fixed test goals (paper section 2.2; docs/design.md).

For every test goal w of every space the learner gives its best means, an
action or a procedure (no noise, no learning, memory unchanged); the environment executes it from a
reset and the normalised distance d(w, reached) is recorded (see
:mod:`sgim.competence`).  Test goal i of every space starts from
``env.reset(seed=i)``: in an environment whose context is drawn at reset or
whose world persists across episodes (Setup3), every goal starts from the
same world at every evaluation, whatever the goals tried before it.  A
space with no known means is judged on the outcome of doing nothing
(``env.observe()`` after a reset).  A closed-loop means (``means.run``,
CHIME's plans) acts in the reset world itself, observing between primitives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..competence import normalised_distance, raw_distance
from ..envs import Environment
from ..hierarchy import procedure_pairs


@dataclass(frozen=True)
class SpaceScore:
    """Test result of one space: mean and std of normalised distances, mean raw distance, mean number of
    primitives used, the share of goals solved through a procedure, and that share per pair of subgoal
    spaces (the learned hierarchy, :mod:`sgim.hierarchy`)."""

    error: float
    error_std: float
    error_raw: float
    n_primitives: float
    procedure_share: float
    procedure_pairs: dict


def evaluate(learner, goals: dict[str, np.ndarray], env: Environment | None = None,
             distances: dict | None = None) -> dict[str, SpaceScore]:
    """Score ``learner`` on ``goals`` ({space: (n, dim)}) in ``env`` (default: a fresh copy of the learner's);
    a ``distances`` dict receives each space's per-goal normalised distances."""
    env = env if env is not None else learner.env.clone()
    scores: dict[str, SpaceScore] = {}
    for space_name, g in goals.items():
        space = env.outcome_spaces[space_name]
        reached = np.empty_like(g)
        lengths = np.zeros(len(g))
        by_procedure = np.zeros(len(g), dtype=bool)
        all_means = learner.exploit_means(space_name, g)
        for i, means in enumerate(all_means):
            context = env.reset(seed=i)
            if means is None:
                obs = env.observe()
            elif means.run is not None:
                actions, obs = means.run(env, context)
                lengths[i] = len(actions)
                by_procedure[i] = means.procedure is not None
            else:
                obs = env.execute(means.actions)
                lengths[i] = len(means.actions)
                by_procedure[i] = means.procedure is not None
            reached[i] = obs.outcomes[space_name]
        d = normalised_distance(space, g, reached)
        if distances is not None:
            distances[space_name] = d
        scores[space_name] = SpaceScore(float(d.mean()), float(d.std()), float(raw_distance(space, g, reached).mean()),
                                        float(lengths.mean()), float(by_procedure.mean()), procedure_pairs(all_means))
    return scores
