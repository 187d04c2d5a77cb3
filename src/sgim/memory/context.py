"""The points of the contextual inverse model L_T(s, w) (see :mod:`sgim.memory.episodes`, "Context"):
``[u(w) - u(w_0), w_c * v_T(s) / sqrt(dim v_T)]`` per outcome space, written for each episode and asked for
each goal in the context at hand."""

from __future__ import annotations

import numpy as np

from ..spaces import OutcomeSpace
from .forward import ForwardCheck
from .index import NNIndex


class ContextPoints(ForwardCheck):
    """The memory's context columns and contextual indexes (empty without context spaces)."""

    contexts: dict[str, OutcomeSpace] = {}   # class defaults: a checkpoint of a context-free memory has none
    frames: dict[str, str] = {}
    model_context: dict[str, tuple[str, ...]] = {}
    context_weight: float = 0.0
    context: dict[str, np.ndarray] = {}
    joint_index: dict[str, NNIndex] = {}

    def _record_context(self, i: int, context: dict[str, np.ndarray] | None) -> None:
        """Write episode ``i``'s context and put its changed outcomes in the contextual indexes."""
        if context is None:
            raise ValueError("an environment with context spaces: every episode records its context")
        for k in self.contexts:
            self.context[k][i] = context[k]
        normalised: dict[str, np.ndarray] = {}
        for k in self.spaces:
            if self.changed[k][i]:
                for c in self.model_context[k]:
                    if c not in normalised:
                        normalised[c] = self.contexts[c].normalise(np.asarray(context[c], float))
                self.joint_index[k].add(np.concatenate([self._displacement(k, self.outcomes[k][i], context),
                                                        self._weighted(self.task_context(k, normalised, True))]), i)

    def _context_point(self, space: str, context: dict[str, np.ndarray]) -> np.ndarray:
        """``w_c v_T(s) / sqrt(dim v_T)``: the context part of ``space``'s contextual index's point (NaN read as 0)."""
        return self._weighted(self.task_context(space, context))

    def _weighted(self, v: np.ndarray) -> np.ndarray:
        return v * (self.context_weight / np.sqrt(max(1, v.size)))

    def task_context(self, space: str, context: dict[str, np.ndarray], normalised: bool = False) -> np.ndarray:
        """v_T(s): the normalised context S_T of ``space`` at ``context`` (NaN read as 0; ``normalised``: the
        context's spaces are normalised already)."""
        parts = [context[k] if normalised else self.contexts[k].normalise(np.asarray(context[k], float))
                 for k in self.model_context[space]]
        v = np.concatenate(parts) if parts else np.empty(0)
        v[np.isnan(v)] = 0.0
        return v

    def _start(self, space: str, context: dict[str, np.ndarray]) -> np.ndarray | float:
        """``u(w_0)``: ``space``'s normalised value at reset in its frame (``context_frames``), 0 without a frame."""
        frame = self.frames.get(space)
        return 0.0 if frame is None else self.spaces[space].normalise(np.asarray(context[frame], float))

    def _displacement(self, space: str, outcome: np.ndarray, context: dict[str, np.ndarray]) -> np.ndarray:
        """``u(w) - u(w_0)`` in ``space``'s frame at ``context``."""
        return self.spaces[space].normalise(np.asarray(outcome, float)) - self._start(space, context)

    def relative_goals(self, space: str, goals_u: np.ndarray, context: dict[str, np.ndarray]) -> np.ndarray:
        """Normalised goals of ``space`` as points of its contextual index at ``context`` (m, dim + dim v)."""
        return self._points(np.atleast_2d(goals_u) - self._start(space, context), self._context_point(space, context))

    @staticmethod
    def _points(displacements: np.ndarray, weighted: np.ndarray) -> np.ndarray:
        return np.concatenate([displacements, np.broadcast_to(weighted, (len(displacements), weighted.size))], axis=1)

    def best_compounds(self, space: str, goals_u: np.ndarray, k: int, gamma: float, max_primitives: int | None = None,
                       context: dict | None = None) -> tuple[np.ndarray, np.ndarray, list]:
        """:meth:`best_means` with each goal's compound action: ``(episode ids, costs, actions)`` (None where
        the id is -1).  At ``context`` with the forward check (``forward_points``), the means of each goal is
        the forward check's choice among the k nearest of the contextual index within the budget
        (:mod:`sgim.memory.forward`), its action corrected by the step when ``forward_step``; otherwise the
        recorded episode's action."""
        if context is None or not self.contexts or not self.forward_points:
            ids, costs, _ = self.best_means(space, goals_u, k, gamma, max_primitives, context=context)
            return ids, costs, [None if i < 0 else self.compound(int(i)) for i in ids]
        v, start = self.task_context(space, context), self._start(space, context)
        goals = np.atleast_2d(goals_u) - start
        points = self._points(goals, self._weighted(v))
        ids, costs, actions = np.full(len(goals), -1), np.full(len(goals), np.inf), [None] * len(goals)
        for j, point in enumerate(points):
            found = self._candidates(space, point, k, max_primitives)
            if found.size:
                ids[j], costs[j], _, actions[j] = self.forward_choice(space, goals[j], found, gamma, v)
        return ids, costs, actions

    def _candidates(self, space: str, point: np.ndarray, k: int, max_primitives: int | None) -> np.ndarray:
        """The ids of the (at most) k episodes nearest ``point`` in ``space``'s contextual index of at most
        ``max_primitives`` primitives, searching past the k nearest (4k, 16k, ...) while none fits."""
        index, kk = self.joint_index[space], k
        while True:
            ids = index.query(point, kk)[1][0]
            if max_primitives is not None:
                ids = ids[self.n_primitives[ids] <= max_primitives]
            if ids.size or kk >= len(index):
                return ids[:k]
            kk *= 4
