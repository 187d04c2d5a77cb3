"""CHIME's data: one row per executed primitive (a transition), not per episode.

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
"""

from __future__ import annotations

import numpy as np

from ..spaces import ActionSpace, OutcomeSpace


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
