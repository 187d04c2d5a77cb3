"""Regions of an outcome space and their progress (SAGG-RIAC / SGIM-ACTS interest map).

A region is a box of the normalised outcome space holding the goals tried in
it, in time order, with their competences.  Its interest is the empirical
progress of competence over its last ``window`` goals:

    progress = | mean(newer half) - mean(older half) |

A region holding more than ``split_threshold`` goals splits in two by the cut
(dimension j, value v) that maximises

    score(j, v) = n_left * n_right * | progress_left - progress_right |

over ``candidate_cuts`` quantiles of the goals per dimension; when no cut
separates progress (all scores 0) it halves its longest side at the median.
"""

from __future__ import annotations

import numpy as np


def progress(competences, window: int) -> float:
    """|mean of the newer half - mean of the older half| of the last ``window`` competences (0 below 2).

    ``competences`` is a list or an array.  Only the window is converted, and each mean is
    ``np.add.reduce / n``, the arithmetic of ``np.mean`` without its overhead (the same bits)."""
    c = competences[-window:]
    n = len(c)
    if n < 2:
        return 0.0
    h = n // 2
    return abs(float(np.add.reduce(c[h:], dtype=float)) / (n - h) - float(np.add.reduce(c[:h], dtype=float)) / h)


def split_score(n_left: int, n_right: int, progress_left: float, progress_right: float) -> float:
    """Cut quality: both sides' sizes times their progress difference."""
    return float(n_left * n_right * abs(progress_left - progress_right))


class Region:
    """A box [lo, hi] of the unit cube with its goals and competences (time-ordered)."""

    __slots__ = ("lo", "hi", "goals", "competences", "interest", "split_dim", "split_value", "children")

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo = np.asarray(lo, dtype=float)
        self.hi = np.asarray(hi, dtype=float)
        self.goals: list[np.ndarray] = []
        self.competences: list[float] = []
        self.interest = 0.0
        self.split_dim = -1
        self.split_value = np.nan
        self.children: tuple[Region, Region] | None = None

    @property
    def is_leaf(self) -> bool:
        return self.children is None

    def leaf_for(self, u: np.ndarray) -> "Region":
        region = self
        while region.children is not None:
            region = region.children[0] if u[region.split_dim] < region.split_value else region.children[1]
        return region

    def add(self, u: np.ndarray, c: float, window: int) -> None:
        self.goals.append(np.asarray(u, dtype=float))
        self.competences.append(float(c))
        self.interest = progress(self.competences, window)

    def best_cut(self, window: int, candidate_cuts: int) -> tuple[int, float]:
        """(dimension, value) of the best split (see the module docstring)."""
        g = np.asarray(self.goals)
        c = np.asarray(self.competences)
        best, cut = 0.0, None
        qs = np.linspace(0, 1, candidate_cuts + 2)[1:-1]
        for j in range(g.shape[1]):
            for v in np.unique(np.quantile(g[:, j], qs)):
                left = g[:, j] < v
                nl = int(np.count_nonzero(left))
                if nl == 0 or nl == len(g):
                    continue
                s = split_score(nl, len(g) - nl, progress(c[left], window), progress(c[~left], window))
                if s > best:
                    best, cut = s, (j, float(v))
        if cut is None:
            j = int(np.argmax(self.hi - self.lo))
            v = float(np.median(g[:, j]))
            if not (g[:, j] < v).any():
                v = float(0.5 * (self.lo[j] + self.hi[j]))
            cut = (j, v)
        return cut

    def split(self, window: int, candidate_cuts: int) -> tuple["Region", "Region"] | None:
        """Split in two by :meth:`best_cut`; None (and the oldest goals dropped) when all goals coincide."""
        j, v = self.best_cut(window, candidate_cuts)
        side = np.asarray(self.goals)[:, j] < v
        if side.all() or not side.any():
            keep = max(window, len(self.goals) // 2)
            self.goals, self.competences = self.goals[-keep:], self.competences[-keep:]
            return None
        hi_left = self.hi.copy()
        hi_left[j] = v
        lo_right = self.lo.copy()
        lo_right[j] = v
        left, right = Region(self.lo, hi_left), Region(lo_right, self.hi)
        for u, c, is_left in zip(self.goals, self.competences, side.tolist()):
            child = left if is_left else right
            child.goals.append(u)
            child.competences.append(c)
        for child in (left, right):   # what adding the goals one by one leaves: the progress of them all
            child.interest = progress(child.competences, window)
        self.split_dim, self.split_value, self.children = j, v, (left, right)
        self.goals, self.competences = [], []
        return left, right
