"""The points of the contextual inverse model L_T(s, w) (see :mod:`sgim.memory.episodes`, "Context"):
``[u(w) - u(w_0), w_c * v_T(s) / sqrt(dim v_T)]`` per outcome space, written for each episode and asked for
each goal in the context at hand."""

from __future__ import annotations

import numpy as np

from ..spaces import OutcomeSpace
from .index import NNIndex


class ContextPoints:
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
        for k in self.spaces:
            if self.changed[k][i]:
                self.joint_index[k].add(np.concatenate([self._displacement(k, self.outcomes[k][i], context),
                                                        self._context_point(k, context)]), i)

    def _context_point(self, space: str, context: dict[str, np.ndarray]) -> np.ndarray:
        """``w_c v_T(s) / sqrt(dim v_T)``: the context part of ``space``'s contextual index's point (NaN read as 0)."""
        parts = [self.contexts[k].normalise(np.asarray(context[k], float)) for k in self.model_context[space]]
        v = np.concatenate(parts) if parts else np.empty(0)
        return np.nan_to_num(v) * (self.context_weight / np.sqrt(max(1, v.size)))

    def _start(self, space: str, context: dict[str, np.ndarray]) -> np.ndarray | float:
        """``u(w_0)``: ``space``'s normalised value at reset in its frame (``context_frames``), 0 without a frame."""
        frame = self.frames.get(space)
        return 0.0 if frame is None else self.spaces[space].normalise(np.asarray(context[frame], float))

    def _displacement(self, space: str, outcome: np.ndarray, context: dict[str, np.ndarray]) -> np.ndarray:
        """``u(w) - u(w_0)`` in ``space``'s frame at ``context``."""
        return self.spaces[space].normalise(np.asarray(outcome, float)) - self._start(space, context)

    def relative_goals(self, space: str, goals_u: np.ndarray, context: dict[str, np.ndarray]) -> np.ndarray:
        """Normalised goals of ``space`` as points of its contextual index at ``context`` (m, dim + dim v)."""
        goals_u = np.atleast_2d(goals_u)
        v = self._context_point(space, context)
        return np.concatenate([goals_u - self._start(space, context), np.broadcast_to(v, (len(goals_u), v.size))],
                              axis=1)
