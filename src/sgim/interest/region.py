"""Regions of a task's outcome space and the progress of each strategy in them (SGIM-ACTS interest map).

A region is a box of a task's normalised outcome space.  It holds, in time
order, the points of the episodes that aimed at it or reached it (goals
w_g and reached outcomes w_r, Alg. 1 lines 4 and 6), each with the strategy
of its episode, its competence and its progress sample ``p``: how much the
episode raised the learner's competence at that point (see
:mod:`sgim.interest.interest_map`).  The interest of strategy sigma in the
region is the mean progress of sigma's last ``window`` points there:

    interest(R, sigma) = | mean of p over sigma's last `window` points in R |

A region holding more than ``split_threshold`` points splits in two by the
cut (dimension j, value v) that maximises

    score(j, v) = n_left * n_right * | progress_left - progress_right |

(progress of a side: the mean p of its last ``window`` points, all
strategies together) over ``candidate_cuts`` quantiles of the points per
dimension; when no cut separates progress (all scores 0) it halves its
longest side at the median.
"""

from __future__ import annotations

import numpy as np


def progress_sample(competence: float, before: float) -> float:
    """How much an episode raised the learner's competence at a point: ``max(0, competence - before)``, the
    learner keeping its best means (its competence there after the episode is the larger of the two)."""
    return competence - before if competence > before else 0.0


def window_progress(samples: list[float], window: int) -> float:
    """|mean of the last ``window`` progress samples| (0 when there are none)."""
    w = samples[-window:]
    return abs(sum(w) / len(w)) if w else 0.0


def split_score(n_left: int, n_right: int, progress_left: float, progress_right: float) -> float:
    """Cut quality: both sides' sizes times their progress difference."""
    return float(n_left * n_right * abs(progress_left - progress_right))


class Region:
    """A box [lo, hi] of the unit cube with its points, their strategies, competences and progress samples
    (time-ordered rows of one array: point coordinates, strategy, competence, sample), and per strategy the
    interest of its last ``window`` points.  A region that split holds none of these (None): its children do."""

    __slots__ = ("lo", "hi", "volume", "rows", "n", "n_strategies", "recent", "counts", "interest", "split_dim",
                 "split_value", "children", "slot")

    def __init__(self, lo: np.ndarray, hi: np.ndarray, n_strategies: int) -> None:
        self.lo = np.asarray(lo, dtype=float)
        self.hi = np.asarray(hi, dtype=float)
        self.volume = float(np.prod(self.hi - self.lo))
        self.rows = np.zeros((8, self.lo.size + 3))
        self.n = 0
        self.n_strategies = int(n_strategies)
        self.recent = np.zeros((n_strategies, 0))   # per strategy its last `window` samples, oldest first ...
        self.counts = [0] * n_strategies               # ... in its first counts[s] columns
        self.interest = [0.0] * n_strategies
        self.split_dim = -1
        self.split_value = np.nan
        self.children: tuple[Region, Region] | None = None
        self.slot = -1   # the interest map's first selection weight of this region (see InterestMap)

    @property
    def points(self) -> np.ndarray:
        return self.rows[: self.n, : self.lo.size]

    @property
    def strategies(self) -> np.ndarray:
        return self.rows[: self.n, self.lo.size].astype(int)

    @property
    def competences(self) -> np.ndarray:
        return self.rows[: self.n, self.lo.size + 1]

    @property
    def samples(self) -> np.ndarray:
        return self.rows[: self.n, self.lo.size + 2]

    @property
    def is_leaf(self) -> bool:
        return self.children is None

    def leaf_for(self, u) -> "Region":
        region = self
        while region.children is not None:
            region = region.children[0] if u[region.split_dim] < region.split_value else region.children[1]
        return region

    def add(self, u: np.ndarray, strategy: int, competence: float, sample: float, window: int) -> None:
        """Record a point of ``strategy`` and update that strategy's interest."""
        if self.n == len(self.rows):
            self.rows = np.concatenate([self.rows, np.zeros_like(self.rows)])
        row = self.rows[self.n]
        d = self.lo.size
        row[:d] = u
        row[d], row[d + 1], row[d + 2] = strategy, competence, sample
        self.n += 1
        self._push(strategy, sample, window)

    def _push(self, strategy: int, sample: float, window: int) -> None:
        """Append to the strategy's last ``window`` samples and update its interest (the mean, summed in order)."""
        recent = self.recent
        if recent.shape[1] != window:
            recent = self.recent = np.zeros((self.n_strategies, window))
        c = self.counts[strategy]
        row = recent[strategy]
        if c < window:
            row[c] = sample
            c = self.counts[strategy] = c + 1
        else:
            row[:-1] = row[1:]
            row[-1] = sample
        self.interest[strategy] = abs(sum(row[:c].tolist()) / c)

    def rebuild(self, window: int) -> None:
        """Each strategy's recent samples and interest from the rows: what adding them one by one leaves (its
        last ``window`` samples, oldest first, and their mean summed in that order)."""
        d = self.lo.size
        self.recent = np.zeros((self.n_strategies, window))
        self.counts = [0] * self.n_strategies
        self.interest = [0.0] * self.n_strategies
        strategies, samples = self.rows[: self.n, d], self.rows[: self.n, d + 2]
        for s in np.unique(strategies).astype(int).tolist():
            last = samples[strategies == s][-window:].tolist()
            c = self.counts[s] = len(last)
            self.recent[s, :c] = last
            self.interest[s] = abs(sum(last) / c)

    def best_cut(self, window: int, candidate_cuts: int) -> tuple[int, float]:
        """(dimension, value) of the best split (see the module docstring).  Every candidate cut of every
        dimension at once, each dimension's cuts in ascending order (a repeated quantile scores as its first
        copy, so the first best is the cut np.unique would give): the last ``window`` points of a side are
        those whose rank from the end among the side's points is below ``window``; the first best cut in
        (dimension, value) order wins."""
        g = self.points
        p = self.samples
        n = len(p)
        values = np.sort(np.quantile(g, np.linspace(0, 1, candidate_cuts + 2)[1:-1], axis=0).T, axis=1)  # (dims, cuts)
        left = np.less(g.T[:, None, :], values[:, :, None], order="C")   # (dims, cuts, n); rows contiguous, so
        # every sum below over a row is numpy's pairwise sum of that row, as for one dimension's (cuts, n)
        nl = left.sum(axis=2)
        sides = []
        for side in (left, ~left):
            recent = side & (np.cumsum(side[..., ::-1], axis=2)[..., ::-1] <= window)
            sides.append(np.abs((recent * p).sum(axis=2) / np.maximum(recent.sum(axis=2), 1)))
        scores = np.where((nl > 0) & (nl < n), nl * (n - nl) * np.abs(sides[0] - sides[1]), 0.0)
        j, i = divmod(int(np.argmax(scores)), scores.shape[1])
        cut = (j, float(values[j, i])) if scores[j, i] > 0.0 else None
        if cut is None:
            j = int(np.argmax(self.hi - self.lo))
            v = float(np.median(g[:, j]))
            if not (g[:, j] < v).any():
                v = float(0.5 * (self.lo[j] + self.hi[j]))
            cut = (j, v)
        return cut

    def split(self, window: int, candidate_cuts: int) -> tuple["Region", "Region"] | None:
        """Split in two by :meth:`best_cut`, each child with its side's points in time order; None (and the
        oldest points dropped) when all points coincide."""
        j, v = self.best_cut(window, candidate_cuts)
        side = self.points[:, j] < v
        if side.all() or not side.any():
            keep = max(window, self.n // 2)
            self.rows = self.rows[self.n - min(keep, self.n): self.n].copy()
            self.n = len(self.rows)
            return None
        hi_left = self.hi.copy()
        hi_left[j] = v
        lo_right = self.lo.copy()
        lo_right[j] = v
        k = len(self.interest)
        left, right = Region(self.lo, hi_left, k), Region(lo_right, self.hi, k)
        for child, mine in ((left, side), (right, ~side)):
            child.rows = self.rows[: self.n][mine]
            child.n = len(child.rows)
            child.rebuild(window)
        self.split_dim, self.split_value, self.children = j, v, (left, right)
        self.n = 0   # an inner region holds nothing: its points are its children's (and a checkpoint is smaller)
        self.rows = self.recent = self.counts = self.interest = None
        return left, right
