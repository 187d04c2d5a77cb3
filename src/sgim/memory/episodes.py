"""The episodic memory D: every episode ever run (paper Alg. 1 line 3).

Per episode: the compound action [a_1 .. a_n], the outcome reached in every
outcome space and whether it changed, the strategy, teacher, task and goal,
the procedure (subgoal spaces and subgoals) if one was executed, and the
goal's competence.  Columns are preallocated numpy arrays that double
when full (no per-episode ``np.append``).  Each outcome space has an exact
nearest-neighbour index (:class:`~sgim.memory.index.NNIndex`) over the
normalised outcomes of the episodes that changed it: this is the inverse
model L_T of the action level, "which known action reached closest".  A
second index per space holds only the episodes executed through a procedure
whose subgoals lie in other spaces: the procedure inverse model, "which known
procedure reached closest" (a procedure is a decomposition into *other* tasks).

Context (the task's S_T, paper section 3)
    In an environment with context spaces every episode records the context s
    observed at its reset (one column per context space), and each outcome space
    has a third index, the contextual inverse model L_T(s, w): over the points
    ``[u(w) - u(w_0), w_c * v_T(s) / sqrt(dim v_T)]``, where u normalises the outcome space,
    ``u(w_0)`` is the outcome's value at reset when the environment observes it relative
    to the start (``context_frames``; 0 otherwise), v_T(s) the normalised context of the
    task, S_T (the environment's ``model_context`` of the space, every context space by
    default) and ``w_c`` the weight ``context.weight``.  A query for goal u_g in context s
    asks for ``[u_g - u(w_0), w_c v_T(s) / sqrt(dim v_T)]``: the episodes whose displacement
    is near the goal's and whose context is near, at the joint distance
    ``sqrt(d_outcome^2 + (w_c d_context)^2)`` (d_context the RMS per coordinate).  What each
    such episode did was recorded where it started: :meth:`best_compounds` checks each of the k
    candidates with a local linear forward model of the task over (S_T, action) in the context at
    hand, correcting its action by one least-squares step toward the goal where the fit is more
    precise than the record (:mod:`sgim.memory.forward`).  Without context spaces nothing of this
    exists and every query is the one above.
"""

from __future__ import annotations

import numpy as np

from ..competence import length_cost
from ..spaces import OutcomeSpace, Procedure
from .context import ContextPoints
from .index import NNIndex


class Memory(ContextPoints):
    """Preallocated, growing columns of episodes with one NN index per outcome space."""

    def __init__(self, spaces: dict[str, OutcomeSpace], action_dim: int, max_primitives: int,
                 strategies: list[str], capacity: int = 1024, procedure_length: int = 2,
                 contexts: dict[str, OutcomeSpace] | None = None, frames: dict[str, str] | None = None,
                 model_context: dict[str, tuple[str, ...]] | None = None, context_weight: float = 1.0,
                 action_space=None, forward_points: int = 0, forward_step: bool = False,
                 forward_ridge: float = 1e-6) -> None:
        self.spaces = dict(spaces)
        self.names = list(spaces)
        self.strategy_names = list(strategies)
        self.teacher_names: list[str] = []
        self.action_dim = int(action_dim)
        self.max_primitives = int(max_primitives)
        self.goal_dim = max(s.dim for s in spaces.values())
        self.n = 0
        cap = max(1, capacity)
        self.actions = np.zeros((cap, self.max_primitives, self.action_dim))
        self.n_primitives = np.zeros(cap, dtype=np.int16)
        self.strategy = np.full(cap, -1, dtype=np.int16)
        self.teacher = np.full(cap, -1, dtype=np.int16)
        self.task = np.full(cap, -1, dtype=np.int16)
        self.goal = np.full((cap, self.goal_dim), np.nan)
        self.competence = np.full(cap, np.nan)
        self.procedure_length = int(procedure_length)
        self.procedure_spaces = np.full((cap, self.procedure_length), -1, dtype=np.int16)
        self.procedure_goals = np.full((cap, self.procedure_length, self.goal_dim), np.nan)
        self.subgoal_means = np.full((cap, self.procedure_length), -1, dtype=np.int64)
        self.n_nested = 0
        self.nested_spaces = np.full((16, self.procedure_length), -1, dtype=np.int16)
        self.nested_goals = np.full((16, self.procedure_length, self.goal_dim), np.nan)
        self.nested_means = np.full((16, self.procedure_length), -1, dtype=np.int64)
        self.outcomes = {k: np.full((cap, s.dim), np.nan) for k, s in spaces.items()}
        self.changed = {k: np.zeros(cap, dtype=bool) for k in spaces}
        self.index = {k: NNIndex(s.dim) for k, s in spaces.items()}
        self.procedure_index = {k: NNIndex(s.dim) for k, s in spaces.items()}
        self.pair_index: dict[tuple[str, tuple[str, ...]], NNIndex] = {}   # (space, credited spaces) -> index
        self._space_code = {k: i for i, k in enumerate(self.names)}
        if contexts:
            self.contexts = dict(contexts)
            self.frames = dict(frames or {})
            self.model_context = {k: tuple((model_context or {}).get(k, contexts)) for k in spaces}
            self.context_weight = float(context_weight)
            self.context = {k: np.full((cap, c.dim), np.nan) for k, c in contexts.items()}
            self.joint_index = {k: NNIndex(s.dim + sum(contexts[c].dim for c in self.model_context[k]))
                                for k, s in spaces.items()}
            if action_space is not None and forward_points:
                self.action_space, self.forward_points = action_space, int(forward_points)
                self.forward_step, self.forward_ridge = bool(forward_step), float(forward_ridge)
                self.forward_data, self.forward_upto = {}, {}

    def __len__(self) -> int:
        return self.n

    @property
    def capacity(self) -> int:
        return len(self.n_primitives)

    def _grow(self) -> None:
        cap = 2 * self.capacity

        def grown(a, fill):
            b = np.full((cap,) + a.shape[1:], fill, dtype=a.dtype)
            b[: self.n] = a[: self.n]
            return b

        self.actions = grown(self.actions, 0.0)
        self.n_primitives = grown(self.n_primitives, 0)
        self.strategy = grown(self.strategy, -1)
        self.teacher = grown(self.teacher, -1)
        self.task = grown(self.task, -1)
        self.goal = grown(self.goal, np.nan)
        self.competence = grown(self.competence, np.nan)
        self.procedure_spaces = grown(self.procedure_spaces, -1)
        self.procedure_goals = grown(self.procedure_goals, np.nan)
        self.subgoal_means = grown(self.subgoal_means, -1)
        self.outcomes = {k: grown(v, np.nan) for k, v in self.outcomes.items()}
        self.changed = {k: grown(v, False) for k, v in self.changed.items()}
        if self.contexts:
            self.context = {k: grown(v, np.nan) for k, v in self.context.items()}

    def add(self, actions: np.ndarray, outcomes: dict[str, np.ndarray], changed: dict[str, bool], *,
            strategy: int, task: int = -1, goal: np.ndarray | None = None, competence: float = np.nan,
            teacher: int = -1, procedure: Procedure | None = None, means: tuple | None = None,
            context: dict[str, np.ndarray] | None = None) -> int:
        """Record one episode; returns its id (the episode number, from 0).  ``means``: how each subgoal of
        ``procedure`` was resolved (an episode id, a nested resolution with ``procedure`` and ``means``, or
        None), see the module docstring; ``context``: the context at its reset (with context spaces)."""
        if self.n == self.capacity:
            self._grow()
        i = self.n
        n = len(actions)
        if n > self.max_primitives:
            raise ValueError(f"a compound action of {n} primitives exceeds max_primitives = {self.max_primitives}")
        self.actions[i, :n] = actions
        self.n_primitives[i] = n
        self.strategy[i] = strategy
        self.teacher[i] = teacher
        self.task[i] = task
        if goal is not None:
            self.goal[i, : len(goal)] = goal
        self.competence[i] = competence
        if procedure is not None:
            if len(procedure) > self.procedure_length:
                raise ValueError(f"a procedure of {len(procedure)} subgoals exceeds procedure.length = {self.procedure_length}")
            self._write_procedure(self.procedure_spaces, self.procedure_goals, self.subgoal_means, i, procedure, means)
        for k, space in self.spaces.items():
            self.outcomes[k][i] = outcomes[k]
            if changed[k]:
                self.changed[k][i] = True
                u = space.normalise(outcomes[k])
                self.index[k].add(u, i)
                if procedure is not None:
                    self._index_credit(k, u, i, procedure)
        if self.contexts:
            self._record_context(i, context)
        self.n += 1
        return i

    def _index_credit(self, space: str, u: np.ndarray, i: int, procedure: Procedure) -> None:
        """Put episode ``i`` (outcome ``u`` in ``space``, run through ``procedure``) in the procedure indexes
        when a procedure of its tree is credited with it."""
        if space in procedure.spaces:
            node = self._credited_node(i, space)
            spaces = None if node is None else node[2]
        else:
            spaces = procedure.spaces
        if spaces is not None:
            self.procedure_index[space].add(u, i)
            key = (space, spaces)
            if key not in self.pair_index:
                self.pair_index[key] = NNIndex(self.spaces[space].dim, capacity=64)
            self.pair_index[key].add(u, i)

    def _write_procedure(self, spaces: np.ndarray, goals: np.ndarray, codes: np.ndarray, row: int,
                         procedure: Procedure, means: tuple | None) -> None:
        """Write a procedure node (its spaces, goals and the code of each subgoal's means) at ``row``."""
        for j, (name, g) in enumerate(zip(procedure.spaces, procedure.goals)):
            spaces[row, j] = self._space_code[name]
            goals[row, j, : len(g)] = g
        for j, m in enumerate(means or ()):
            codes[row, j] = self._means_code(m)

    def _means_code(self, m) -> int:
        """The code of one subgoal's means: an episode id, -1 for none, -2 - r for a nested node (written)."""
        if m is None:
            return -1
        if isinstance(m, (int, np.integer)):
            return int(m)
        r = self.n_nested
        if r == len(self.nested_means):
            grow = lambda a, fill: np.concatenate([a, np.full_like(a, fill)])   # noqa: E731
            self.nested_spaces = grow(self.nested_spaces, -1)
            self.nested_goals = grow(self.nested_goals, np.nan)
            self.nested_means = grow(self.nested_means, -1)
        self.n_nested += 1
        self._write_procedure(self.nested_spaces, self.nested_goals, self.nested_means, r, m.procedure, m.means)
        return -2 - r

    def credit(self, i: int, space: str) -> Procedure | None:
        """The procedure of episode ``i``'s tree credited with its outcome in ``space`` (see the module
        docstring), or None (a plain action, or no node decomposes ``space`` into other spaces)."""
        node = self._credited_node(i, space)
        if node is None:
            return None
        nested, row, names = node
        goals = self.nested_goals if nested else self.procedure_goals
        return Procedure(names, tuple(goals[row, j, : self.spaces[n].dim].copy() for j, n in enumerate(names)))

    def _credited_node(self, i: int, space: str) -> tuple[bool, int, tuple[str, ...]] | None:
        """The node of :meth:`credit`: (nested, its row, its subgoal spaces), or None."""
        code = self._space_code[space]
        nested, row = False, int(i)
        for _ in range(64):   # a tree is finite; the bound only guards against a corrupted memory
            codes = (self.nested_spaces if nested else self.procedure_spaces)[row].tolist()
            length = len(codes) - codes.count(-1)   # a node's spaces come first, then -1
            if length == 0:
                return None
            if code not in codes[:length]:
                return nested, row, tuple(self.names[c] for c in codes[:length])
            last = length - 1 - codes[:length][::-1].index(code)
            child = int((self.nested_means if nested else self.subgoal_means)[row, last])
            if child == -1:
                return None
            nested, row = child <= -2, (-2 - child if child <= -2 else child)
        return None

    def add_many(self, actions: list[np.ndarray], outcomes: dict[str, np.ndarray], changed: dict[str, np.ndarray], *,
                 strategy: np.ndarray, task: np.ndarray, goal: list, competence: np.ndarray, teacher: np.ndarray,
                 procedure: list, means: list | None = None) -> range:
        """Record m episodes at once (a batch, ``learner.batch``): what m calls of :meth:`add` record, with
        the columns written by slices, each NN index fed as by m adds.  ``outcomes`` / ``changed`` are columns
        ({space: (m, dim)}, {space: (m,)}); ``goal`` and ``procedure`` are lists with None where absent.
        Returns the episodes' ids.  A memory with context spaces records one episode at a time (:meth:`add`, with
        its context)."""
        if self.contexts:
            raise ValueError("a memory with context spaces records each episode with its context: use add(context=)")
        m = len(actions)
        lengths = [len(a) for a in actions]
        if max(lengths, default=0) > self.max_primitives:
            raise ValueError(f"a compound action of {max(lengths)} primitives exceeds max_primitives = {self.max_primitives}")
        if any(p is not None and len(p) > self.procedure_length for p in procedure):
            raise ValueError(f"a procedure exceeds procedure.length = {self.procedure_length}")
        while self.n + m > self.capacity:
            self._grow()
        i0 = self.n
        rows = slice(i0, i0 + m)
        if len(set(lengths)) == 1:
            self.actions[rows, : lengths[0]] = np.asarray(actions)
        else:
            for j, a in enumerate(actions):
                self.actions[i0 + j, : len(a)] = a
        self.n_primitives[rows] = lengths
        self.strategy[rows] = strategy
        self.teacher[rows] = teacher
        self.task[rows] = task
        self.competence[rows] = competence
        dims = {None if g is None else len(g) for g in goal}
        if len(dims) == 1 and None not in dims:   # one task's goals: one slice
            self.goal[rows, : dims.pop()] = goal
        else:
            for j, g in enumerate(goal):
                if g is not None:
                    self.goal[i0 + j, : len(g)] = g
        for j, p in enumerate(procedure):
            if p is not None:
                self._write_procedure(self.procedure_spaces, self.procedure_goals, self.subgoal_means, i0 + j, p,
                                      None if means is None else means[j])
        for k, space in self.spaces.items():
            self.outcomes[k][rows] = outcomes[k]
            self.changed[k][rows] = changed[k]
            where = np.flatnonzero(changed[k])
            if where.size:
                u = space.normalise(outcomes[k][where])
                self.index[k].add_many(u, i0 + where)
                for r, j in enumerate(where.tolist()):
                    if procedure[j] is not None:
                        self._index_credit(k, u[r], i0 + j, procedure[j])
        self.n += m
        return range(i0, i0 + m)

    def procedure(self, i: int) -> Procedure | None:
        """The procedure executed at episode ``i``, or None."""
        codes = self.procedure_spaces[i]
        codes = codes[codes >= 0]
        if codes.size == 0:
            return None
        names = tuple(self.names[c] for c in codes)
        goals = tuple(self.procedure_goals[i, j, : self.spaces[n].dim].copy() for j, n in enumerate(names))
        return Procedure(names, goals)

    def best_procedure(self, space: str, goal_u: np.ndarray, k: int, gamma: float,
                       spaces: tuple[str, ...] | None = None) -> tuple[int, float] | None:
        """Among the k episodes nearest the normalised goal in ``space`` whose outcome there a procedure is
        credited with (:meth:`credit`; of subgoal spaces ``spaces`` when given), the one of least
        d * gamma^n: (episode id, its distance d), or None when no such procedure reached ``space``."""
        index = self.procedure_index[space] if spaces is None else self.pair_index.get((space, tuple(spaces)))
        if index is None:
            return None
        d, ids = index.query(goal_u, k)
        if d.shape[1] == 0:
            return None
        j = int(np.argmin(length_cost(d[0], self.n_primitives[ids[0]], gamma)))
        return int(ids[0, j]), float(d[0, j])

    def reached_sample(self, space: str, rng: np.random.Generator, context: dict | None = None) -> np.ndarray:
        """A raw outcome of ``space`` drawn uniformly among those the episodes reached (changed), or uniformly
        in the space before any.  At ``context``, in a space observed relative to its start (``frames``): a
        displacement reached, from where the space starts now (clipped to its box): what is reachable here."""
        index = self.index[space]
        if index.n == 0:
            return self.spaces[space].sample(rng)
        j = int(rng.integers(index.n))
        if context is None or space not in self.frames:
            return self.spaces[space].denormalise(index.points[j].copy())
        box = self.spaces[space]
        u = self.joint_index[space].points[j, : box.dim] + box.normalise(np.asarray(context[self.frames[space]], float))
        return box.denormalise(np.clip(u, 0.0, 1.0))

    def compound(self, i: int) -> np.ndarray:
        """The compound action of episode ``i`` as an (n, p) array (a copy)."""
        return self.actions[i, : self.n_primitives[i]].copy()

    def best_means(self, space: str, goals_u: np.ndarray, k: int, gamma: float,
                   max_primitives: int | None = None,
                   context: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each normalised goal, the episode among its k nearest whose cost d * gamma^n is least; with a
        budget of ``max_primitives``, among those of at most that many primitives, searching past the k
        nearest (4k, 16k, ... nearest) for a goal none of whose k nearest fits.  At ``context`` (a memory
        with context spaces), nearest in the contextual index (see the module docstring).

        Returns ``(episode ids, costs, distances)``, each of length m; id -1 when
        the space has no data (or no episode short enough).
        """
        if context is not None and self.contexts:
            index = self.joint_index[space]
            goals_u = self.relative_goals(space, goals_u, context)
            if np.ndim(goals_u) == 2 and len(goals_u) == 1 and k == 1:
                goals_u = goals_u[0]
        else:
            index = self.index[space]
        if k == 1 and np.ndim(goals_u) == 1:
            found = self._best_mean_one(index, goals_u, gamma, max_primitives)
            if found[0][0] >= 0 or max_primitives is None or len(index) <= 1:
                return found
        best, cost, dist = self._best_of_nearest(index, goals_u, k, gamma, max_primitives)   # one goal: its own path
        missing = np.flatnonzero(best < 0)
        kk = k
        while missing.size and max_primitives is not None and kk < len(index):
            kk *= 4
            b, c, d = self._best_of_nearest(index, np.atleast_2d(goals_u)[missing], kk, gamma, max_primitives)
            best[missing], cost[missing], dist[missing] = b, c, d
            missing = missing[b < 0]
        return best, cost, dist

    def _best_of_nearest(self, index: NNIndex, goals: np.ndarray, k: int, gamma: float, max_primitives: int | None):
        d, ids = index.query(goals, k)
        m = len(d)
        if d.shape[1] == 0:
            return np.full(m, -1), np.full(m, np.inf), np.full(m, np.inf)
        n = self.n_primitives[ids]
        cost = length_cost(d, n, gamma)
        if max_primitives is not None:
            cost = np.where(n <= max_primitives, cost, np.inf)
        j = np.argmin(cost, axis=1)
        rows = np.arange(m)
        best = ids[rows, j]
        c = cost[rows, j]
        return np.where(np.isfinite(c), best, -1), c, d[rows, j]

    def _best_mean_one(self, index: NNIndex, goal_u: np.ndarray, gamma: float, max_primitives: int | None):
        """:meth:`best_means` of one goal with k = 1 (the per-episode path of SAGG-RIAC's 1-NN): the same
        arithmetic on the nearest episode alone."""
        d, i = index.nearest(goal_u)
        if i < 0:
            return np.full(1, -1), np.full(1, np.inf), np.full(1, np.inf)
        n = self.n_primitives[i]
        cost = length_cost(d, n, gamma)
        if max_primitives is not None and not n <= max_primitives:
            cost = np.inf
        ok = bool(np.isfinite(cost))
        return np.array([i if ok else -1]), np.array([cost], dtype=float), np.array([d])
