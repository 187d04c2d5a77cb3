"""CHIME models M_T : (S_T, C_i) -> Omega_j and their local regression (paper section 3.2).

A model is a triple (input C_i, output Omega_j, context S_T), as in the
CHIME author's public code, plus its *form*:

* input: ``"actions"`` (the primitive a, in A) or an observable space;
* output: an observable space;
* context: zero or more context spaces: a space the environment returns at
  reset (``cylinder1_radius``) or the value of an observable at the start of
  the primitive (``<space>@start``, e.g. ``cylinder1_rel@start``);
* form: *change* (``relative``): the model maps the change of its input
  space during the primitive to the change of its output,
  ``delta u_j = M(s, delta u_i)`` (a primitive input is the primitive itself);
  or *value* (absolute): ``u_j(after) = M(s, u_i(after))``.  Outcomes,
  changes and contexts are in their spaces normalised to the unit box
  (a change by the space's range).

Data of a model: the transitions (one per primitive, :mod:`sgim.chime.data`)
where its input space changed (a primitive input always "changes") and
every feature is finite: the newest ``max_data`` of them, and older ones
where its output changed up to ``max_data`` such points (so rare changes,
pushes or grasps, are not crowded out).  The model learns
from all of them, also those where its output did not move, so it knows
where nothing happens (a push only where the robot meets the object), and is
scored where the output changed.

Forward model M (local linear regression over nearest neighbours): for a
query x = (s, c), the k nearest data points x_n (Euclidean, normalised
units) give a ridge fit y ~ b + J^T (x_n - x) (ridge ``lambda`` on J only),
and M(x) = b, with Jacobian J.

Competence of a model (the CHIME author's formula), from the mean
normalised forward error e over its last ``window`` data points, each
predicted from the others (leave-one-out):

    e = mean_n || M_{-n}(x_n) - y_n ||,     competence = max(0, min(1, (1 - e^2) / exp(slope * e)))

(slope 20: e = 0.035 gives 0.5, e = 0.06 gives 0.3.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ACTIONS = "actions"
START = "@start"


def start_name(space: str) -> str:
    """The context name of an observable's value at the start of the primitive."""
    return space + START


@dataclass(frozen=True)
class ModelSpec:
    """What a model maps: input, output, context spaces and form (see the module docstring)."""

    input: str
    output: str
    context: tuple[str, ...] = ()
    relative: bool = True

    def label(self) -> str:
        ctx = f" | {', '.join(self.context)}" if self.context else ""
        return f"{self.output} <- {self.input}{ctx}" + (" (change)" if self.relative else " (value)")

    def with_context(self, name: str) -> "ModelSpec":
        return ModelSpec(self.input, self.output, tuple(sorted(self.context + (name,))), self.relative)

    def as_dict(self) -> dict:
        return {"inputs": [self.input], "output": self.output, "context": list(self.context),
                "form": "change" if self.relative else "value"}


def model_competence(e, slope: float = 20.0):
    """max(0, min(1, (1 - e^2) / exp(slope * e))) of the normalised forward error e."""
    e = np.asarray(e, dtype=float)
    return np.clip((1.0 - e * e) / np.exp(slope * e), 0.0, 1.0)


# ------------------------------------------------------------------ features
def _unit(store, name: str, rows: np.ndarray) -> np.ndarray:
    """Context ``name`` at ``rows``, normalised: an env context space or ``<space>@start``."""
    if name.endswith(START) and name[: -len(START)] in store.spaces:
        k = name[: -len(START)]
        return store.spaces[k].normalise(store.before[k][rows])
    return store.contexts[name].normalise(store.context[name][rows])


def features(store, spec: ModelSpec, rows: np.ndarray):
    """(S, C, Y, train, changed) of ``spec`` at ``rows``: normalised context, input and output, which rows the
    model learns from and at which of them the output changed (see the module docstring)."""
    rows = np.asarray(rows, dtype=np.int64)
    S = (np.concatenate([_unit(store, c, rows) for c in spec.context], axis=1) if spec.context
         else np.zeros((len(rows), 0)))
    out = store.spaces[spec.output]
    train = np.ones(len(rows), dtype=bool)
    if spec.relative:
        Y = (store.after[spec.output][rows] - store.before[spec.output][rows]) / out.range
    else:
        Y = out.normalise(store.after[spec.output][rows])
    if spec.input == ACTIONS:
        C = store.action_space.normalise(store.action[rows])
    else:
        sp = store.spaces[spec.input]
        train &= store.changed[spec.input][rows]
        if spec.relative:
            C = (store.after[spec.input][rows] - store.before[spec.input][rows]) / sp.range
        else:
            C = sp.normalise(store.after[spec.input][rows])
    changed = store.changed[spec.output][rows]
    train &= np.isfinite(S).all(axis=1) & np.isfinite(C).all(axis=1) & np.isfinite(Y).all(axis=1)
    return S, C, Y, train, train & changed


class ModelData:
    """The data of one model, kept up to date incrementally from the store (see the module docstring)."""

    def __init__(self, spec: ModelSpec, max_data: int) -> None:
        self.spec = spec
        self.max_data = int(max_data)
        self.seen = 0
        self.rows = np.zeros(0, dtype=np.int64)
        self.S = self.C = self.Y = None
        self.changed = np.zeros(0, dtype=bool)
        self._X = None
        self.total = 0   # number of data points where the output changed, ever (not only the window)
        self.added = 0   # number of data points ever

    def refresh(self, store) -> "ModelData":
        if self.seen == store.n:
            return self
        new = np.arange(self.seen, store.n)
        S, C, Y, train, changed = features(store, self.spec, new)
        self.seen = store.n
        if self.S is None:
            self.S, self.C, self.Y = S[:0], C[:0], Y[:0]
        if train.any():
            self.total += int(changed.sum())
            self.added += int(train.sum())
            flags = np.concatenate([self.changed, changed[train]])
            recent = np.arange(max(0, len(flags) - self.max_data), len(flags))
            keep = np.union1d(recent, np.flatnonzero(flags)[-self.max_data:])
            self.rows = np.concatenate([self.rows, new[train]])[keep]
            self.S = np.concatenate([self.S, S[train]])[keep]
            self.C = np.concatenate([self.C, C[train]])[keep]
            self.Y = np.concatenate([self.Y, Y[train]])[keep]
            self.changed = flags[keep]
            self._X = None
        return self

    def __len__(self) -> int:
        """Number of data points where the output changed (in the window)."""
        return int(self.changed.sum())

    def spread(self, k: int, sample: int = 200) -> float:
        """Typical neighbourhood size of the data: the median, over up to ``sample`` evenly spaced data points,
        of the mean distance to their k nearest other data points (recomputed once a tenth of the data is new)."""
        n = len(self.rows)
        if getattr(self, "_spread", None) is None or self.added > self._spread[0] + 0.1 * self._spread[2]:
            idx = np.unique(np.linspace(0, n - 1, min(n, sample)).round().astype(int))
            nn = self.neighbours(self.X[idx], k, exclude=self.rows[idx])
            d = np.linalg.norm(self.X[nn] - self.X[idx][:, None, :], axis=2).mean(axis=1) if nn.shape[1] else [0.0]
            self._spread = (self.added, float(np.median(d)), n)
        return self._spread[1]

    _checkpoint_transient = ("_kdtree",)   # rebuilt after a load from the points it was built on: the same tree

    def neighbours(self, Q: np.ndarray, k: int, exclude: np.ndarray | None = None) -> np.ndarray:
        """Positions (m, k') in the data of the k nearest points of each query row, nearest first (exact); with
        ``exclude`` (one store row per query) a query's own row is skipped.

        As the memory's index: a k-d tree over the data at its last build plus a brute-force search of the
        rows added since; rows that left the window are skipped; rebuilt once the new rows exceed
        ``max(256, 2 sqrt(N))`` or a tenth of the tree's rows left the window."""
        n = len(self.rows)
        Q = np.atleast_2d(Q)
        if n < 512:
            return nearest(self.X, Q, k, self.rows, exclude)
        tree = getattr(self, "_tree", None)   # (points, rows) of the last build
        if tree is not None:
            t_rows = tree[1]
            fresh = n - int(np.searchsorted(self.rows, t_rows[-1], side="right"))
            gone = int(np.searchsorted(t_rows, self.rows[0]))
            if fresh > max(256, 2 * np.sqrt(n)) or gone > len(t_rows) // 10:
                tree = None
        if tree is None:
            tree = self._tree = (self.X, self.rows.copy())
            self._kdtree = None
            fresh, gone = 0, 0
        t_rows = tree[1]
        t = getattr(self, "_kdtree", None)
        if t is None:
            from scipy.spatial import cKDTree

            t = self._kdtree = cKDTree(tree[0])
        kt = min(len(t_rows), k + gone + (1 if exclude is not None else 0))
        d_t, i_t = t.query(Q, k=kt)
        d_t, i_t = d_t.reshape(len(Q), kt), i_t.reshape(len(Q), kt)
        pos_t = np.searchsorted(self.rows, t_rows[i_t])
        valid = (pos_t < n) & (self.rows[np.minimum(pos_t, n - 1)] == t_rows[i_t])
        d_t = np.where(valid, d_t, np.inf)
        pos_t = np.minimum(pos_t, n - 1)
        if fresh:
            B = self.X[n - fresh:]
            d_b = np.sqrt(np.maximum((Q * Q).sum(1)[:, None] + (B * B).sum(1)[None] - 2 * Q @ B.T, 0.0))
            d_all = np.concatenate([d_t, d_b], axis=1)
            p_all = np.concatenate([pos_t, np.broadcast_to(np.arange(n - fresh, n), d_b.shape)], axis=1)
        else:
            d_all, p_all = d_t, pos_t
        if exclude is not None:
            d_all = np.where(self.rows[p_all] == np.asarray(exclude)[:, None], np.inf, d_all)
        kk = min(k, d_all.shape[1])
        order = np.argsort(d_all, axis=1, kind="stable")[:, :kk]
        out = np.take_along_axis(p_all, order, axis=1)
        ok = np.isfinite(np.take_along_axis(d_all, order, axis=1))
        return out if ok.all() else np.where(ok, out, out[:, :1])

    def _checkpoint_restore(self) -> None:
        self._kdtree = None

    @property
    def X(self) -> np.ndarray:
        """Inputs of the forward model: (context, input) side by side."""
        if getattr(self, "_X", None) is None:
            self._X = np.concatenate([self.S, self.C], axis=1)
        return self._X


# ------------------------------------------------------------ local regression
def nearest(X: np.ndarray, Q: np.ndarray, k: int, rows: np.ndarray | None = None,
            exclude: np.ndarray | None = None) -> np.ndarray:
    """Indices (m, k') into X of the k nearest rows of each query (brute force, exact); with ``rows`` (the
    store rows of X, increasing) and ``exclude`` (one store row per query), a query's own row is skipped."""
    d2 = np.maximum((Q * Q).sum(axis=1)[:, None] + (X * X).sum(axis=1)[None, :] - 2.0 * (Q @ X.T), 0.0)
    if exclude is not None and rows is not None and len(rows):
        j = np.searchsorted(rows, exclude)
        hit = (j < len(rows)) & (rows[np.minimum(j, len(rows) - 1)] == exclude)
        d2[np.flatnonzero(hit), j[hit]] = np.inf
    k = min(int(k), len(X) - (1 if exclude is not None else 0))
    if k <= 0:
        return np.zeros((len(Q), 0), dtype=np.int64)
    nn = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < len(X) else np.tile(np.arange(len(X)), (len(Q), 1))
    order = np.argsort(np.take_along_axis(d2, nn, axis=1), axis=1, kind="stable")
    return np.take_along_axis(nn, order, axis=1)


def local_linear(X: np.ndarray, Y: np.ndarray, Q: np.ndarray, nn: np.ndarray, ridge: float, residual: bool = False):
    """Ridge local linear fits around each query: (predictions (m, e), Jacobians (m, d, e)); with ``residual``
    also the root mean square residual norm of each fit over its neighbours (the local noise, (m,))."""
    m, k = nn.shape
    d = X.shape[1]
    dX = X[nn] - Q[:, None, :]                                  # (m, k, d)
    A = np.concatenate([np.ones((m, k, 1)), dX], axis=2)        # (m, k, d + 1)
    AtA = np.einsum("mki,mkj->mij", A, A)
    reg = np.full(d + 1, ridge)
    reg[0] = 1e-12
    AtA += np.diag(reg)[None]
    AtY = np.einsum("mki,mke->mie", A, Y[nn])
    beta = np.linalg.solve(AtA, AtY)
    if residual:
        r = Y[nn] - np.einsum("mki,mie->mke", A, beta)
        return beta[:, 0, :], beta[:, 1:, :], np.sqrt((r ** 2).sum(axis=2).mean(axis=1))
    return beta[:, 0, :], beta[:, 1:, :]


def predict(data: ModelData, S: np.ndarray, C: np.ndarray, k: int, ridge: float, exclude: np.ndarray | None = None):
    """M(s, c) for query rows (S, C) from ``data`` (leave-one-out with ``exclude``): (predictions, Jacobians)."""
    Q = np.concatenate([S, C], axis=1)
    X = data.X
    nn = data.neighbours(Q, k, exclude)
    if nn.shape[1] == 0:
        return np.full((len(Q), data.Y.shape[1]), np.nan), np.zeros((len(Q), X.shape[1], data.Y.shape[1]))
    return local_linear(X, data.Y, Q, nn, ridge)


def forward_errors(store, data: ModelData, rows: np.ndarray, k: int, ridge: float) -> np.ndarray:
    """|| M_{-n}(x_n) - y_n || at store ``rows`` (each predicted without itself); 1 where the model does not
    apply (its input did not change there, or a feature is missing), so another model's data can be scored."""
    S, C, Y, valid, _ = features(store, data.spec, rows)
    err = np.ones(len(rows))
    if valid.any() and len(data) > 1:
        pred, _ = predict(data, S[valid], C[valid], k, ridge, exclude=np.asarray(rows)[valid])
        e = np.linalg.norm(pred - Y[valid], axis=1)
        err[valid] = np.where(np.isfinite(e), e, 1.0)
    return err


def test_rows(data: ModelData, window: int) -> np.ndarray:
    """The store rows a model is scored on: its last ``window`` data points where the output changed."""
    return data.rows[data.changed][-int(window):]
