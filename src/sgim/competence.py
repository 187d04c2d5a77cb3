"""Competence: the reward common to all goals (paper section 2.2, Alg. 1 line 4).

Outcomes are compared in their space normalised to the unit box.  For a goal
``w_g`` and a reached outcome ``w_r`` of a space Omega:

    d = || u(w_g) - u(w_r) ||,   u(x) = (x - low) / (high - low)

and an outcome with no value (NaN: e.g. no stroke drawn) is at the largest
distance of the box, ``d = sqrt(dim)``.  Competence is bounded and decreasing:

    competence(d) = exp(-d / kappa)        (kappa = ``competence.scale``)

When means of different lengths are compared for one goal, a means of n
primitives costs ``d * gamma ** n`` (``competence.gamma``), so shorter means
win at equal distance.
"""

from __future__ import annotations

import numpy as np

from .spaces import OutcomeSpace


def normalised_distance(space: OutcomeSpace, goal: np.ndarray, reached: np.ndarray) -> np.ndarray:
    """d between goal(s) and reached outcome(s) of ``space``, in unit-box units; NaN outcomes give sqrt(dim)."""
    d = np.linalg.norm(space.normalise(goal) - space.normalise(reached), axis=-1)
    return np.where(np.isnan(d), space.diagonal, d)


def raw_distance(space: OutcomeSpace, goal: np.ndarray, reached: np.ndarray) -> np.ndarray:
    """Euclidean distance in the space's own units; NaN outcomes give the box's diagonal length."""
    d = np.linalg.norm(np.asarray(goal, float) - np.asarray(reached, float), axis=-1)
    return np.where(np.isnan(d), float(np.linalg.norm(space.range)), d)


def competence(d, scale: float):
    """exp(-d / scale): 1 at the goal, decreasing with the normalised distance d."""
    return np.exp(-np.asarray(d, dtype=float) / scale)


def length_cost(d, n_primitives, gamma: float):
    """cost = d * gamma^n: the distance of a means penalised by its number of primitives."""
    return np.asarray(d, dtype=float) * np.power(gamma, np.asarray(n_primitives, dtype=float))
