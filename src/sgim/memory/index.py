"""Exact nearest neighbours over a growing point set.

The points live in one preallocated array that doubles when full.  The
oldest points are held in a ``scipy.spatial.cKDTree``; the newest ones, in a
buffer, are searched by brute force.  The tree is rebuilt over all points
once the buffer exceeds ``max(min_buffer, 2 * sqrt(N))``, so a rebuild
(O(N log N)) happens every O(sqrt N) insertions and a query costs
O(log N + sqrt N): exact answers, never a rebuild per episode.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree


class NNIndex:
    """Exact k-nearest-neighbour index of points in R^dim, each with an integer id."""

    _checkpoint_transient = ("tree", "_last")   # a checkpoint drops the cKDTree (rebuilt by _checkpoint_restore)

    def __init__(self, dim: int, capacity: int = 1024, min_buffer: int = 256) -> None:
        self.dim = int(dim)
        self.points = np.empty((max(1, capacity), self.dim))
        self.ids = np.empty(max(1, capacity), dtype=np.int64)
        self.n = 0
        self.n_tree = 0
        self.tree: cKDTree | None = None
        self.min_buffer = int(min_buffer)
        self._last: tuple | None = None   # (n, query bytes, distance, id) of the last single query's nearest

    def __len__(self) -> int:
        return self.n

    def add(self, point: np.ndarray, id_: int) -> None:
        if self.n == len(self.ids):
            self._grow(2 * len(self.ids))
        self.points[self.n] = point
        self.ids[self.n] = id_
        self.n += 1
        self._maybe_rebuild()

    def add_many(self, points: np.ndarray, ids: np.ndarray, whole: bool = False) -> None:
        """Add the rows of ``points`` (m, dim) with their ``ids`` (m,), in order: the same index as m calls of
        :meth:`add` (the tree over the same first points), built at most once; with ``whole``, the tree is
        built over every point (as :meth:`rebuild` after the adds)."""
        m = len(ids)
        capacity = len(self.ids)
        while self.n + m > capacity:
            capacity *= 2
        if capacity > len(self.ids):
            self._grow(capacity)
        self.points[self.n: self.n + m] = points
        self.ids[self.n: self.n + m] = ids
        n_tree = self.n_tree   # the rebuilds m calls of add would make: the tree ends over the points of the last
        due = self._next_rebuild(n_tree)
        while due <= self.n + m and not whole:
            n_tree, due = due, self._next_rebuild(due)
        self.n += m
        n_tree = self.n if whole else n_tree
        if n_tree != self.n_tree:
            self.n_tree = n_tree
            self._build_tree()

    def _rebuild_due(self, n: int, n_tree: int) -> bool:
        """Whether the tree over ``n_tree`` points is rebuilt once the index holds ``n``: the buffer exceeds
        ``max(min_buffer, 2 sqrt(n))``."""
        return n - n_tree > max(self.min_buffer, 2.0 * math.sqrt(n))

    def _next_rebuild(self, n_tree: int) -> int:
        """The smallest size n at which the tree over ``n_tree`` points is rebuilt: both ``n - n_tree > min_buffer``
        and ``n - 2 sqrt(n) > n_tree`` (that is ``n > (1 + sqrt(n_tree + 1))^2``) hold from a threshold on, so
        the first n is the larger threshold, checked exactly against :meth:`_rebuild_due`."""
        root = 1.0 + math.sqrt(n_tree + 1.0)
        n = max(n_tree + self.min_buffer + 1, int(root * root) + 1)
        while n > n_tree + 1 and self._rebuild_due(n - 1, n_tree):
            n -= 1
        while not self._rebuild_due(n, n_tree):
            n += 1
        return n

    def _maybe_rebuild(self) -> None:
        if self._rebuild_due(self.n, self.n_tree):
            self.n_tree = self.n
            self._build_tree()

    def _build_tree(self) -> None:
        self.tree = cKDTree(self.points[: self.n_tree], balanced_tree=False, compact_nodes=False) if self.n_tree else None

    def rebuild(self) -> None:
        """Build the tree over every point now (no buffer until the next adds): for an index filled at once."""
        self.n_tree = self.n
        self._build_tree()

    def _checkpoint_restore(self) -> None:
        """After a checkpoint is loaded: the same tree over the same first ``n_tree`` points."""
        self._last = None
        self._build_tree()

    def _grow(self, capacity: int) -> None:
        points = np.empty((capacity, self.dim))
        points[: self.n] = self.points[: self.n]
        ids = np.empty(capacity, dtype=np.int64)
        ids[: self.n] = self.ids[: self.n]
        self.points, self.ids = points, ids

    def query(self, x: np.ndarray, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The ``min(k, N)`` nearest points of each query row, nearest first.

        ``x`` is (dim,) or (m, dim); returns ``(distances, ids)`` of shape
        (m, k') (m = 1 for a single query).
        """
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            d, i = self._query_one(x, k)
            return d[None, :], i[None, :]
        k = min(int(k), self.n)
        if k <= 0:
            return np.empty((len(x), 0)), np.empty((len(x), 0), dtype=np.int64)
        if k == 1:
            return self._nearest_rows(x)
        d, i = self._tree_query(x, k)
        if self.n > self.n_tree:
            d, i = self._merge(d, i, self._buffer_distances(x), k)
        return d, self.ids[i]

    def _tree_query(self, x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The tree's ``min(k, n_tree)`` nearest points (distances, positions) of each row of ``x`` (m, dim), nearest
        first; (m, 0) without a tree."""
        m = len(x)
        if self.tree is None:
            return np.empty((m, 0)), np.empty((m, 0), dtype=np.int64)
        kt = min(k, self.n_tree)
        d, i = self.tree.query(x, k=kt)
        return d.reshape(m, kt), i.reshape(m, kt)

    def _merge(self, d: np.ndarray, i: np.ndarray, db: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest of the tree's (distances ``d``, positions ``i``, (m, kt), nearest first) and the buffer's
        (distances ``db``, (m, b)): the first k of a stable sort of the tree's then the buffer's (the tree wins a
        tie).  With kt = k, only the buffer points nearer than some row's k-th tree point are sorted in (any
        other ranks after that row's k tree points)."""
        b = np.arange(self.n_tree, self.n)
        if d.shape[1] == k:
            b = np.flatnonzero((db < d[:, -1:]).any(axis=0))
            if not b.size:
                return d, i
            db, b = db[:, b], self.n_tree + b
        d = np.concatenate([d, db], axis=1)
        i = np.concatenate([i, np.broadcast_to(b, db.shape)], axis=1)
        order = first_k(d, k)
        rows = np.arange(len(d))[:, None]
        return d[rows, order], i[rows, order]

    def nearest(self, x: np.ndarray) -> tuple[float, int]:
        """The nearest point of one query ``x`` (dim,): ``(distance, id)``, ``(inf, -1)`` when empty.

        The same answer as ``query(x, 1)`` (the tree wins a tie with the buffer, and the buffer's
        first point a tie within it), without the merge and the sort of :meth:`query`: the per-episode path."""
        n, nt = self.n, self.n_tree
        best_d, best_i = np.inf, -1
        if nt:
            best_d, best_i = self.tree.query(x)
        if n > nt:
            diff = self.points[nt:n] - x
            d = np.sqrt(np.einsum("bj,bj->b", diff, diff))
            j = int(d.argmin())
            dj = float(d[j])
            if dj < best_d or best_i < 0:
                best_d, best_i = dj, nt + j
        if best_i < 0:
            return np.inf, -1
        return float(best_d), int(self.ids[best_i])

    def nearest_distance(self, x: np.ndarray) -> float:
        """The distance from one query ``x`` (dim,) to its nearest point (inf when empty): :meth:`nearest`'s,
        taken from the last k-nearest query of the same point when the index has not changed since (a
        strategy's own query of the goal, then the learner's competence there before the episode)."""
        last = self._last
        if last is not None and last[0] == self.n and last[1] == x.tobytes():
            return last[2]
        return self.nearest(x)[0]

    def _buffer_distances(self, x: np.ndarray) -> np.ndarray:
        """The (m, b) distances of the m rows of ``x`` to the buffer's b points: ``sqrt(einsum)`` of their
        differences, written one coordinate at a time into the (m, b, dim) array (the same numbers as the
        broadcast ``x[:, None] - buffer[None]``, which costs about 5x more with dim = 2 or 3)."""
        buf = self.points[self.n_tree: self.n]
        diff = np.empty((len(x), len(buf), self.dim))
        for k in range(self.dim):
            np.subtract(x[:, k, None], buf[:, k], out=diff[:, :, k])
        return np.sqrt(np.einsum("mbj,mbj->mb", diff, diff))

    def _nearest_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``query(x, 1)`` of m rows (the stable sort's answer: the tree wins a tie, then the buffer's first point),
        by the buffer's ``argmin`` instead of a merge and a sort."""
        m = len(x)
        best_d, best_i = np.full(m, np.inf), np.full(m, -1, dtype=np.int64)
        if self.tree is not None:
            best_d, best_i = self.tree.query(x)
        if self.n > self.n_tree:
            d = self._buffer_distances(x)
            j = d.argmin(axis=1)
            dj = d[np.arange(m), j]
            take = (dj < best_d) | (best_i < 0)
            best_d, best_i = np.where(take, dj, best_d), np.where(take, self.n_tree + j, best_i)
        return best_d[:, None], self.ids[best_i][:, None]

    def _query_one(self, x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """One query point: the same answer as :meth:`query` (the tree's k nearest, then the buffer points nearer
        than the k-th of them sorted in, the tree winning a tie), on 1-D arrays (the per-episode path)."""
        n, nt = self.n, self.n_tree
        k = min(int(k), n)
        if k <= 0:
            return np.empty(0), np.empty(0, dtype=np.int64)
        if k == 1:
            d1, i1 = self.nearest(x)
            return np.array([d1]), np.array([i1], dtype=np.int64)
        if nt:
            kt = min(k, nt)
            d, i = self.tree.query(x[None, :], k=kt)
            d, i = d.reshape(kt), i.reshape(kt)
        else:
            kt, d, i = 0, np.empty(0), np.empty(0, dtype=np.int64)
        if n > nt:
            diff = self.points[nt:n] - x
            db = np.sqrt(np.einsum("bj,bj->b", diff, diff))
            b = np.flatnonzero(db < d[-1]) if kt == k else np.arange(n - nt)   # with fewer than k in the tree: all
            if b.size:
                d, i = np.concatenate((d, db[b])), np.concatenate((i, nt + b))
                order = first_k(d[None, :], k)[0]
                d, i = d[order], i[order]
        ids = self.ids[i]
        self._last = (n, x.tobytes(), float(d[0]), int(ids[0]))
        return d, ids


def first_k(d: np.ndarray, k: int) -> np.ndarray:
    """The columns of the k smallest entries of each row of ``d``, in the order of a stable sort (by value, then
    column): ``argsort(d, kind="stable")[:, :k]``.  Large rows are first cut to their k smallest by a partition
    (a stable sort of a few hundred columns costs about 4x more): the entries below the k-th value, then the
    first columns equal to it."""
    m, n = d.shape
    if m * n < 2048 or k >= n:
        return np.argsort(d, axis=1, kind="stable")[:, :k]
    kth = np.partition(d, k - 1, axis=1)[:, k - 1: k]
    less = d < kth
    tie = d == kth
    keep = less | (tie & (np.cumsum(tie, axis=1) <= k - np.count_nonzero(less, axis=1)[:, None]))
    cols = np.nonzero(keep)[1].reshape(m, k)                   # increasing column in each row
    rows = np.arange(m)[:, None]
    return cols[rows, np.argsort(d[rows, cols], axis=1, kind="stable")]
