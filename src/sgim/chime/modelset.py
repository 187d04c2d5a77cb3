"""CHIME's dynamic set of models, the learner's ``models`` (paper Alg. 1 line 5, "update M_T, L_T, H").

At the start no model exists and no task: only primitives are controllable.
After every episode the data of the active models take in its transitions
(:mod:`sgim.chime.data`); every ``analyse_every`` episodes from episode
``analyse_from`` the analysis (:mod:`sgim.chime.discovery`) scores, drops,
refines and discovers models.  The first kept model of Omega_j makes Omega_j
a task (``learner.add_task``) with its own interest map; a space whose last model is dropped leaves
the task set (``learner.remove_task``) until a model of it is found again.  The hierarchy H of
the active models is :mod:`sgim.chime.hierarchy`.

Candidate context spaces: every ``<space>@start`` and every context space of
the environment, except those whose value at every reset so far equalled an
observable's value at reset (the observable's start: ``<space>@start``
already covers it).

Every change is an event ``{episode, event, inputs, output, context, form,
competence, model}`` with event in discovered, refined, controllable,
dropped.

The five hooks of a dynamic task set are ``start``, ``update``, ``execute``,
``exploit_means`` and ``exploit``.
"""

from __future__ import annotations

import contextlib

import numpy as np

from . import hierarchy
from .data import ModelData, Transitions
from .discovery import Analysis
from .models import ACTIONS, ModelSpec, start_name, started
from .params import Params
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
        """Competence minus ``gain`` per context space (a model without context is preferred at equal fit)."""
        return self.competence - gain * len(self.spec.context)


class ModelSet:
    """The dynamic task set of CHIME (see the module docstring).  ``trace``: a list to collect the planner's
    steps (see :mod:`sgim.chime.planning`), or None."""

    trace: list | None = None
    _checkpoint_transient = ("_boxes",)   # derived from the spaces: measured again after a checkpoint is loaded

    def __init__(self, params: Params, seed: int) -> None:
        self.params = params
        self.rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(4,)))
        self.models: list[Model] = []
        self.events: list[dict] = []
        self.controllable: dict[str, int] = {}     # space -> episode it became controllable
        self.alias: dict[str, bool] = {}
        self.analysis = Analysis(self)
        self._stats: dict[tuple, float] = {}       # disturbs and step_size, measured again at each analysis
        self._boxes: dict[str, list[str]] = {}     # context -> the observables of the same box (see note_reset)

    def _checkpoint_restore(self) -> None:
        self._boxes = {}

    # ------------------------------------------------------------ the hooks
    def start(self, learner) -> None:
        env = learner.env
        keep = self.params.observables or list(env.outcome_spaces)
        self.spaces = {k: v for k, v in env.outcome_spaces.items() if k in keep}
        self.contexts = dict(env.context_spaces)
        self.store = Transitions(self.spaces, self.contexts, env.action_space, self.params.change_tolerance)
        self.alias = {c: True for c in self.contexts}
        self._boxes = {}

    def update(self, learner, episode: int) -> None:
        """After each episode: the active models learn its transitions; analyse every ``analyse_every``
        episodes from ``analyse_from``."""
        for m in self.active():
            m.data.refresh(self.store)
        n = episode + 1
        first, every = self.params.analyse_from, self.params.analyse_every
        if n >= first and (n - first) % every == 0:
            self.analysis.analyse(learner, n)

    def execute(self, learner, attempt, context: dict):
        """Alg. 1 line 3: a closed-loop attempt by its ``run``; any other compound action one primitive at a
        time, each recorded as a transition of the episode."""
        if attempt.run is not None:
            return attempt.run(learner.env, context)
        return self.run_actions(learner.episode, attempt.actions, learner.env, context)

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
        of the environment), None where no model outputs ``space`` or the plan is empty."""
        env = learner.env
        out = []
        for means in self.exploit_means(learner, space, goals):
            if means is None or means.run is None:      # nothing known, or a recorded episode (sgim-saht)
                out.append(None if means is None else means.actions)
                continue
            copy = env.clone()
            copy.set_state(env.get_state())
            context = copy.reset()
            actions, _ = means.run(copy, context)
            out.append(actions if len(actions) else None)
        return out

    # ------------------------------------------------------------ recording
    def note_reset(self, context: dict, start: dict) -> None:
        """Keep the env contexts that are not an observable's start value (see the module docstring)."""
        for c in self.alias:
            if self.alias[c]:
                v = np.asarray(context.get(c, np.nan), float)
                self.alias[c] = any(np.array_equal(np.asarray(start[k], float), v) for k in self._same_box(c))

    def _same_box(self, c: str) -> list[str]:
        """The observables whose box is that of the context space ``c`` (the candidates of its alias)."""
        if c not in self._boxes:
            sc = self.contexts[c]
            self._boxes[c] = [k for k, s in self.spaces.items() if s.dim == sc.dim and np.array_equal(s.low, sc.low)
                              and np.array_equal(s.high, sc.high)]
        return self._boxes[c]

    def actuator(self, env, context: dict, budget: int, episode: int | None) -> Actuator:
        """An actuator in ``env``; recording transitions of ``episode`` (training) unless it is None."""
        record = None
        if episode is not None:
            def record(action, before, after, ctx):
                self.store.add(episode, action, before, after, ctx)
        act = Actuator(env, context, budget, record)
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
        act = self.actuator(env, context, self.params.max_plan_length, episode)
        Planner(self, rng, noise).reach(act, space, goal)
        if not act.actions:
            act.act(env.action_space.sample(rng))
        return act.result()

    @contextlib.contextmanager
    def test_phase(self):
        """A test phase leaves no trace: the caches its queries fill lazily (each model's local fits, spread and
        outputs index, the statistics measured since the last analysis) are put back after it, so that a run
        learns the same with or without evaluations (the fits of a point are kept until the data grow by a
        tenth: one computed for a test query would be used in training instead of one computed later)."""
        saved = [(m.data, m.data.query_caches()) for m in self.models]
        stats = dict(self._stats)
        try:
            yield
        finally:
            for data, caches in saved:
                data.restore_query_caches(caches)
            self._stats = stats

    # ------------------------------------------------------------ reading
    def active(self) -> list[Model]:
        return [m for m in self.models if m.active]

    def models_of(self, space: str) -> list[Model]:
        return [m for m in self.models if m.active and m.spec.output == space]

    def disturbs(self, context: str, output: str) -> float:
        """Share of the transitions that changed ``context`` in which ``output`` changed too (1 without data)."""
        key = ("disturbs", context, output)
        if key not in self._stats:
            n = self.store.n
            moved = self.store.changed[context][:n]
            both = np.count_nonzero(moved & self.store.changed[output][:n])
            self._stats[key] = both / max(1, np.count_nonzero(moved)) if moved.any() else 1.0
        return self._stats[key]

    def step_size(self, space: str) -> float:
        """Typical change of ``space`` in one primitive: the median normalised change over the transitions that
        changed it (the newest ``max_data`` of them; 1 without data)."""
        key = ("step", space)
        if key not in self._stats:
            store, sp = self.store, self.spaces[space]
            rows = np.flatnonzero(store.changed[space][: store.n])[-self.params.max_data:]
            d = np.linalg.norm((store.after[space][rows] - store.before[space][rows]) / sp.range, axis=1)
            d = d[np.isfinite(d)]
            self._stats[key] = max(float(np.median(d)), 1e-9) if d.size else 1.0
        return self._stats[key]

    def forget(self) -> None:
        """Before an analysis: measure the statistics again."""
        self._stats = {}

    def edges(self) -> set[tuple[str, str]]:
        """H: (output, used space) for each active model's input and ``@start`` contexts (primitives omitted)."""
        return hierarchy.edges([m.spec for m in self.active()], self.spaces)

    def acyclic_with(self, spec: ModelSpec) -> bool:
        """Whether adding ``spec`` keeps H free of cycles."""
        return hierarchy.acyclic(self.edges() | hierarchy.uses(spec, self.spaces))

    def context_candidates(self, spec: ModelSpec) -> list[str]:
        names = [start_name(k) for k in self.spaces] + [c for c in self.contexts if not self.alias.get(c, False)]
        return [c for c in names if c not in spec.context]

    def context_dims(self, spec: ModelSpec) -> dict[str, slice]:
        """Column slices of each context space in the model's normalised context vector."""
        out, i = {}, 0
        for name in spec.context:
            k = started(name)
            dim = self.spaces[k].dim if k in self.spaces else self.contexts[name].dim
            out[name] = slice(i, i + dim)
            i += dim
        return out

    def summary(self) -> list[dict]:
        """``discovered_models`` of summary.json: every event, in order."""
        return [dict(e) for e in self.events]

    def active_models(self) -> list[dict]:
        return [{**m.spec.as_dict(), "model": m.id, "competence": round(m.competence, 4), "since": m.created,
                 "controllable": m.spec.output in self.controllable} for m in self.active()]

    def add(self, spec: ModelSpec, data: ModelData, competence: float, episode: int, parent: int | None = None) -> Model:
        """A new active model (discovered, or refined from ``parent``)."""
        m = Model(len(self.models), spec, data, competence, episode, parent)
        self.models.append(m)
        return m

    def event(self, episode: int, kind: str, m: Model, **extra) -> None:
        self.events.append({"episode": int(episode), "event": kind, **m.spec.as_dict(),
                            "competence": round(float(m.competence), 4), "model": m.id, **extra})


class _Exploit:
    """A closed-loop test means: plan towards ``goal`` in ``env`` without noise and without recording."""

    def __init__(self, models: ModelSet, space: str, goal: np.ndarray) -> None:
        self.models, self.space, self.goal = models, space, goal

    def __call__(self, env, context: dict):
        act = self.models.actuator(env, context, self.models.params.max_plan_length, None)
        Planner(self.models).reach(act, self.space, self.goal)
        return act.result()
