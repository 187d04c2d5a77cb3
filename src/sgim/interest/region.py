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

import functools
import math

import numpy as np


def pairwise_sum(x: list[float]) -> float:
    """``float(np.add.reduce(np.array(x)))`` in plain Python, the same bits: numpy's pairwise summation
    (below 8 terms in sequence, up to 128 in 8 interleaved partial sums, above that halves at multiples
    of 8), without numpy's call overhead on a window of a few floats."""
    return _pairwise(x, 0, len(x))


def _pairwise(x: list[float], lo: int, n: int) -> float:
    if n < 8:
        s = 0.0
        for i in range(lo, lo + n):
            s += x[i]
        return s
    if n <= 128:
        r0, r1, r2, r3, r4, r5, r6, r7 = x[lo: lo + 8]
        end = lo + n - n % 8
        for i in range(lo + 8, end, 8):
            r0 += x[i]
            r1 += x[i + 1]
            r2 += x[i + 2]
            r3 += x[i + 3]
            r4 += x[i + 4]
            r5 += x[i + 5]
            r6 += x[i + 6]
            r7 += x[i + 7]
        s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        for i in range(end, lo + n):
            s += x[i]
        return s
    half = n // 2
    half -= half % 8
    return _pairwise(x, lo, half) + _pairwise(x, lo + half, n - half)


@functools.lru_cache(maxsize=None)
def cut_quantiles(candidate_cuts: int) -> tuple[float, ...]:
    """The evenly spaced quantiles of the candidate cuts: ``np.linspace(0, 1, candidate_cuts + 2)[1:-1]``."""
    return tuple(np.linspace(0, 1, candidate_cuts + 2)[1:-1].tolist())


def quantiles(values: list[float], qs: tuple[float, ...]) -> list[float]:
    """``np.quantile(values, qs)`` (method 'linear') in plain Python, the same bits: at the virtual index
    ``i = (n - 1) q`` of the sorted values, ``a + (b - a) t`` with a, b the values around it and
    ``t = i - floor(i)``, or ``b - (b - a)(1 - t)`` when t >= 1/2; the last value from ``i >= n - 1``."""
    x = sorted(values)
    n = len(x)
    out = []
    for q in qs:
        i = (n - 1) * q
        lo = -1 if i >= n - 1 else math.floor(i)
        hi = -1 if lo == -1 else lo + 1
        a, b = x[lo], x[hi]
        t = i - lo
        d = b - a
        out.append(b - d * (1 - t) if t >= 0.5 else a + d * t)
    return out


def progress(competences, window: int) -> float:
    """|mean of the newer half - mean of the older half| of the last ``window`` competences (0 below 2).

    ``competences`` is a list or an array.  Each mean is a :func:`pairwise_sum` over n, the arithmetic
    of ``np.mean`` (the same bits) without its overhead."""
    c = competences[-window:]
    if not isinstance(c, list):
        c = c.tolist()
    n = len(c)
    if n < 2:
        return 0.0
    h = n // 2
    return abs(pairwise_sum(c[h:]) / (n - h) - pairwise_sum(c[:h]) / h)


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
        c = self.competences
        n = len(c)
        best, cut = 0.0, None
        qs = cut_quantiles(candidate_cuts)
        for j in range(g.shape[1]):
            col = g[:, j].tolist()
            for v in sorted(set(quantiles(col, qs))):   # np.unique of np.quantile
                left = [ci for x, ci in zip(col, c) if x < v]
                nl = len(left)
                if nl == 0 or nl == n:
                    continue
                right = [ci for x, ci in zip(col, c) if not x < v]
                s = split_score(nl, n - nl, progress(left, window), progress(right, window))
                if s > best:
                    best, cut = s, (j, v)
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
