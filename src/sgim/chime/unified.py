"""SGIM-SAHT's task set: CHIME's models with procedures and teachers in one learner (the paper's future work).

The tasks emerge as CHIME discovers models (:class:`~sgim.chime.modelset.ModelSet`, which this extends);
on each one the interest map chooses among CHIME's two strategies, procedure babbling over the discovered
tasks and each teacher's mimicry and emulation (:mod:`sgim.algorithms`, ``sgim-saht``).

Execution (Alg. 1 line 3, :meth:`UnifiedTasks.execute`): every primitive that any strategy executes is a
transition of the models' data.

* A closed-loop attempt (a CHIME plan) runs as it is.
* A procedure (procedure babbling, emulation of a teacher) reaches its subgoals (C_1, w_1) .. (C_L, w_L) in
  turn, closed loop: subgoal i through the planner from where the robot is, within the
  ``budget - used - (L - 1 - i)`` primitives the budget leaves it (``explore.max_primitives``); when the
  planner proposes no step there (no model, none predicting progress, or the subgoal already held), the
  subgoal's recorded means is resolved then, within the same budget, and replayed
  (:meth:`sgim.procedures.Resolver.resolve` in the context the subgoals before it left: an episode's compound
  action, a nested procedure's, or one random primitive where nothing is known); the paper's procedure
  executes a means of each subgoal, and Setup2's strike is the hand's means replayed where the hand already
  is.  The
  strategy leaves the resolution to the execution (:attr:`closed_loop_procedures`): at the end of a
  Setup3 run the planner stepped for 157 of 158 subgoals, on Setup1 for all, on Setup2 for 70 %, and
  resolving every subgoal beforehand cost a sixth of sgim-saht's episode on Setup3.
  A subgoal reached by the planner records no means (code -1): no recorded procedure is credited through it.
* Any other compound action (mimicry of an action) runs one primitive at a time.

A plan that succeeds becomes a procedure: a plan of outcome-space exploration for w_g in Omega_T that ends
nearer w_g than any outcome the memory held (d < the nearest distance before the episode), in n >= L
primitives, with an active model T <- C whose input C is an observable space (the most competent such), is
recorded as the procedure ((C, c_1), .., (C, c_L)), c_j the value of C after the j-th of L near-equal chunks
of the plan's primitives.  Procedure babbling then finds it (``d * gamma^n`` among T's procedures of spaces
(C, .., C)) and perturbs it: the paper's "optimise directly these sequences".  Every plan of at least L
primitives through such a model, kept or not, is evidence for (C, .., C) in the learned H
(:attr:`sgim.strategies.base.Attempt.decomposition`): its competence counts whether it reached its goal or
not, as a procedure's does.

Exploitation (:meth:`UnifiedTasks.exploit_means`), one chooser per goal, by cost, decided where the test
starts (a closed-loop means):

* a recorded means, replayed: of two kinds of candidates, the least costly (``d * gamma^n``) that started
  from the state where the test starts: the recorded episode of least cost among the k nearest outcomes
  of Omega_T (credited to the procedure of its tree that decomposes T, when one does: a procedure as it
  was executed), and the k nearest recorded prefixes (:meth:`UnifiedTasks.prefix_means`: the first j
  primitives of a recorded episode, whose outcome after them the transitions hold, since every primitive
  is observed; no procedure credited).  Started from this state: every observable within
  ``chime.change_tolerance`` of where it was; replayed open loop in another world a means' d is not known.
  On Setup3 after 1,000 episodes the chooser without this rule replayed recorded episodes for 53 % of the
  robot goals (error 0.139, against 0.005 for the plans alone) and 97 % of cylinder 1's (0.543 against
  0.390).  Without the prefixes, only an episode's last outcome was a means:
  on Setup1 after 25,000 episodes (seed 0) a hand test goal's nearest recorded episode was 0.0030 away
  (3.6 primitives on average), the one of least cost 0.0033, while the transitions held a prefix 0.0017
  away, and the prefix of least cost was 0.0020 (1.9 primitives; SAGG-RIAC's one-primitive memory: 0.0027);
* the plan through the models, in the same units: cost = d_plan * gamma^n_plan, d_plan the distance its
  first step is predicted to leave (the distance now when no model proposes a step) or, when larger, the
  median distance the last ``chime.plan_record`` plans for goals of Omega_T reached, and n_plan the median
  number of primitives they executed (at least 1; :meth:`UnifiedTasks.plan_record`).  The one-step
  prediction alone is no plan's cost: a model through a context (drawing <- hand | pen@start) predicts its
  step as if the context held, and on Setup1 after 2,000 episodes it predicted 0.18-0.55 for drawings the
  plans left at 2.0.  Nor is a distance without its length: compared with replays' d * gamma^n, Setup2's
  tune plans (which reached nothing: d_plan = 2.0) won 10 % of seed 0's tune goals after 25,000 episodes
  from replays of d = 0.39 in 8-10 primitives (cost 2.0-2.7), and left them at 2.0.

The means returned carries the choice made in the reset world of a copy of the learner's environment (its
cost and procedure: the test's shares); where the test starts elsewhere (Setup3) it decides again there.

H merged (:meth:`UnifiedTasks.merged_hierarchy`): ``{task: {space: {"models": m, "procedures": p, "test":
t}}}``, m = 1 for an edge of the models' H (an active model of the task with ``space`` as input or
``@start`` context), p = the summed ``P(best decomposition)`` (:meth:`sgim.hierarchy.Hierarchy.table`) of
the task's procedure pairs of at least ``min_share`` (default 0.5: more likely than not the best) that use
``space``, t = the summed share of the task's test goals solved by such a pair (the test-phase H,
:func:`sgim.hierarchy.learned_hierarchy`; pairs of at least ``min_test`` = 0.1, as in ``hierarchy.png``).
The posterior is dense at first and slow to concentrate: after 3,000 Setup1 episodes every pair of
``hand``'s four had P ~ 0.25, and after 5,000 no drawing pair held more than 0.25, while (pen, pen) solved
24 % of the drawing test goals.
"""

from __future__ import annotations

import numpy as np

from ..competence import length_cost, normalised_distance
from ..memory.index import NNIndex
from ..procedures import Means
from ..spaces import Procedure
from ..strategies.random_action import random_compound
from .models import ACTIONS
from .modelset import ModelSet, _Exploit
from .planning import Actuator, Planner


class UnifiedTasks(ModelSet):
    """CHIME's dynamic task set with closed-loop procedures, kept plans and one exploitation chooser (see the
    module docstring)."""

    closed_loop_procedures = True
    """Procedure strategies leave the subgoals' resolution to :meth:`run_procedure` (see the module docstring)."""

    # ------------------------------------------------------------ execution
    def execute(self, learner, attempt, context: dict):
        if attempt.procedure is not None and attempt.run is None:
            return self.run_procedure(learner, attempt, context)
        if attempt.run is None or "plan" not in attempt.info:
            return super().execute(learner, attempt, context)
        task, goal = attempt.info["plan"]
        first = self.store.n
        before = learner.memory.index[task].nearest_distance(self.spaces[task].normalise(goal))
        actions, obs = attempt.run(learner.env, context)
        procedure = self.plan_procedure(learner, task, first)
        if procedure is not None:
            attempt.decomposition = procedure.spaces
            if float(normalised_distance(self.spaces[task], goal, obs.outcomes[task])) < before:
                attempt.procedure, attempt.means = procedure, (None,) * len(procedure)
        return actions, obs

    def run_procedure(self, learner, attempt, context: dict):
        """The attempt's procedure, each subgoal reached closed loop (see the module docstring); a subgoal with no
        known means gets one random primitive from ``attempt.info["rng"]`` (the strategy's generator)."""
        procedure, resolver, memory = attempt.procedure, learner.resolver, learner.memory
        budget = learner.max_primitives
        act = self.actuator(learner.env, context, budget, learner.episode)
        sources = []
        L = len(procedure)
        with resolver.kept_context():
            for i, (name, goal) in enumerate(zip(procedure.spaces, procedure.goals)):
                allowed = budget - len(act.actions) - (L - 1 - i)
                if allowed < 1:
                    break
                used = len(act.actions)
                if name in self.spaces and self.models_of(name):
                    act.budget = used + allowed
                    Planner(self).reach(act, name, np.asarray(goal, dtype=float))
                    act.budget = budget
                source = None
                if len(act.actions) == used:           # no step planned: the recorded means, resolved now
                    means = resolver.resolve(name, memory.spaces[name].normalise(goal), allowed)
                    if means is None:
                        part = random_compound(learner.env.action_space, 1, attempt.info["rng"])
                    else:
                        part, source = means.actions, means.source
                    for a in part:
                        act.act(a)
                sources.append(source)
                resolver.left_at(name, goal)
        attempt.means = tuple(sources)
        return act.result()

    def plan_procedure(self, learner, task: str, first: int) -> Procedure | None:
        """The procedure ((C, c_1), .., (C, c_L)) that the plan whose transitions start at row ``first`` executed
        (see the module docstring), or None (fewer than L primitives, no model of ``task`` with an observable
        input, or a subgoal without a value)."""
        rows = np.arange(first, self.store.n)
        L = learner.memory.procedure_length
        inputs = [m for m in self.models_of(task) if m.spec.input != ACTIONS]
        if len(rows) < L or not inputs:
            return None
        space = max(inputs, key=lambda m: m.competence).spec.input
        ends = [chunk[-1] for chunk in np.array_split(rows, L)]
        goals = tuple(np.array(self.store.after[space][r], dtype=float) for r in ends)
        if not all(np.all(np.isfinite(g)) for g in goals):
            return None
        return Procedure((space,) * L, goals)

    # ------------------------------------------------------------ exploitation
    def exploit_means(self, learner, space: str, goals: np.ndarray):
        goals = np.atleast_2d(np.asarray(goals, dtype=float))
        sp = learner.env.outcome_spaces[space]
        goals_u = sp.normalise(goals)
        recorded = learner.resolver.best_actions(space, goals_u, learner.max_primitives)
        if not self.models_of(space):
            return recorded
        prefixes = self.prefix_means(space, goals_u, learner.k, learner.max_primitives)
        floor, length = self.plan_record(learner, space)
        env = learner.env.clone()
        env.set_state(learner.env.get_state())
        context = env.reset()
        p = env.action_space.dim
        out = []
        for g, known, more in zip(goals, recorded, prefixes):
            choose = _Choose(self, space, g, ([] if known is None else [known]) + more, floor,
                             self.params.gamma ** length)
            cost = choose.plan_cost(env, context)
            replay = choose.replay(env, context, cost)
            if replay is not None:
                out.append(Means(replay.actions, replay.cost, replay.procedure, run=choose, source=replay.source))
            else:
                out.append(Means(np.zeros((0, p)), cost, run=choose))
        return out

    def prefix_means(self, space: str, goals_u: np.ndarray, k: int, budget: int) -> list[list[Means]]:
        """For each normalised goal of ``space``, the recorded prefixes among its ``k`` nearest by outcome, each a
        means of cost d * gamma^j: the first j primitives of a recorded episode (of at most ``budget``), whose
        j-th moved ``space`` to the outcome the transitions recorded after it, from the episode's start
        (``source``: its episode id; no procedure credited: a procedure's outcome is its whole episode's).
        An episode's last primitive is its own outcome, which the memory holds with its credit: only strict
        prefixes are given here."""
        store = self.store
        n = store.n
        rows = np.flatnonzero(store.changed[space][:n])
        episode = store.episode[:n]
        if rows.size:
            first = np.searchsorted(episode, episode[rows])          # episodes are recorded in order
            last = np.searchsorted(episode, episode[rows], side="right") - 1
            length = rows - first + 1
            keep = (rows < last) & (length <= budget)
            rows, first, length = rows[keep], first[keep], length[keep]
        if rows.size == 0:
            return [[] for _ in goals_u]
        sp = self.spaces[space]
        index = NNIndex(sp.dim)
        index.add_many(sp.normalise(store.after[space][rows]), np.arange(rows.size), whole=True)
        dist, found = index.query(np.atleast_2d(goals_u), k)
        out = []
        for d, js in zip(dist, found):
            out.append([Means(store.action[first[j]: rows[j] + 1].copy(), float(length_cost(di, length[j], self.params.gamma)),
                              source=int(episode[rows[j]])) for di, j in zip(d, js)])
        return out

    def same_start(self, episode: int, state: dict) -> bool:
        """Whether every observable of ``state`` is where it was at the start of ``episode`` (within
        ``change_tolerance`` of its range; no value is equal to no value)."""
        store = self.store
        row = int(np.searchsorted(store.episode[: store.n], int(episode)))   # episodes are recorded in order
        if row >= store.n or store.episode[row] != int(episode):
            return False
        for k, sp in self.spaces.items():
            was = np.asarray(store.before[k][row], dtype=float)
            now = np.asarray(state[k], dtype=float)
            if not np.array_equal(np.isnan(was), np.isnan(now)):
                return False
            ok = ~np.isnan(was)
            if np.any(np.abs(was[ok] - now[ok]) / sp.range[ok] > self.params.change_tolerance):
                return False
        return True

    def plan_record(self, learner, space: str) -> tuple[float, float]:
        """(d, n): the median distance d = -kappa ln comp(w_g) that the last ``plan_record`` plans
        (outcome-space exploration) for goals of ``space`` reached, and the median number of primitives they
        executed (at least 1); (0, 1) before any."""
        m = learner.memory
        if "outcome_space_exploration" not in m.strategy_names:
            return 0.0, 1.0
        n = m.n
        mine = np.flatnonzero((m.strategy[:n] == m.strategy_names.index("outcome_space_exploration"))
                              & (m.task[:n] == m.names.index(space)))[-self.params.plan_record:]
        if mine.size == 0:
            return 0.0, 1.0
        d = float(np.median(-learner.scale * np.log(np.maximum(m.competence[mine], 1e-300))))
        return d, max(1.0, float(np.median(m.n_primitives[mine])))

    # ------------------------------------------------------------ H
    def merged_hierarchy(self, learner, test_pairs: dict | None = None, min_share: float = 0.5,
                         min_test: float = 0.1) -> dict[str, dict[str, dict[str, float]]]:
        """H of the models and of the procedures in one graph (see the module docstring)."""
        out: dict[str, dict[str, dict[str, float]]] = {}

        def entry(task: str, used: str) -> dict[str, float]:
            return out.setdefault(task, {}).setdefault(used, {"models": 0.0, "procedures": 0.0, "test": 0.0})

        for task, used in sorted(self.edges()):
            entry(task, used)["models"] = 1.0
        # with two tasks each has one candidate pair, P(best) = 1 whatever it did: it says nothing
        learned = learner.hierarchy.table(learner.tasks) if len(learner.tasks) > 2 else {}
        for key, table, least in (("procedures", learned, min_share),
                                  ("test", test_pairs or {}, min_test)):
            for task, pairs in table.items():
                for pair, share in pairs.items():
                    if share < least:
                        continue
                    for used in dict.fromkeys(pair.split(",")):
                        if used != task:
                            e = entry(task, used)
                            e[key] = round(e[key] + float(share), 4)
        return out


class _Choose:
    """The exploitation chooser of one goal, decided in the world where the test starts: replay the least
    costly of the recorded ``candidates`` (each of cost d * gamma^n: the recorded episode, the recorded
    prefixes) that started from this very state, when it costs no more than the plan, else plan through the
    models (cost: the larger of the predicted first step and ``floor``, times ``penalty`` = gamma^n_plan)."""

    def __init__(self, models: UnifiedTasks, space: str, goal: np.ndarray, candidates: list[Means], floor: float,
                 penalty: float = 1.0) -> None:
        self.models, self.space, self.goal = models, space, goal
        self.candidates = sorted(candidates, key=lambda m: m.cost)   # stable: the recorded episode first at a tie
        self.floor, self.penalty = float(floor), float(penalty)

    def plan_cost(self, env, context: dict) -> float:
        act = Actuator(env, context, self.models.params.max_plan_length)
        d_now, prop = Planner(self.models).next_step(self.space, act, self.goal)
        return self.penalty * max(self.floor, d_now if prop is None else min(d_now, float(prop.predicted)))

    def replay(self, env, context: dict, plan_cost: float | None = None) -> Means | None:
        """The recorded candidate replayed here, or None (``plan_cost``: the plan's, when already known)."""
        state = env.observe().outcomes
        for known in self.candidates:
            if self.models.same_start(known.source, state):
                if known.cost <= (self.plan_cost(env, context) if plan_cost is None else plan_cost):
                    return known
                return None
        return None

    def __call__(self, env, context: dict):
        known = self.replay(env, context)
        if known is not None:
            return known.actions, env.execute(known.actions)
        return _Exploit(self.models, self.space, self.goal)(env, context)
