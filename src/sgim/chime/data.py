"""CHIME's data: one row per executed primitive (a transition), and each model's data drawn from them.

A CHIME model is a one-step model ("what one primitive does"), so its data
are the primitives of every episode with what the robot observed around
each of them: the value of every observable space before and after it, the
context observed at the episode's reset, and the primitive itself.  An
episode of n primitives executed step by step (see
:mod:`sgim.chime.planning`) gives n rows.

Per row and observable space k the store keeps whether k *changed* during
the primitive: its value after is finite and either its value before was
not (an event such as a first sound) or some coordinate moved by more than
``tolerance`` in the space normalised to the unit box,

    changed_k = finite(w_after) and (not finite(w_before) or max |u(w_after) - u(w_before)| > tolerance).

Columns are preallocated numpy arrays that double when full.

Data of a model (:class:`ModelData`): the transitions where its input space
changed (a primitive input always "changes") and every feature is finite;
of these the newest ``max_data``, and the newest ``max_data`` where its
output changed (so rare changes, pushes or grasps, are not crowded out).
The model learns from all of them, also those where its output did not
move, so it knows where nothing happens (a push only where the robot meets
the object), and is scored where the output changed.  The data grow by the
rows of each finished episode; points that left the window are removed
once they are a tenth of ``max_data``.  Neighbours are searched in the
features x = (s, c) with the memory's exact index
(:class:`~sgim.memory.index.NNIndex`).
"""

from __future__ import annotations

import numpy as np

from ..memory.index import NNIndex
from ..spaces import ActionSpace, OutcomeSpace, norms
from .models import ACTIONS, ModelSpec, beside, features, local_linear

SPREAD_SAMPLE = 200   # data points sampled to measure a model's typical neighbourhood size
FITS = ("at", "b", "J", "noise", "radius", "span")   # the columns of the local-fit cache (see ModelData.fits)


class Transitions:
    """Growing columns of transitions (see the module docstring)."""

    def __init__(self, spaces: dict[str, OutcomeSpace], contexts: dict[str, OutcomeSpace], action_space: ActionSpace,
                 tolerance: float, capacity: int = 1024) -> None:
        self.spaces = dict(spaces)
        self.contexts = dict(contexts)
        self.action_space = action_space
        self.tolerance = float(tolerance)
        self.n = 0
        cap = max(1, capacity)
        self.episode = np.full(cap, -1, dtype=np.int64)
        self.action = np.zeros((cap, action_space.dim))
        self.before = {k: np.full((cap, s.dim), np.nan) for k, s in spaces.items()}
        self.after = {k: np.full((cap, s.dim), np.nan) for k, s in spaces.items()}
        self.changed = {k: np.zeros(cap, dtype=bool) for k in spaces}
        self.context = {k: np.full((cap, s.dim), np.nan) for k, s in contexts.items()}

    def __len__(self) -> int:
        return self.n

    def _grow(self) -> None:
        cap = 2 * len(self.episode)

        def grown(a, fill):
            b = np.full((cap,) + a.shape[1:], fill, dtype=a.dtype)
            b[: self.n] = a[: self.n]
            return b

        self.episode = grown(self.episode, -1)
        self.action = grown(self.action, 0.0)
        for table in (self.before, self.after, self.context):
            for k in table:
                table[k] = grown(table[k], np.nan)
        for k in self.changed:
            self.changed[k] = grown(self.changed[k], False)

    def add(self, episode: int, action: np.ndarray, before: dict, after: dict, context: dict) -> int:
        """Record one primitive; returns its row."""
        if self.n == len(self.episode):
            self._grow()
        i = self.n
        self.episode[i] = episode
        self.action[i] = action
        for k, space in self.spaces.items():
            b, a = np.asarray(before[k], float), np.asarray(after[k], float)
            self.before[k][i] = b
            self.after[k][i] = a
            if np.isfinite(a).all():
                self.changed[k][i] = (not np.isfinite(b).all()) or float(np.abs((a - b) / space.range).max()) > self.tolerance
        for k in self.contexts:
            if k in context:
                self.context[k][i] = context[k]
        self.n += 1
        return i

    def rows_of_episode(self, episode: int) -> np.ndarray:
        """The rows recorded during ``episode`` (the newest rows, so a backward scan)."""
        j = self.n
        while j > 0 and self.episode[j - 1] == episode:
            j -= 1
        return np.arange(j, self.n)


class ModelData:
    """The data of one model, kept up to date from the store (see the module docstring).

    Two :class:`NNIndex` over the data points (ids: positions in the data): ``index`` over the forward model's
    inputs x = (s, c) (context, input), ``outputs`` over (s, y) (context, output), where the inverse looks for
    data like the goal (built at its first use).  ``rows``: their store rows (increasing); ``changed``: whether the output changed.
    Columns are preallocated and double when full."""

    def __init__(self, spec: ModelSpec, max_data: int) -> None:
        self.spec = spec
        self.max_data = int(max_data)
        self.seen = 0
        self.n = 0
        self.ds = -1      # context dimension, known at the first refresh
        self.index: NNIndex | None = None
        self.outputs: NNIndex | None = None
        self.lo = self.hi = None   # the range of the inputs c in the data
        self.total = 0    # number of data points where the output changed, ever (not only the window)
        self.added = 0    # number of data points ever
        self._spread: tuple[int, float] | None = None
        self._cols: dict[str, np.ndarray] = {}   # rows, changed, their running count, the local fits (see fits())

    # ------------------------------------------------------------ growing
    def refresh(self, store: Transitions) -> "ModelData":
        """Add the store's rows since the last refresh, then trim the window (see the module docstring)."""
        if self.seen == store.n:
            return self
        new = np.arange(self.seen, store.n)
        self.seen = store.n
        if self.spec.input != ACTIONS:
            new = new[store.changed[self.spec.input][new]]
        S, C, Y, train, changed = features(store, self.spec, new)
        if self.index is None:
            self.ds = S.shape[1]
            self._empty(S.shape[1] + C.shape[1], Y.shape[1], 1024)
        if not train.any():
            return self
        m = int(train.sum())
        self.total += int(changed.sum())
        self.added += m
        if self.n == 0 and m > self.max_data + max(1, self.max_data // 10):   # a first fill: what the trim keeps
            pos = np.flatnonzero(train)
            keep = np.union1d(pos[-self.max_data:], np.flatnonzero(changed)[-self.max_data:])
            train = np.zeros_like(train)
            train[keep] = True
        self._append(np.concatenate([S[train], C[train]], axis=1), Y[train], new[train], changed[train])
        recent = self.n - self.max_data                    # the points before this one are not the newest
        if recent > max(1, self.max_data // 10):
            count = self._cols["count"]
            old = max(0, min(self.max_data, int(count[self.n])) - int(count[self.n] - count[recent]))
            if recent - old > max(1, self.max_data // 10):     # older points kept: changed, among the last max_data such
                kept = np.flatnonzero(self.changed)[-self.max_data:]
                self._rebuild(np.concatenate([kept[kept < recent], np.arange(recent, self.n)]))
        return self

    def _empty(self, dx: int, dy: int, capacity: int) -> None:
        self.n = 0
        self.index, self.outputs = NNIndex(dx, capacity=capacity), None
        self.lo = self.hi = None
        self._cols = {"Y": np.zeros((capacity, dy)), "rows": np.zeros(capacity, np.int64), "changed": np.zeros(capacity, bool),
                      "count": np.zeros(capacity + 1, np.int64), "at": np.zeros(capacity, np.int64),
                      "b": np.zeros((capacity, dy)), "J": np.zeros((capacity, dx, dy)), "noise": np.zeros(capacity),
                      "radius": np.zeros(capacity), "span": np.zeros(capacity)}

    def _append(self, X: np.ndarray, Y: np.ndarray, rows: np.ndarray, changed: np.ndarray) -> None:
        m, n = len(rows), self.n
        ids = np.arange(n, n + m)
        self._index_add(self.index, X, ids)
        if self.outputs is not None:
            self._index_add(self.outputs, np.concatenate([X[:, : self.ds], Y], axis=1), ids)
        C = X[:, self.ds:]
        self.lo = C.min(axis=0) if self.lo is None else np.minimum(self.lo, C.min(axis=0))
        self.hi = C.max(axis=0) if self.hi is None else np.maximum(self.hi, C.max(axis=0))
        cols = self._cols
        if n + m > len(cols["rows"]):
            cap = len(cols["rows"])
            while cap < n + m:
                cap *= 2
            for key, v in cols.items():
                grown = np.zeros((cap + (key == "count"),) + v.shape[1:], v.dtype)
                grown[: len(v)] = v
                cols[key] = grown
        cols["Y"][n: n + m] = Y
        cols["rows"][n: n + m] = rows
        cols["changed"][n: n + m] = changed
        cols["count"][n + 1: n + m + 1] = cols["count"][n] + np.cumsum(changed)
        self.n += m

    def settle(self) -> None:
        """Build the neighbour index's tree over every point (before an analysis queries all the test rows)."""
        if self.index is not None and self.index.n > self.index.n_tree:
            self.index.rebuild()

    @staticmethod
    def _index_add(index: NNIndex, points: np.ndarray, ids: np.ndarray) -> None:
        index.add_many(points, ids, whole=len(ids) > index.min_buffer)   # filled at once: one tree over all

    def _rebuild(self, keep: np.ndarray) -> None:
        X, Y, rows, changed = self.X[keep], self.Y[keep], self.rows[keep], self.changed[keep]
        self._empty(X.shape[1], Y.shape[1], len(keep))
        self._append(X, Y, rows, changed)

    # ------------------------------------------------------------ reading
    def __len__(self) -> int:
        """Number of data points where the output changed (in the window): the running count's last."""
        return int(self._cols["count"][self.n]) if self._cols else 0

    @property
    def X(self) -> np.ndarray:
        """Inputs of the forward model: (context, input) side by side, (n, ds + dc)."""
        return self.index.points[: self.n] if self.index is not None else np.zeros((0, 0))

    @property
    def S(self) -> np.ndarray:
        return self.X[:, : self.ds]

    @property
    def C(self) -> np.ndarray:
        return self.X[:, self.ds:]

    @property
    def rows(self) -> np.ndarray:
        """The store row of each data point (increasing), (n,)."""
        return self._cols["rows"][: self.n] if self._cols else np.zeros(0, np.int64)

    @property
    def changed(self) -> np.ndarray:
        """Whether the output changed at each data point, (n,)."""
        return self._cols["changed"][: self.n] if self._cols else np.zeros(0, bool)

    @property
    def Y(self) -> np.ndarray:
        """Outputs of the forward model, (n, e)."""
        return self._cols["Y"][: self.n] if self._cols else np.zeros((0, 0))

    def like(self, s: np.ndarray, targets: np.ndarray, m: int) -> np.ndarray:
        """Positions (len(targets), m') of the m data points nearest (s, t) in (context, output) for each
        target output t (nearest first)."""
        if self.outputs is None:                  # built at the first use (the planner's, not a candidate's)
            self.outputs = NNIndex(self.ds + self.Y.shape[1], capacity=len(self._cols["rows"]))
            self._index_add(self.outputs, np.concatenate([self.S, self.Y], axis=1), np.arange(self.n))
        return self.outputs.query(beside(s, targets), m)[1]

    def positions(self, rows: np.ndarray) -> np.ndarray:
        """Position in the data of each store row, -1 where the row is not a data point."""
        rows = np.asarray(rows, dtype=np.int64)
        j = np.searchsorted(self.rows, rows)
        hit = (j < self.n) & (self.rows[np.minimum(j, max(self.n - 1, 0))] == rows) if self.n else np.zeros(len(rows), bool)
        return np.where(hit, j, -1)

    def neighbours(self, Q: np.ndarray, k: int, exclude: np.ndarray | None = None) -> np.ndarray:
        """Positions (m, k') of the k nearest data points of each query row, nearest first (exact); with
        ``exclude`` (one store row per query) a query's own row is skipped."""
        Q = np.atleast_2d(Q)
        kq = min(int(k) + (exclude is not None), self.n)
        if kq <= 0:
            return np.zeros((len(Q), 0), dtype=np.int64)
        _, nn = self.index.query(Q, kq)
        if exclude is None:
            return nn
        own = nn == self.positions(exclude)[:, None]
        order = np.argsort(own, axis=1, kind="stable")[:, : kq - 1]
        return np.take_along_axis(nn, order, axis=1)

    def spread(self, k: int) -> float:
        """Typical neighbourhood size of the data: the median, over up to ``SPREAD_SAMPLE`` evenly spaced data
        points, of the mean distance to their k nearest other data points (measured again once a tenth of the
        data is new)."""
        n = self.n
        if self._spread is None or self.added > self._spread[0] + 0.1 * n:
            idx = np.unique(np.linspace(0, n - 1, min(n, SPREAD_SAMPLE)).round().astype(int))
            X = self.X
            nn = self.neighbours(X[idx], k, exclude=self.rows[idx])
            d = np.linalg.norm(X[nn] - X[idx][:, None, :], axis=2).mean(axis=1) if nn.shape[1] else [0.0]
            self._spread = (self.added, float(np.median(d)))
        return self._spread[1]

    # ------------------------------------------------------------ what queries fill
    def query_caches(self) -> tuple:
        """What the queries fill lazily: the local fits (a copy), the spread and the outputs index."""
        return {k: self._cols[k].copy() for k in FITS if k in self._cols}, self._spread, self.outputs

    def restore_query_caches(self, saved: tuple) -> None:
        """Put back what :meth:`query_caches` gave (no point was added since)."""
        fits, self._spread, self.outputs = saved
        self._cols.update(fits)

    # ------------------------------------------------------------ local fits
    def fits(self, pos: np.ndarray, k: int, ridge: float) -> dict[str, np.ndarray]:
        """The local linear fit of the forward model around each data point ``pos`` (m,): its k nearest data
        points (itself included) give ``b`` (m, e) = M(x_n), the Jacobian ``J`` (m, d, e), the local ``noise``
        (root mean square residual, (m,)), ``radius`` (mean distance of the neighbours, (m,)) and ``span`` (the
        largest distance of their inputs c from the point's, (m,): how far its fit reaches in C).  Computed
        for the points that lack one, and kept until the data have grown by a tenth since (or are trimmed):
        the fits are cached, not recomputed at every query."""
        pos = np.asarray(pos, dtype=np.int64)
        f = self._cols
        stale = 10 * f["at"][pos] < 9 * self.n        # never fitted (at = 0), or fitted before the last tenth came
        if stale.any():
            todo = np.unique(pos[stale])
            X = self.X
            at = X[todo]
            nn = self.neighbours(at, k)
            gap = X[nn] - at[:, None, :]
            f["b"][todo], f["J"][todo], f["noise"][todo] = local_linear(gap, self.Y[nn], ridge, residual=True)
            f["radius"][todo] = norms(gap, 2).mean(axis=1)
            f["span"][todo] = norms(gap[:, :, self.ds:], 2).max(axis=1)
            f["at"][todo] = self.n
        return {key: f[key][pos] for key in ("b", "J", "noise", "radius", "span")}

    def predict(self, Q: np.ndarray, k: int, ridge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M(x) for query rows (m, d) by the cached fit of each query's nearest data point x_a,
        ``b_a + J_a^T (x - x_a)``; also the trust distance ``sqrt(|x - x_a|^2 + radius_a^2)`` (about the mean
        distance from x to x_a's neighbours; compare with :meth:`spread`) and the fit's local noise."""
        Q = np.atleast_2d(Q)
        _, nn = self.index.query(Q, 1)
        a = nn[:, 0]
        f = self.fits(a, k, ridge)
        dx = Q - self.X[a]
        reach = np.sqrt((dx * dx).sum(axis=1) + f["radius"] ** 2)
        return f["b"] + np.einsum("md,mde->me", dx, f["J"]), reach, f["noise"]
