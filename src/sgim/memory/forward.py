"""The forward check of the contextual inverse model L_T(s, w_g) (see :mod:`sgim.memory.episodes`, "Context").

The joint nearest-neighbour query gives the k episodes whose displacement was near the goal's and whose
context was near.  What each of them did was recorded where it started; whether its action does the same from
here is what a local forward model M_T of the task says.  For a candidate of n primitives, ``x = [v_T(s), a]``
(the normalised task context S_T at hand and the candidate's action normalised to the unit box, flattened;
d = dim x) and the ``r (d + 1)`` episodes of n primitives nearest x (every such episode, whether it changed the
space or not), a ridge local linear fit (:func:`sgim.memory.regression.local_linear`) of the displacement
``y ~ b + J^T (x_n - x)`` predicts the candidate's displacement from here, b, with the noise
``sigma = rms residual * sqrt(K / (K - d - 1))`` (K neighbours).  The fit decides for a candidate where it is
more precise than the record, ``sigma < |y_g - y_recorded|``; then, with the correction step, the action moves
by one damped least-squares step toward the goal's displacement y_g,
``delta = J_a (J_a^T J_a + lambda I)^-1 (y_g - b)`` (J_a the action rows of J, lambda the ridge), no longer
than the distance to the farthest neighbour (where the fit has data), clipped to the action box, and the
candidate's predicted distance is ``sqrt(|y_g - b - J_a^T delta|^2 + sigma^2)``; elsewhere its recorded
distance stands, and its action is replayed.  The means of the goal is the candidate of least predicted cost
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

    def add(self, x: np.ndarray, y: np.ndarray) -> None:
        row = self.index.n
        if row == len(self.y):
            self.y = np.concatenate([self.y, np.empty_like(self.y)])
            self.sq = np.concatenate([self.sq, np.empty_like(self.sq)])
        self.y[row] = y
        self.sq[row] = x @ x
        self.index.add(x, row)

    def neighbours(self, x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The rows of the k points nearest each row of ``x`` (m, d), in no particular order, and the distance to
        the farthest of them (m,): over every point at once up to :attr:`BRUTE` of them, else the index's tree
        and the rest of its points."""
        index = self.index
        start = index.n_tree if index.tree is not None and index.n > self.BRUTE else 0
        d2 = self.sq[start: index.n] - 2.0 * (x @ index.points[start: index.n].T) + np.einsum("mj,mj->m", x, x)[:, None]
        rows = np.broadcast_to(np.arange(start, index.n), d2.shape)
        if start:
            dt, it = index.tree.query(x, k=min(k, start))
            d2 = np.concatenate([np.reshape(dt, (len(x), -1)) ** 2, d2], axis=1)
            rows = np.concatenate([np.reshape(it, (len(x), -1)), rows], axis=1)
        if d2.shape[1] > k:
            j = np.argpartition(d2, k - 1, axis=1)[:, :k]
            d2, rows = np.take_along_axis(d2, j, axis=1), np.take_along_axis(rows, j, axis=1)
        return rows, np.sqrt(np.maximum(d2.max(axis=1), 0.0))


class ForwardCheck:
    """The local forward models of a memory with context spaces (a mixin of :class:`~sgim.memory.Memory`)."""

    forward_points: int = 0          # r: a fit uses r (d + 1) episodes; 0: no forward check
    forward_step: bool = False
    forward_ridge: float = 1e-3
    action_space = None
    forward_data: dict = {}          # (space, n primitives) -> ForwardData

    def _forward_record(self, i: int) -> None:
        """Put episode ``i`` in each space's forward data at its number of primitives."""
        n = int(self.n_primitives[i])
        a = self.action_space.normalise(self.actions[i, :n]).reshape(-1)
        v = {c: _finite(self.contexts[c].normalise(self.context[c][i])) for c in self._forward_contexts()}
        for space, names in self.model_context.items():
            x = np.concatenate([v[c] for c in names] + [a])
            data = self.forward_data.get((space, n))
            if data is None:
                data = self.forward_data[(space, n)] = ForwardData(x.size, self.spaces[space].dim)
            data.add(x, _finite(self._displacements(space, i)))

    def _forward_contexts(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(c for names in self.model_context.values() for c in names))

    def _displacements(self, space: str, rows) -> np.ndarray:
        """``u(w) - u(w_0)`` of episodes ``rows`` in ``space``'s frame (NaN where it reported no outcome)."""
        y = self.spaces[space].normalise(self.outcomes[space][rows])
        frame = self.frames.get(space)
        return y if frame is None else y - self.spaces[space].normalise(self.context[frame][rows])

    def forward_choice(self, space: str, goal_u: np.ndarray, ids: np.ndarray, gamma: float,
                       context: dict) -> tuple[int, float, float, np.ndarray]:
        """Among the candidate episodes ``ids`` for the normalised goal ``goal_u`` at ``context``, the one of
        least predicted cost (module docstring): (episode id, cost, predicted distance, compound action)."""
        y_goal = goal_u - self._start(space, context)
        lengths = self.n_primitives[ids]
        a, d = self._checked(space, ids, lengths, self.task_context(space, context), y_goal)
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
        a0 = self.action_space.normalise(self.actions[ids, :top]) * (np.arange(top) < lengths[:, None])[:, :, None]
        a0 = a0.reshape(m, -1)
        x = np.concatenate([np.broadcast_to(v, (m, v.size)), a0], axis=1)
        ks = np.minimum([len(self.forward_data[(space, int(n))].index) for n in lengths],
                        self.forward_points * (v.size + lengths * p + 1))
        A = np.zeros((m, int(ks.max()), x.shape[1] + 1))
        Yn = np.zeros((m, A.shape[1], len(y_goal)))
        radius = np.empty(m)
        for n in dict.fromkeys(lengths.tolist()):
            g = np.flatnonzero(lengths == n)
            data, k, d = self.forward_data[(space, n)], int(ks[g[0]]), v.size + n * p
            rows, radius[g] = data.neighbours(x[g, :d], k)
            A[g, :k, 0] = 1.0
            A[g, :k, 1:d + 1] = data.index.points[rows] - x[g, None, :d]
            Yn[g, :k] = data.y[rows]
        beta, rss = ridge_fit(A, Yn, self.forward_ridge)
        q = v.size + lengths * p + 1
        sigma = np.where(ks > q, np.sqrt(rss / ks * ks / np.maximum(ks - q, 1)), np.inf)
        b, Ja = beta[:, 0, :], beta[:, 1 + v.size:, :]
        recorded = np.linalg.norm(y_goal - self._displacements(space, ids), axis=1)
        model = sigma < recorded                           # the fit is more precise than the record: it decides
        a = a0
        if self.forward_step and model.any():
            a = np.where(model[:, None], self._step(a0, b, Ja, radius, y_goal), a0)
        y = b + (Ja.transpose(0, 2, 1) @ (a - a0)[:, :, None])[:, :, 0]
        return a, np.where(model, np.sqrt(((y_goal - y) ** 2).sum(axis=1) + sigma ** 2), recorded)

    def _step(self, a: np.ndarray, b: np.ndarray, Ja: np.ndarray, radius: np.ndarray, y_goal: np.ndarray) -> np.ndarray:
        """One damped least-squares step of the normalised actions ``a`` (m, q) toward ``y_goal`` under the fits
        (b, Ja), at most ``radius`` long, clipped to the unit box."""
        r = y_goal - b                                                     # (m, e)
        G = Ja.transpose(0, 2, 1) @ Ja + self.forward_ridge * np.eye(r.shape[1])[None]
        delta = (Ja @ np.linalg.solve(G, r[:, :, None]))[:, :, 0]
        norm = np.sqrt((delta ** 2).sum(axis=1))
        delta *= np.minimum(1.0, radius / np.maximum(norm, 1e-300))[:, None]
        return np.clip(a + delta, 0.0, 1.0)


def _finite(x: np.ndarray) -> np.ndarray:
    """``x`` with NaN read as 0 (in place: ``x`` is a fresh array)."""
    x[np.isnan(x)] = 0.0
    return x
