"""CHIME's dynamic set of models: discovery, refinement, controllability, dropping (paper section 4.2).

The learner's ``models`` (Alg. 1 line 5, "update M_T, L_T, H").  At the
start no model exists and no task: only primitives are controllable.  Every
``analyse_every`` episodes from episode ``analyse_from``:

1. *Score* every active model: its competence (:mod:`sgim.chime.models`) on
   its newest data.
2. *Controllable*: an observable space becomes controllable (an input of
   higher models) once one of its models has held competence >=
   ``controllable_competence`` for ``controllable_hold`` episodes.
3. *Drop* a model whose competence has stayed below ``disable_competence``
   for ``disable_hold`` episodes without rising by ``disable_progress`` over
   that time (useless), or that is *beaten*: it explains less than a share
   ``novelty`` of its own data that the other active models of its output do
   not explain, and one of them scores better on its data.  A data point is
   *explained* by a model when the competence of its error there,
   ``competence(e_n)``, is >= ``keep_competence``; a model's score is its
   competence minus ``context_gain`` per context space (so a model without
   context is preferred at equal fit).
4. *Refine*: a model whose competence is below ``controllable_competence``,
   or has fallen by ``refine_drop`` from its best (new data contradict it),
   tries each candidate context space (and one more once it has one); the
   best variant replaces it when its competence is higher by
   ``context_gain``.
5. *Discover*: for each observable space Omega_j that changed since the last
   analysis and each controllable C_i (primitives or a controllable space,
   never Omega_j, never closing a cycle of the hierarchy), the candidate
   models C_i -> Omega_j in both forms (change, value) are scored without
   context (the value form must beat the change form by ``context_gain``:
   a change model generalises to new places); the best is kept at
   competence >= ``keep_competence``,
   otherwise context spaces are added to each form one at a time (up to ``max_context``)
   while that helps by ``context_gain`` (or reaches the keep threshold).  A
   candidate explaining less than ``min_explained`` of the error of the
   best trivial prediction (no change, the mean change, or the mean value)
   scores 0, however small e is; so does one that applies (has all its
   features observed) at less than half of its output's changes.  A kept candidate must also be new:
   explain a share ``novelty`` of its data that no active model of Omega_j
   explains (else it adds nothing: e.g. robot <- cylinder_rel, a mirror of
   robot <- actions through cylinder_rel = cylinder - robot, is not kept
   once robot <- actions explains the robot's moves).  And its input must be
   commandable on its data: when C_i is a space, its own models must predict
   C_i's change to within half its size, ``e_n <= |delta u_i| / 2``, on at
   least half of the candidate's data points (so
   cylinder <- cylinder_rel, whose input changes with the output itself, is
   not kept: moving cylinder_rel as its model says, by moving the robot,
   does not push).  A pair already tried is
   tried again once its data have grown by ``retry_growth``.  At most
   ``candidates`` candidate scorings per analysis, pairs taken in an order
   drawn from the model set's generator (the paper: "we only verify for
   randomly selected subspaces").

The first kept model of Omega_j makes Omega_j a task (``learner.add_task``)
with its own interest map.  The hierarchy H has an edge Omega_j -> C_i for
each active model and Omega_j -> Omega_k for each ``<k>@start`` context.

Candidate context spaces: every ``<space>@start`` and every context space of
the environment, except those whose value at every reset so far equalled an
observable's value at reset (the observable's start: ``<space>@start``
already covers it).

Every change is an event ``{episode, event, inputs, output, context, form,
competence, model}`` with event in discovered, refined, controllable,
dropped.
"""

from __future__ import annotations

import numpy as np

from .data import Transitions
from .models import (ACTIONS, START, ModelData, ModelSpec, forward_errors, model_competence, start_name,
                     test_rows)
from .planning import Actuator, Planner


class Model:
    """An active or dropped model: its spec, data, competence history and lifecycle marks."""

    def __init__(self, id_: int, spec: ModelSpec, data: ModelData, competence: float, episode: int,
                 parent: int | None = None) -> None:
        self.id = int(id_)
        self.spec = spec
        self.data = data
        self.competence = float(competence)
        self.best = float(competence)
        self.history: list[tuple[int, float]] = [(int(episode), float(competence))]
        self.created = int(episode)
        self.parent = parent
        self.active = True
        self.good_since: int | None = None
        self.low_since: int | None = None
        self.low_start = float(competence)
        self.refined_at = 0   # number of data points when refinement was last tried

    def score(self, gain: float) -> float:
        return self.competence - gain * len(self.spec.context)


class ModelSet:
    """The dynamic task set of CHIME (see the module docstring); ``params`` are the ``chime.*`` keys."""

    def __init__(self, params: dict, seed: int) -> None:
        self.params = dict(params)
        self.rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(4,)))
        self.models: list[Model] = []
        self.events: list[dict] = []
        self.controllable: dict[str, int] = {}     # space -> episode it became controllable
        self.tried: dict[tuple[str, str], int] = {}
        self.alias: dict[str, bool] = {}
        self.last_row = 0
        self._disturbs: dict[tuple[str, str], tuple[int, float]] = {}

    # ------------------------------------------------------------ the hooks
    def start(self, learner) -> None:
        env = learner.env
        keep = self.params.get("observables") or list(env.outcome_spaces)
        self.spaces = {k: v for k, v in env.outcome_spaces.items() if k in keep}
        self.contexts = dict(env.context_spaces)
        self.store = Transitions(self.spaces, self.contexts, env.action_space, self.params["change_tolerance"])
        self.alias = {c: True for c in self.contexts}
        self.gamma = float(learner.gamma)
        self.params["gamma"] = self.gamma

    def update(self, learner, episode: int) -> None:
        """After each episode: analyse every ``analyse_every`` episodes from ``analyse_from``."""
        n = episode + 1
        first, every = self.params["analyse_from"], self.params["analyse_every"]
        if n >= first and (n - first) % every == 0:
            self.analyse(learner, n)

    # ------------------------------------------------------------ recording
    def note_reset(self, context: dict, start: dict) -> None:
        """Keep the env contexts that are not an observable's start value (see the module docstring)."""
        for c in self.alias:
            if self.alias[c]:
                v = np.asarray(context.get(c, np.nan), float)
                sc = self.contexts[c]
                self.alias[c] = any(
                    s.dim == sc.dim and np.array_equal(s.low, sc.low) and np.array_equal(s.high, sc.high)
                    and np.array_equal(np.asarray(start[k], float), v) for k, s in self.spaces.items())

    def recorder(self, episode: int):
        def record(action, before, after, context):
            self.store.add(episode, action, before, after, context)
        return record

    def actuator(self, env, context: dict, budget: int, episode: int | None) -> Actuator:
        """An actuator in ``env``; recording transitions of ``episode`` (training) unless it is None."""
        act = Actuator(env, context, budget, None if episode is None else self.recorder(episode))
        if episode is not None:
            self.note_reset(context, act.state)
        return act

    def run_actions(self, episode: int, actions: np.ndarray, env, context: dict):
        """Execute ``actions`` one primitive at a time, recording each (action-space exploration)."""
        act = self.actuator(env, context, len(actions), episode)
        for a in actions:
            act.act(a)
        return act.result()

    def run_goal(self, episode: int, space: str, goal: np.ndarray, rng: np.random.Generator, noise: float,
                 env, context: dict):
        """Plan towards ``goal`` in closed loop with exploration noise, recording each primitive; one random
        primitive when no model proposes anything (outcome-space exploration)."""
        act = self.actuator(env, context, self.params["max_plan_length"], episode)
        Planner(self, rng, noise).reach(act, space, goal)
        if not act.actions:
            act.act(env.action_space.sample(rng))
        return act.result()

    # ------------------------------------------------------------ exploitation
    def disturbs(self, context: str, output: str) -> float:
        """Share of the transitions that changed ``context`` in which ``output`` changed too (1 without data)."""
        n = self.store.n
        if self._disturbs.get((context, output), (None, None))[0] != n:
            moved = self.store.changed[context][:n]
            both = np.count_nonzero(moved & self.store.changed[output][:n])
            self._disturbs[(context, output)] = (n, both / max(1, np.count_nonzero(moved)) if moved.any() else 1.0)
        return self._disturbs[(context, output)][1]

    def models_of(self, space: str) -> list[Model]:
        return [m for m in self.models if m.active and m.spec.output == space]

    def exploit_means(self, learner, space: str, goals: np.ndarray):
        """For each raw goal, a closed-loop means planning through the models (no noise, no learning);
        None when no model outputs ``space``."""
        from ..procedures import Means

        goals = np.atleast_2d(np.asarray(goals, dtype=float))
        if not self.models_of(space):
            return [None] * len(goals)
        p = learner.env.action_space.dim
        return [Means(np.zeros((0, p)), float("nan"), run=_Exploit(self, space, g)) for g in goals]

    def exploit(self, learner, space: str, goals: np.ndarray):
        """The compound action the plan executes from the learner's current world after a reset (run on a copy
        of the environment); None when no model outputs ``space`` or the plan does nothing."""
        env = learner.env
        out = []
        for means in self.exploit_means(learner, space, goals):
            if means is None:
                out.append(None)
                continue
            copy = env.clone()
            copy.set_state(env.get_state())
            context = copy.reset()
            actions, _ = means.run(copy, context)
            out.append(actions if len(actions) else None)
        return out

    # ------------------------------------------------------------ interest
    def surprise(self, episode: int) -> float:
        """Interest measure of action-space exploration: over the spaces that changed at each primitive of
        ``episode``, the mean of the best competence with which an active model predicted the change
        (0 for a space without a model).  Its progress is the progress of the forward models."""
        rows = self.store.rows_of_episode(episode)
        scores = []
        for k in self.spaces:
            hit = rows[self.store.changed[k][rows]]
            if hit.size == 0:
                continue
            best = np.zeros(hit.size)
            for m in self.models_of(k):
                e = forward_errors(self.store, m.data.refresh(self.store), hit, self.params["neighbours"],
                                   self.params["ridge"])
                best = np.maximum(best, model_competence(e, self.params["slope"]))
            scores.extend(best.tolist())
        return float(np.mean(scores)) if scores else 0.0

    # ------------------------------------------------------------ analysis
    def analyse(self, learner, episode: int) -> None:
        p = self.params
        store = self.store
        changed = [k for k in self.spaces if store.changed[k][self.last_row: store.n].any()]
        self.last_row = store.n
        budget = [p["candidates"]]
        for m in [m for m in self.models if m.active]:
            m.competence = self._competence(m.data)
            m.best = max(m.best, m.competence)
            m.history.append((episode, m.competence))
        self._controllability(episode)
        self._drop(episode)
        self._refine(episode, budget)
        self._discover(learner, episode, changed, budget)

    def _coverage(self, data: ModelData) -> float:
        """Share of the output's changes (where the input changed) at which the model applies, i.e. all its
        features are observed: a context that is missing where the output changes (an event not yet
        happened) makes too narrow a model."""
        return data.total / max(1, self._pair_count(data.spec.input, data.spec.output))

    def _competence(self, data: ModelData, explained: bool = False):
        """Competence on the newest data (leave-one-out); with ``explained``, also the share explained of the
        error of the best trivial prediction: ``1 - e / e_trivial`` (:meth:`_trivial_error`)."""
        data.refresh(self.store)
        if len(data) < max(2, self.params["min_data"]):
            return (0.0, 0.0) if explained else 0.0
        rows = test_rows(data, self.params["window"])
        e = forward_errors(self.store, data, rows, self.params["neighbours"], self.params["ridge"]).mean()
        comp = float(model_competence(e, self.params["slope"]))
        if not explained:
            return comp
        return comp, (1.0 - e / self._trivial_error(data.spec.output, rows)) if len(rows) else 0.0

    def _trivial_error(self, space: str, rows: np.ndarray) -> float:
        """Error of the best trivial prediction of ``space`` at ``rows``: no change, the mean change, or the mean
        value (normalised units)."""
        sp = self.spaces[space]
        after, before = sp.normalise(self.store.after[space][rows]), sp.normalise(self.store.before[space][rows])
        errors = [np.linalg.norm(after - after.mean(axis=0), axis=1).mean()]
        if np.all(np.isfinite(before)):
            change = after - before
            errors += [np.linalg.norm(change, axis=1).mean(), np.linalg.norm(change - change.mean(axis=0), axis=1).mean()]
        return max(float(min(errors)), 1e-12)

    def _score(self, spec: ModelSpec, budget: list[int]) -> tuple[float, ModelData] | None:
        """Competence of a candidate spec on its data, 0 when it explains less than ``min_explained`` of the
        data's spread (None without enough data); costs one unit of budget."""
        data = ModelData(spec, self.params["max_data"]).refresh(self.store)
        if len(data) < self.params["min_data"]:
            return None
        budget[0] -= 1
        comp, explained = self._competence(data, explained=True)
        if explained < self.params["min_explained"] or self._coverage(data) < 0.5:
            comp = 0.0
        return comp, data

    def _errors(self, data: ModelData, rows: np.ndarray) -> np.ndarray:
        return forward_errors(self.store, data.refresh(self.store), rows, self.params["neighbours"], self.params["ridge"])

    def _cross(self, other: Model, rows: np.ndarray) -> float:
        """The score of ``other`` on the given store rows (another model's data)."""
        e = self._errors(other.data, rows).mean()
        return float(model_competence(e, self.params["slope"])) - self.params["context_gain"] * len(other.spec.context)

    def _commandable(self, space: str, data: ModelData) -> float:
        """Share of the test rows of ``data`` where a model of ``space`` predicts that space's change within half
        its size (normalised units)."""
        rows = test_rows(data, self.params["window"])
        sp = self.spaces[space]
        size = np.linalg.norm((self.store.after[space][rows] - self.store.before[space][rows]) / sp.range, axis=1)
        ok = np.zeros(rows.size, dtype=bool)
        for o in self.models_of(space):
            ok |= self._errors(o.data, rows) <= 0.5 * size
        return float(ok.mean()) if rows.size else 0.0

    def _novelty(self, data: ModelData, others: list[Model]) -> float:
        """Share of the data points (test rows) of ``data`` that its model explains and none of ``others`` does."""
        p = self.params
        rows = test_rows(data, p["window"])
        if not rows.size:
            return 0.0
        mine = model_competence(self._errors(data, rows), p["slope"]) >= p["keep_competence"]
        known = np.zeros(rows.size, dtype=bool)
        for o in others:
            known |= model_competence(self._errors(o.data, rows), p["slope"]) >= p["keep_competence"]
        return float(np.mean(mine & ~known))

    def _event(self, episode: int, kind: str, m: Model, **extra) -> None:
        self.events.append({"episode": int(episode), "event": kind, **m.spec.as_dict(),
                            "competence": round(float(m.competence), 4), "model": m.id, **extra})

    def _controllability(self, episode: int) -> None:
        p = self.params
        for m in self.models:
            if not m.active:
                continue
            if m.competence >= p["controllable_competence"]:
                m.good_since = m.history[-1][0] if m.good_since is None else m.good_since
            else:
                m.good_since = None
            space = m.spec.output
            if space not in self.controllable and m.good_since is not None and episode - m.good_since >= p["controllable_hold"]:
                self.controllable[space] = episode
                self._event(episode, "controllable", m)

    def _drop(self, episode: int) -> None:
        p = self.params
        gain = p["context_gain"]
        for m in sorted([m for m in self.models if m.active], key=lambda m: m.score(gain)):
            if m.competence < p["disable_competence"]:
                if m.low_since is None:
                    m.low_since = episode
                    m.low_start = m.competence
                if (episode - m.low_since >= p["disable_hold"]
                        and m.competence - m.low_start < p["disable_progress"]):
                    self._retire(m, episode, "useless")
                    continue
            else:
                m.low_since = None
            others = [o for o in self.models_of(m.spec.output) if o is not m]
            if others and self._novelty(m.data, others) < p["novelty"]:
                rows = test_rows(m.data, p["window"])
                better = [o for o in others if self._cross(o, rows) > m.score(gain)]
                if better:
                    self._retire(m, episode, f"beaten by model {better[0].id}")
        for space in list(self.controllable):
            if not self.models_of(space):
                del self.controllable[space]

    def _retire(self, m: Model, episode: int, reason: str) -> None:
        m.active = False
        self.tried[(m.spec.input, m.spec.output)] = m.data.total
        self._event(episode, "dropped", m, reason=reason)

    # ------------------------------------------------------------ hierarchy
    def edges(self) -> set[tuple[str, str]]:
        """H: (output, used space) for each active model's input and ``@start`` contexts (primitives omitted)."""
        out = set()
        for m in self.models:
            if m.active:
                out |= self._uses(m.spec)
        return out

    def _uses(self, spec: ModelSpec) -> set[tuple[str, str]]:
        used = {spec.input} if spec.input != ACTIONS else set()
        used |= {c[: -len(START)] for c in spec.context if c.endswith(START) and c[: -len(START)] in self.spaces}
        return {(spec.output, u) for u in used if u != spec.output}

    def acyclic_with(self, spec: ModelSpec) -> bool:
        """Whether adding ``spec`` keeps H free of cycles."""
        graph: dict[str, set[str]] = {}
        for a, b in self.edges() | self._uses(spec):
            graph.setdefault(a, set()).add(b)
        state: dict[str, int] = {}

        def cyclic(node: str) -> bool:
            state[node] = 1
            for nxt in graph.get(node, ()):
                if state.get(nxt) == 1 or (state.get(nxt) is None and cyclic(nxt)):
                    return True
            state[node] = 2
            return False

        return not any(state.get(n) is None and cyclic(n) for n in list(graph))

    def context_candidates(self, spec: ModelSpec) -> list[str]:
        names = [start_name(k) for k in self.spaces] + [c for c in self.contexts if not self.alias.get(c, False)]
        return [c for c in names if c not in spec.context]

    def context_dims(self, spec: ModelSpec) -> dict[str, slice]:
        """Column slices of each context space in the model's normalised context vector."""
        out, i = {}, 0
        for name in spec.context:
            k = name[: -len(START)] if name.endswith(START) and name[: -len(START)] in self.spaces else None
            dim = self.spaces[k].dim if k is not None else self.contexts[name].dim
            out[name] = slice(i, i + dim)
            i += dim
        return out

    # ------------------------------------------------------------ refinement
    def _with_context(self, spec: ModelSpec, competence: float, budget: list[int]):
        """Greedy context search from ``spec``: the best variant with one more context space, repeated while
        it improves by ``context_gain`` or reaches ``keep_competence`` (up to ``max_context``).  Returns
        (spec, competence, data) or None."""
        p = self.params
        best = None
        current, comp = spec, competence
        while len(current.context) < p["max_context"] and budget[0] > 0:
            step = None
            for c in self.context_candidates(current):
                if budget[0] <= 0:
                    break
                cand = current.with_context(c)
                if not self.acyclic_with(cand):
                    continue
                got = self._score(cand, budget)
                if got is not None and (step is None or got[0] > step[1]):
                    step = (cand, got[0], got[1])
            if step is None or not (step[1] >= comp + p["context_gain"] or comp < p["keep_competence"] <= step[1]):
                break
            best = step
            current, comp = step[0], step[1]
        return best

    def _refine(self, episode: int, budget: list[int]) -> None:
        p = self.params
        for m in [m for m in self.models if m.active]:
            if budget[0] <= 0:
                return
            weak = m.competence < p["controllable_competence"] or m.competence < m.best - p["refine_drop"]
            if not weak or len(m.spec.context) >= p["max_context"] or m.data.total < p["retry_growth"] * max(m.refined_at, 1):
                continue
            m.refined_at = m.data.total
            found = self._with_context(m.spec, m.competence, budget)
            if found is not None and found[1] >= m.competence + p["context_gain"]:
                spec, comp, data = found
                m.active = False
                new = Model(len(self.models), spec, data, comp, episode, parent=m.id)
                self.models.append(new)
                self._event(episode, "refined", new, replaces=m.id)

    # ------------------------------------------------------------ discovery
    def _form_score(self, spec: ModelSpec, competence: float) -> float:
        """Competence, with ``context_gain`` added for the change form: a change model does not depend on where
        things are (it generalises to a new place, which planning needs), so a value model must be better by
        as much as a context must."""
        return competence + (self.params["context_gain"] if spec.relative else 0.0)

    def _pairs(self, changed: list[str]) -> list[tuple[str, str]]:
        inputs = [ACTIONS] + [k for k in self.spaces if k in self.controllable]
        active = {(m.spec.input, m.spec.output) for m in self.models if m.active}
        pairs = [(i, j) for j in changed for i in inputs if i != j and (i, j) not in active]
        order = self.rng.permutation(len(pairs))
        return [pairs[int(t)] for t in order]

    def _pair_count(self, i: str, j: str) -> int:
        n = self.store.n
        hit = self.store.changed[j][:n]
        if i != ACTIONS:
            hit = hit & self.store.changed[i][:n]
        return int(np.count_nonzero(hit))

    def _discover(self, learner, episode: int, changed: list[str], budget: list[int]) -> None:
        p = self.params
        for i, j in self._pairs(changed):
            if budget[0] <= 0:
                return
            count = self._pair_count(i, j)
            last = self.tried.get((i, j))
            if count < p["min_data"] or (last is not None and count < p["retry_growth"] * last):
                continue
            self.tried[(i, j)] = count
            scored = []
            for relative in (True, False):
                spec = ModelSpec(i, j, (), relative)
                if self.acyclic_with(spec):
                    got = self._score(spec, budget)
                    if got is not None:
                        scored.append((spec, got[0], got[1]))
            if not scored:
                continue
            scored.sort(key=lambda t: -self._form_score(t[0], t[1]))
            spec, comp, data = scored[0]
            if comp < p["keep_competence"] and p["max_context"] > 0:
                found = [f for f in (self._with_context(sp, c, budget) for sp, c, _ in scored) if f is not None]
                if found:
                    spec, comp, data = max(found, key=lambda t: self._form_score(t[0], t[1]))
            if comp < p["keep_competence"]:
                continue
            others = self.models_of(j)
            if others and self._novelty(data, others) < p["novelty"]:
                continue
            if i != ACTIONS and self._commandable(i, data) < 0.5:
                continue
            m = Model(len(self.models), spec, data, comp, episode)
            self.models.append(m)
            self._event(episode, "discovered", m)
            learner.add_task(j)

    # ------------------------------------------------------------ reading
    def summary(self) -> list[dict]:
        """``discovered_models`` of summary.json: every event, in order."""
        return [dict(e) for e in self.events]

    def active_models(self) -> list[dict]:
        return [{**m.spec.as_dict(), "model": m.id, "competence": round(m.competence, 4), "since": m.created,
                 "controllable": m.spec.output in self.controllable} for m in self.models if m.active]


class _Exploit:
    """A closed-loop test means: plan towards ``goal`` in ``env`` without noise and without recording."""

    def __init__(self, models: ModelSet, space: str, goal: np.ndarray) -> None:
        self.models, self.space, self.goal = models, space, goal

    def __call__(self, env, context: dict):
        act = self.models.actuator(env, context, self.models.params["max_plan_length"], None)
        Planner(self.models).reach(act, self.space, self.goal)
        return act.result()
