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
from ..spaces import ActionSpace, OutcomeSpace
from .models import ACTIONS, ModelSpec, features, local_linear

SPREAD_SAMPLE = 200   # data points sampled to measure a model's typical neighbourhood size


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
            if np.all(np.isfinite(a)):
                self.changed[k][i] = (not np.all(np.isfinite(b))) or float(np.max(np.abs((a - b) / space.range))) > self.tolerance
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

    ``X`` = (S, C) (context, input) are the points of an :class:`NNIndex` whose ids are positions in the data;
    ``Y`` the outputs, ``rows`` the store rows (increasing), ``changed`` whether the output changed there."""

    def __init__(self, spec: ModelSpec, max_data: int) -> None:
        self.spec = spec
        self.max_data = int(max_data)
        self.seen = 0
        self.n = 0
        self.ds = -1      # context dimension, known at the first refresh
        self.index: NNIndex | None = None
        self.rows = np.zeros(0, dtype=np.int64)
        self.changed = np.zeros(0, dtype=bool)
        self._Y = np.zeros((0, 0))
        self.total = 0    # number of data points where the output changed, ever (not only the window)
        self.added = 0    # number of data points ever
        self._spread: tuple[int, float] | None = None
        self._fit: dict[str, np.ndarray] | None = None   # local fits at the data points, see fits()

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
            self.index = NNIndex(S.shape[1] + C.shape[1])
            self._Y = np.zeros((self.index.points.shape[0], Y.shape[1]))
        if not train.any():
            return self
        m = int(train.sum())
        self.total += int(changed.sum())
        self.added += m
        self._append(np.concatenate([S[train], C[train]], axis=1), Y[train], new[train], changed[train])
        keep = np.union1d(np.arange(max(0, self.n - self.max_data), self.n),
                          np.flatnonzero(self.changed)[-self.max_data:])
        if self.n - len(keep) > max(1, self.max_data // 10):
            self._rebuild(keep)
        return self

    def _append(self, X: np.ndarray, Y: np.ndarray, rows: np.ndarray, changed: np.ndarray) -> None:
        m = len(rows)
        self.index.add_many(X, np.arange(self.n, self.n + m))
        if self.n + m > len(self._Y):
            grown = np.zeros((self.index.points.shape[0], self._Y.shape[1]))
            grown[: self.n] = self._Y[: self.n]
            self._Y = grown
        self._Y[self.n: self.n + m] = Y
        self.rows = np.concatenate([self.rows, rows])
        self.changed = np.concatenate([self.changed, changed])
        self.n += m
        if self._fit is not None:
            self._fit = {key: np.concatenate([v, np.zeros((m,) + v.shape[1:], v.dtype)]) for key, v in self._fit.items()}

    def _rebuild(self, keep: np.ndarray) -> None:
        X, Y, rows, changed = self.X[keep], self.Y[keep], self.rows[keep], self.changed[keep]
        self.n = 0
        self.index = NNIndex(X.shape[1], capacity=len(keep))
        self._Y = np.zeros((len(keep), Y.shape[1]))
        self.rows, self.changed = self.rows[:0], self.changed[:0]
        self._fit = None
        self._append(X, Y, rows, changed)

    # ------------------------------------------------------------ reading
    def __len__(self) -> int:
        """Number of data points where the output changed (in the window)."""
        return int(self.changed.sum())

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
    def Y(self) -> np.ndarray:
        return self._Y[: self.n]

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

    # ------------------------------------------------------------ local fits
    def fits(self, pos: np.ndarray, k: int, ridge: float) -> dict[str, np.ndarray]:
        """The local linear fit of the forward model around each data point ``pos`` (m,): its k nearest data
        points (itself included) give ``b`` (m, e) = M(x_n), the Jacobian ``J`` (m, d, e), the local ``noise``
        (root mean square residual, (m,)), ``radius`` (mean distance of the neighbours, (m,)) and ``span`` (the
        largest distance of their inputs c from the point's, (m,): how far its fit reaches in C).  Computed
        for the points that lack one, and kept until :meth:`forget_fits` (the model set forgets them at each
        analysis): "cache fits between analyses"."""
        pos = np.asarray(pos, dtype=np.int64)
        if self._fit is None:
            d, e = self.X.shape[1], self._Y.shape[1]
            self._fit = {"ok": np.zeros(self.n, bool), "b": np.zeros((self.n, e)), "J": np.zeros((self.n, d, e)),
                         "noise": np.zeros(self.n), "radius": np.zeros(self.n), "span": np.zeros(self.n)}
        f = self._fit
        todo = np.unique(pos[~f["ok"][pos]])
        if todo.size:
            X = self.X
            nn = self.neighbours(X[todo], k)
            b, J, noise = local_linear(X, self.Y, X[todo], nn, ridge, residual=True)
            f["b"][todo], f["J"][todo], f["noise"][todo] = b, J, noise
            gap = X[nn] - X[todo][:, None, :]
            f["radius"][todo] = np.linalg.norm(gap, axis=2).mean(axis=1)
            f["span"][todo] = np.linalg.norm(gap[:, :, self.ds:], axis=2).max(axis=1)
            f["ok"][todo] = True
        return {key: v[pos] for key, v in f.items() if key != "ok"}

    def forget_fits(self) -> None:
        self._fit = None

    def predict(self, Q: np.ndarray, k: int, ridge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M(x) for query rows (m, d) by the cached fit of each query's nearest data point x_a,
        ``b_a + J_a^T (x - x_a)``; also the trust distance ``|x - x_a| + radius_a`` (compare with
        :meth:`spread`) and the fit's local noise."""
        Q = np.atleast_2d(Q)
        _, nn = self.index.query(Q, 1)
        a = nn[:, 0]
        f = self.fits(a, k, ridge)
        dx = Q - self.X[a]
        return f["b"] + np.einsum("md,mde->me", dx, f["J"]), np.linalg.norm(dx, axis=1) + f["radius"], f["noise"]
