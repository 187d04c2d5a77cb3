"""Evaluation: exploitation on fixed test goals (paper section 2.2; docs/design.md).

For every test goal w of every space the learner gives its best means, an
action or a procedure (no noise, no learning, memory unchanged); the environment executes it from a
reset and the normalised distance d(w, reached) is recorded (see
:mod:`sgim.competence`).  Test goal i of every space starts from
``env.reset(seed=s_i)``, its start seed (s_i = i unless the goal set gives
seeds, :class:`sgim.evaluation.test_goals.Goals`): in an environment whose
context is drawn at reset or whose world persists across episodes (Setup3),
every goal starts from the same world at every evaluation, whatever the goals
tried before it.  With a static task set in an environment with context spaces
the means of each goal is the learner's best for the context that reset gives
(:attr:`sgim.learner.Learner.contextual`).  Besides the mean errors, each
space's per-goal raw distances (``SpaceScore.raw``) and, given a threshold in raw
units, the share of goals reached within it (``success``).  A
space with no known means is judged on the outcome of doing nothing
(``env.observe()`` after a reset).  A closed-loop means (``means.run``,
CHIME's plans) acts in the reset world itself, observing between primitives.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..competence import normalised_distance, raw_distance
from ..config import ConfigError
from ..envs import Environment
from ..hierarchy import procedure_pairs
from .test_goals import check, start_seeds


@dataclass(frozen=True)
class SpaceScore:
    """Test result of one space: mean and std of normalised distances, mean raw distance, mean number of
    primitives used, the share of goals solved through a procedure, and that share per pair of subgoal
    spaces (the learned hierarchy, :mod:`sgim.hierarchy`); the per-goal normalised and raw distances and
    start seeds, and the share of goals within the raw ``success`` threshold (None without one)."""

    error: float
    error_std: float
    error_raw: float
    n_primitives: float
    procedure_share: float
    procedure_pairs: dict
    distances: np.ndarray = field(default=None, compare=False, repr=False)
    raw: np.ndarray = field(default=None, compare=False, repr=False)
    seeds: np.ndarray = field(default=None, compare=False, repr=False)
    success: float | None = None


def evaluate(learner, goals: dict[str, np.ndarray], env: Environment | None = None,
             distances: dict | None = None, success: dict[str, float] | None = None) -> dict[str, SpaceScore]:
    """Score ``learner`` on ``goals`` ({space: (n, dim)}) in ``env`` (default: a fresh copy of the learner's);
    a ``distances`` dict receives each space's per-goal normalised distances; ``success`` {space: raw
    threshold} gives the share of goals reached within it."""
    if env is not None and not isinstance(env, Environment):
        raise TypeError(f"env must be an Environment object (e.g. sgim.make_env(name)), got {env!r}")
    if distances is not None and not isinstance(distances, dict):
        raise TypeError(f"distances must be a dict to fill (or None), got {type(distances).__name__}")
    env = env if env is not None else learner.env.clone()
    goals = check(goals, env, "goals")                 # ConfigError naming a space, shape or value that is wrong
    if success is not None and not isinstance(success, dict):
        raise TypeError(f"success must be a dict of space: raw threshold, got {type(success).__name__}")
    for k, t in (success or {}).items():
        if k not in env.outcome_spaces:
            raise ConfigError(f"success: {env.name} has no outcome space {k!r}; spaces: {', '.join(env.outcome_spaces)}")
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not 0 <= t < np.inf:
            raise ConfigError(f"success: the threshold of {k!r} must be a number >= 0 in raw units, got {t!r}")
    with learner.test_phase():
        return _evaluate(learner, goals, env, distances, success)


def _evaluate(learner, goals, env, distances, success) -> dict[str, SpaceScore]:
    contextual = getattr(learner, "contextual", False)
    scores: dict[str, SpaceScore] = {}
    for space_name, g in goals.items():
        space = env.outcome_spaces[space_name]
        reached = np.empty_like(g)
        lengths = np.zeros(len(g))
        by_procedure = np.zeros(len(g), dtype=bool)
        seeds = start_seeds(goals, space_name)
        all_means = [None] * len(g) if contextual else learner.exploit_means(space_name, g)
        for i in range(len(g)):
            context = env.reset(seed=int(seeds[i]))
            if contextual:
                all_means[i] = learner.exploit_means(space_name, g[i:i + 1], context=context)[0]
            means = all_means[i]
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
        raw = raw_distance(space, g, reached)
        threshold = (success or {}).get(space_name)
        scores[space_name] = SpaceScore(float(d.mean()), float(d.std()), float(raw.mean()),
                                        float(lengths.mean()), float(by_procedure.mean()), procedure_pairs(all_means),
                                        d, raw, seeds, None if threshold is None else float((raw <= threshold).mean()))
    return scores
