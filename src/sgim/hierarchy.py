"""The task hierarchy H (paper section 3.1): which outcome spaces the procedures of each task use.

H is a directed graph from each task to the subgoal spaces of its procedures,
"initialised as a densely connected graph, and the exploration prunes the
connexions".  It is learned while exploring (:class:`Hierarchy`, Alg. 1
line 5) and read off the test phase (:func:`learned_hierarchy`).

Learned H.  For task T and each ordered tuple of subgoal spaces P = (A, B)
among T's others, the competences c in [0, 1] of T's procedure episodes with
those spaces (c = comp(w_g) of T's goal, whatever the strategy: procedure
babbling, emulation, or a sgim-saht plan through a model T <- C, whose
primitives executed the procedure (C, .., C), counted whether it reached
its goal or not) give a Beta posterior on how well P serves T:

    Beta(1 + sum c, 1 + sum (1 - c))           (uniform before any episode: H is dense)

Procedure babbling draws the spaces of a new procedure for T by Thompson
sampling (one draw from each posterior, the largest wins), so P is tried with
the probability that it is the best decomposition of T given the episodes so
far; a decomposition that keeps failing is tried less and less (pruned).
``H[T][P]`` reported is that probability (:meth:`Hierarchy.shares`).

Test-phase H.  For task T and its goals w_1..w_m,

    H[T][P] = share of the w_i whose best means is credited to a procedure of spaces P

(re-resolved, or the node of the recorded episode's procedure tree that decomposes T,
:meth:`sgim.memory.Memory.credit`); the rest of T's goals are reached by plain actions.
"""

from __future__ import annotations

import itertools
from collections import Counter

import numpy as np


class Hierarchy:
    """H learned while exploring: per task a Beta posterior per tuple of subgoal spaces (see the module
    docstring).  The candidates of a task are those among its current ``others``: on a task set that grows
    (CHIME's, sgim-saht) the tuples of a new task are added with a uniform posterior and the posteriors learned
    so far are kept; a tuple using a task no longer in ``others`` is not drawn."""

    _checkpoint_transient = ("_rows",)   # _valid's answers, asked again after a restore

    def __init__(self, length: int) -> None:
        self.length = int(length)
        self.candidates: dict[str, list[tuple[str, ...]]] = {}
        self.index: dict[str, dict[tuple[str, ...], int]] = {}
        self.counts: dict[str, np.ndarray] = {}   # task -> (n, 2): sum c, sum 1 - c per candidate
        self._rows: dict[tuple, np.ndarray] = {}   # (task, others) -> _valid's rows (candidates are never removed)

    def _checkpoint_restore(self) -> None:
        self._rows = {}

    def _valid(self, task: str, others: list[str]) -> np.ndarray:
        """The rows of the candidates of ``task`` over ``others`` (added when new), in product order (read-only,
        remembered per ``others``: a candidate keeps its row)."""
        key = (task, tuple(others))
        rows = self._rows.get(key)
        if rows is None:
            rows = self._rows[key] = self._add_candidates(task, others)
            rows.flags.writeable = False
        return rows

    def _add_candidates(self, task: str, others: list[str]) -> np.ndarray:
        """:meth:`_valid`'s rows, computed: the new candidates get a row and a uniform posterior."""
        cands = self.candidates.setdefault(task, [])
        index = self.index.setdefault(task, {})
        rows = []
        for c in itertools.product(others, repeat=self.length):
            if c not in index:
                index[c] = len(cands)
                cands.append(c)
            rows.append(index[c])
        counts = self.counts.get(task, np.zeros((0, 2)))
        if len(counts) < len(cands):
            counts = np.concatenate([counts, np.zeros((len(cands) - len(counts), 2))])
        self.counts[task] = counts
        return np.asarray(rows, dtype=np.int64)

    def update(self, task: str, others: list[str], spaces: tuple[str, ...], competence: float) -> None:
        """A procedure of ``spaces`` reached ``competence`` on a goal of ``task``."""
        self._valid(task, others)
        spaces = tuple(spaces)
        i = self.index[task].get(spaces)
        if i is not None and all(s in others for s in spaces):
            row = self.counts[task][i]
            row[0] += competence
            row[1] += 1.0 - competence

    def draw(self, task: str, others: list[str], rng: np.random.Generator) -> tuple[str, ...]:
        """The subgoal spaces of a new procedure for ``task``, by Thompson sampling."""
        rows = self._valid(task, others)
        c = self.counts[task][rows]
        return self.candidates[task][int(rows[int(np.argmax(rng.beta(1.0 + c[:, 0], 1.0 + c[:, 1])))])]

    def shares(self, task: str, others: list[str], draws: int = 2000) -> dict[str, float]:
        """{"A,B": probability that (A, B) is the best decomposition of ``task``}, estimated from ``draws``
        Thompson draws of a fixed generator (the learner's are untouched), largest first."""
        rows = self._valid(task, others)
        c = self.counts[task][rows]
        samples = np.random.default_rng(0).beta(1.0 + c[:, 0], 1.0 + c[:, 1], size=(draws, len(c)))
        wins = np.bincount(samples.argmax(axis=1), minlength=len(c)) / draws
        order = np.argsort(-wins, kind="stable")
        return {",".join(self.candidates[task][rows[i]]): float(wins[i]) for i in order if wins[i] > 0}

    def table(self, tasks: list[str], min_share: float = 0.01) -> dict[str, dict[str, float]]:
        """{task: :meth:`shares` of at least ``min_share``} for the tasks that have had procedure episodes."""
        out = {}
        for task in tasks:
            others = [t for t in tasks if t != task]
            if task in self.counts and others and self.tried(task, others):
                out[task] = {k: round(v, 4) for k, v in self.shares(task, others).items() if v >= min_share}
        return out

    def tried(self, task: str, others: list[str]) -> int:
        """How many procedure episodes of ``task`` (of spaces among ``others``) fed H."""
        rows = self._valid(task, others)
        return int(round(self.counts[task][rows].sum()))


def procedure_pairs(means: list) -> dict[str, float]:
    """{"spaceA,spaceB": share of the means that come from a procedure of those spaces}, largest first."""
    counts = Counter(m.procedure.label() for m in means if m is not None and m.procedure is not None)
    return {k: v / len(means) for k, v in counts.most_common()} if means else {}


def learned_hierarchy(learner, goals: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """The test-phase H over the given goals per task (see the module docstring); tasks solved without
    procedures are omitted."""
    with learner.test_phase():
        out = {task: procedure_pairs(learner.exploit_means(task, g)) for task, g in goals.items()}
    return {k: v for k, v in out.items() if v}
