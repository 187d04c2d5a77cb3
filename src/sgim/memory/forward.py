"""The forward check of the contextual inverse model L_T(s, w_g) (see :mod:`sgim.memory.episodes`, "Context").

The joint nearest-neighbour query gives the k episodes whose displacement was near the goal's and whose
context was near.  What each of them did was recorded where it started; whether its action does the same from
here is what a local forward model M_T of the task says.  For a candidate of n primitives, ``x = [v_T(s), a]``
(the normalised task context S_T at hand and the candidate's action normalised to the unit box, flattened;
d = dim x) and the K = ``r (d + 1)`` episodes of n primitives nearest x (``context.forward_points`` = r; every
such episode, whether it changed the space or not), a ridge local linear fit
(:func:`sgim.memory.regression.ridge_fit`) of the displacement ``y ~ b + J^T (x_n - x)`` predicts the
candidate's displacement from here, b, with the noise ``sigma = sqrt(rss / (K - d - 1))``.

The fit decides for a candidate where its noise is below what it would change: the record's distance to the
goal ``|y_g - y_rec|`` (the fit can do better), or the record's error here as the fit sees it less its own
noise, ``|b - y_rec| - sigma`` (a record that does not transfer: a displacement a wall stopped); that is
``sigma < max(|y_g - y_rec|, |b - y_rec| / 2)``.  Then, with the correction step (``context.forward_step``),
the action moves by one damped least-squares step toward the goal's displacement y_g,
``delta = J_a (J_a^T J_a + lambda I)^-1 (y_g - b)`` (J_a the action rows of J, lambda = ``context.ridge``), no
longer than the distance to the farthest neighbour (where the fit has data), clipped to the action box; the
candidate's predicted distance is ``sqrt(|y_g - b - J_a^T delta|^2 + sigma^2)``.  Elsewhere its recorded
distance stands and its action is replayed.  The means of the goal is the candidate of least predicted cost
``distance * gamma^n``.
"""

from __future__ import annotations

import numpy as np

from .index import NNIndex
from .regression import ridge_fit


class ForwardData:
    """The data of one task's forward model at one number of primitives: the points ``[v_T(s), a]`` of its
    episodes (an :class:`NNIndex` whose ids are the rows) and their displacements y."""

    BRUTE = 4096
    """Up to this many points a neighbour query is one matrix product over all of them (faster than the tree)."""

    def __init__(self, dim_x: int, dim_y: int) -> None:
        self.index = NNIndex(dim_x, capacity=64)
        self.y = np.empty((64, dim_y))
        self.sq = np.empty(64)                       # |x_n|^2

    def add_many(self, x: np.ndarray, y: np.ndarray) -> None:
        """Append the points ``x`` (m, d) and their displacements ``y`` (m, e)."""
        row, m = self.index.n, len(x)
        while row + m > len(self.y):
            self.y = np.concatenate([self.y, np.empty_like(self.y)])
            self.sq = np.concatenate([self.sq, np.empty_like(self.sq)])
        self.y[row: row + m] = y
        self.sq[row: row + m] = np.einsum("mj,mj->m", x, x)
        self.index.add_many(x, np.arange(row, row + m))

    def neighbours(self, x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The rows of the k points nearest each row of ``x`` (m, d), in no particular order, and the distance to
        the farthest of them (m,): over every point at once up to :attr:`BRUTE` of them, else the index's tree
        and the rest of its points (squared distances ``|x_n|^2 - 2 x.x_n + |x|^2``)."""
        index = self.index
        start = index.n_tree if index.tree is not None and index.n > self.BRUTE else 0
        xx = np.einsum("mj,mj->m", x, x)[:, None]
        d2 = self.sq[start: index.n] - 2.0 * (x @ index.points[start: index.n].T)
        if d2.shape[1] > k:
            j = np.argpartition(d2, k - 1, axis=1)[:, :k]
            d2, rows = d2[np.arange(len(x))[:, None], j] + xx, j + start
        else:
            d2, rows = d2 + xx, np.broadcast_to(np.arange(start, index.n), d2.shape)
        if start:                                        # the tree's nearest, then the k nearest of both
            dt, it = index.tree.query(x, k=min(k, start))
            d2 = np.concatenate([np.reshape(dt, (len(x), -1)) ** 2, d2], axis=1)
            rows = np.concatenate([np.reshape(it, (len(x), -1)), rows], axis=1)
            j = np.argpartition(d2, k - 1, axis=1)[:, :k]
            d2, rows = np.take_along_axis(d2, j, axis=1), np.take_along_axis(rows, j, axis=1)
        return rows, np.sqrt(np.maximum(d2.max(axis=1), 0.0))


class ForwardCheck:
    """The local forward models of a memory with context spaces (a mixin of :class:`~sgim.memory.Memory`)."""

    forward_points: int = 0          # r: a fit uses r (d + 1) episodes; 0: no forward check
    forward_step: bool = False
    forward_ridge: float = 1e-6
    action_space = None
    forward_data: dict = {}          # (space, n primitives) -> ForwardData
    forward_upto: dict = {}          # space -> episodes in its forward data

    def _forward_catch_up(self, space: str) -> None:
        """Put the episodes recorded since ``space``'s last forward check in its forward data (by number of
        primitives): the same data as if each had been put in at once, built in blocks."""
        start = self.forward_upto.get(space, 0)
        if start == self.n:
            return
        rows = np.arange(start, self.n)
        parts = [self.contexts[c].normalise(self.context[c][rows]) for c in self.model_context[space]]
        lengths = self.n_primitives[rows]
        y = _finite(self._displacements(space, rows))
        for n in dict.fromkeys(lengths.tolist()):
            sel = rows if len(rows) == 1 else rows[lengths == n]
            a = self.action_space.normalise(self.actions[sel, :n]).reshape(len(sel), -1)
            x = _finite(np.concatenate([c if len(rows) == 1 else c[lengths == n] for c in parts] + [a], axis=1))
            data = self.forward_data.get((space, n))
            if data is None:
                data = self.forward_data[(space, n)] = ForwardData(x.shape[1], y.shape[1])
            data.add_many(x, y if len(rows) == 1 else y[lengths == n])
        self.forward_upto[space] = self.n

    def _displacements(self, space: str, rows) -> np.ndarray:
        """``u(w) - u(w_0)`` of episodes ``rows`` in ``space``'s frame (NaN where it reported no outcome)."""
        y = self.spaces[space].normalise(self.outcomes[space][rows])
        frame = self.frames.get(space)
        return y if frame is None else y - self.spaces[space].normalise(self.context[frame][rows])

    def forward_choice(self, space: str, y_goal: np.ndarray, ids: np.ndarray, gamma: float,
                       v: np.ndarray) -> tuple[int, float, float, np.ndarray]:
        """Among the candidate episodes ``ids`` for the goal displacement ``y_goal`` (normalised) in the task
        context ``v`` (:meth:`task_context`), the one of least predicted cost (module docstring): (episode id,
        cost, predicted distance, compound action)."""
        self._forward_catch_up(space)
        lengths = self.n_primitives[ids]
        a, d = self._checked(space, ids, lengths, v, y_goal)
        cost = d * gamma ** lengths
        j = int(np.argmin(cost))
        n = int(lengths[j])
        action = self.action_space.denormalise(a[j, : n * self.action_dim].reshape(n, self.action_dim))
        return int(ids[j]), float(cost[j]), float(d[j]), self.action_space.clip(action)

    def _checked(self, space: str, ids: np.ndarray, lengths: np.ndarray, v: np.ndarray, y_goal: np.ndarray):
        """The forward check of the candidates ``ids`` (of ``lengths`` primitives) in context ``v``: their
        normalised actions (m, n_max p; 0 past their length), stepped where the fit decides, and predicted
        distances.  The fits of every length are solved at once: each design padded with zeros (absent points
        and columns, whose slopes the ridge holds at 0) to the longest."""
        m, p, top = len(ids), self.action_dim, int(lengths.max())
        a0 = self.action_space.normalise(self.actions[ids, :top])
        if top > lengths.min():
            a0 *= (np.arange(top) < lengths[:, None])[:, :, None]
        x = np.empty((m, v.size + top * p))
        x[:, :v.size] = v
        x[:, v.size:] = a0.reshape(m, -1)
        A, Yn, radius, dof = self._designs(space, lengths, x, v.size)
        beta, rss = ridge_fit(A, Yn, self.forward_ridge)
        sigma = np.where(dof > 0, np.sqrt(rss / np.maximum(dof, 1)), np.inf)       # sigma^2 = rss / (K - d - 1)
        b, Ja = beta[:, 0, :], beta[:, 1 + v.size:, :]
        y_rec = self._displacements(space, ids)
        recorded = np.sqrt(((y_goal - y_rec) ** 2).sum(axis=1))
        # the fit decides where its noise is below what it would change (module docstring)
        model = sigma < np.maximum(recorded, 0.5 * np.sqrt(((b - y_rec) ** 2).sum(axis=1)))
        a0 = x[:, v.size:]
        if not (self.forward_step and model.any()):
            return a0, np.where(model, np.sqrt(((y_goal - b) ** 2).sum(axis=1) + sigma ** 2), recorded)
        a = np.where(model[:, None], self._step(a0, b, Ja, radius, y_goal), a0)
        y = b + (Ja.transpose(0, 2, 1) @ (a - a0)[:, :, None])[:, :, 0]
        return a, np.where(model, np.sqrt(((y_goal - y) ** 2).sum(axis=1) + sigma ** 2), recorded)

    def _designs(self, space: str, lengths: np.ndarray, x: np.ndarray, c: int):
        """The local designs ``[1, x_n - x]`` (m, K, 1 + dim x) of the candidates at the rows ``x`` = [v, a]
        (dim v = c; a padded with zeros past each candidate's length), their neighbours' displacements (m, K, e),
        the radius of each neighbourhood and the fit's degrees of freedom K - d - 1 (each length's own K and d)."""
        p, m = self.action_dim, len(x)
        groups = [(n, np.flatnonzero(lengths == n), self.forward_data[(space, n)]) for n in dict.fromkeys(lengths.tolist())]
        ks = [min(len(data.index), self.forward_points * (c + n * p + 1)) for n, _, data in groups]
        if len(groups) == 1:                                   # one length: no padding
            data, k = groups[0][2], ks[0]
            rows, radius = data.neighbours(x, k)
            A = np.empty((m, k, x.shape[1] + 1))
            A[:, :, 0] = 1.0
            np.subtract(data.index.points[rows], x[:, None, :], out=A[:, :, 1:])
            return A, data.y[rows], radius, np.full(m, k - x.shape[1] - 1)
        A = np.zeros((m, max(ks), x.shape[1] + 1))
        Yn = np.zeros((m, A.shape[1], groups[0][2].y.shape[1]))
        radius, dof = np.empty(m), np.empty(m)
        for (n, g, data), k in zip(groups, ks):
            d = c + n * p
            rows, radius[g] = data.neighbours(x[g, :d], k)
            A[g, :k, 0] = 1.0
            A[g, :k, 1:d + 1] = data.index.points[rows] - x[g, None, :d]
            Yn[g, :k] = data.y[rows]
            dof[g] = k - d - 1
        return A, Yn, radius, dof

    def _step(self, a: np.ndarray, b: np.ndarray, Ja: np.ndarray, radius: np.ndarray, y_goal: np.ndarray) -> np.ndarray:
        """One damped least-squares step of the normalised actions ``a`` (m, q) toward ``y_goal`` under the fits
        (b, Ja), at most ``radius`` long, clipped to the unit box."""
        r = (y_goal - b)[:, :, None]                                       # (m, e, 1)
        G = Ja.transpose(0, 2, 1) @ Ja + self.forward_ridge * np.eye(r.shape[1])
        delta = (Ja @ np.linalg.solve(G, r))[:, :, 0]
        norm = np.sqrt(np.einsum("mq,mq->m", delta, delta))
        return np.clip(a + delta * np.minimum(1.0, radius / np.maximum(norm, 1e-300))[:, None], 0.0, 1.0)


def _finite(x: np.ndarray) -> np.ndarray:
    """``x`` with NaN read as 0 (in place: ``x`` is a fresh array)."""
    x[np.isnan(x)] = 0.0
    return x
