"""CHIME's execution and planning: reach a goal through the discovered models, in closed loop (paper section 4.2).

Execution (the paper's "execute a sequence of controllables"): to reach a
goal w in Omega_j, pick a model of Omega_j and invert it to a controllable c
(:mod:`sgim.chime.inverse`); if c is a primitive, execute it; otherwise c
is a subgoal of the input space, reached the same way, recursively (so a
``cylinder1_rel`` target is reached through ``cylinder1_rel <- robot``, then
the robot's model).  When the goal is out of reach of one step, the planner
chains steps: after every primitive it observes the world and plans again
from there (closed loop), until the goal is reached, no model predicts
progress, the actual distance stops decreasing twice, or the episode has
used ``max_plan_length`` primitives.

A step through a context ("go behind the object, then push") first reaches
each context of the proposal (a subgoal, at most ``subgoal_steps`` steps,
*protecting* the output), then plans the step again directly from the
context actually reached (the push from where the robot is, not the one
recorded); without a trusted direct step it plans again from scratch.  A
context not reached within ``context_tolerance`` is not proposed again in
the plan (behind an object at a wall is out of the world).

A model's input is applied in one step (a model maps one primitive's
change).  While a context is being reached the output must stay put: a
primitive is compared with primitives towards detour waypoints by the
models' one-step simulation (:meth:`Planner.predict_change`, inputs first
through the hierarchy), predicted progress plus ``protect_weight`` times the
predicted change of the protected output.

Proposals of every active model of Omega_j that predict progress (a
distance to the goal at least ``reach_tolerance`` below the current one)
are compared by their score (:mod:`sgim.chime.inverse`) and the best one is
executed: a better-scored step predicting less progress does not hide them.
With a ``trace`` list on the model set, every context reached (``("context",
space, raw distance to its target)``) and every step of a model (``("step",
output, whether the output changed)``) is appended to it.
"""

from __future__ import annotations

import numpy as np

from ..competence import normalised_distance
from .inverse import Proposal, context_now, propose, propose_direct
from ..spaces import norms
from .models import ACTIONS, beside


class Actuator:
    """Runs primitives one at a time in ``env`` and keeps what the robot observes (``state``); with ``record``,
    each primitive is given to ``record(action, before, after, context)`` (training only)."""

    def __init__(self, env, context: dict, budget: int, record=None) -> None:
        self.env = env
        self.context = dict(context or {})
        self.obs = env.observe()
        self.state = self.obs.outcomes
        self.budget = int(budget)
        self.record = record
        self.actions: list[np.ndarray] = []

    @property
    def left(self) -> int:
        return self.budget - len(self.actions)

    def act(self, a: np.ndarray) -> None:
        a = self.env.action_space.clip(np.asarray(a, dtype=float))
        before = self.state
        self.obs = self.env.execute(a[None])
        if self.record is not None:
            self.record(a, before, self.obs.outcomes, self.context)
        self.state = self.obs.outcomes
        self.actions.append(a)

    def result(self):
        """(compound action executed, final observation)."""
        p = self.env.action_space.dim
        return np.asarray(self.actions, dtype=float).reshape(-1, p), self.obs


class Planner:
    """Closed-loop reaching through a :class:`~sgim.chime.modelset.ModelSet` (see the module docstring).
    ``rng`` and ``noise`` perturb primitives during exploration (Gaussian, ``noise`` of the action range)."""

    def __init__(self, models, rng: np.random.Generator | None = None, noise: float = 0.0) -> None:
        self.models = models
        self.p = models.params
        self.rng = rng
        self.noise = float(noise)
        self.failed: set[tuple[int, int]] = set()   # (model, data point) whose context this plan failed to reach

    # -------------------------------------------------------------- reaching
    def reach(self, act: Actuator, space: str, goal: np.ndarray, depth: int = 0, steps: int | None = None,
              protect: tuple[str, ...] = ()) -> None:
        """Act until ``space`` is at ``goal`` (raw), as far as the models and the budget allow, disturbing the
        ``protect`` spaces as little as the models predict possible."""
        sp = self.models.spaces[space]
        goal = sp.clip(np.asarray(goal, dtype=float))
        stalls, done = 0, 0
        while act.left > 0 and (steps is None or done < steps) and depth <= len(self.models.spaces):
            d_now, best = self.next_step(space, act, goal)
            if best is None:
                return
            used = len(act.actions)
            if best.context_goal:
                for name, target in best.context_goal.items():
                    self.reach(act, name, target, depth + 1, steps=self.p.subgoal_steps, protect=protect + (space,))
                    self._trace("context", name, float(np.linalg.norm(np.asarray(act.state[name]) - target)))
                    if normalised_distance(self.models.spaces[name], target, act.state[name]) > self.p.context_tolerance:
                        self.failed.add((best.model.id, best.source))
                best = self.propose(best.model, act, goal, direct_only=True)
            if best is not None:
                self.apply(act, best, space, goal, depth, protect)
            if len(act.actions) == used:
                return
            done += 1
            d_after = float(normalised_distance(sp, goal, act.state[space]))
            stalls = stalls + 1 if d_after >= d_now - 1e-9 else 0
            if stalls >= 2:
                return

    def next_step(self, space: str, act: Actuator, goal: np.ndarray) -> tuple[float, Proposal | None]:
        """The normalised distance of ``space`` to the raw ``goal`` now, and the best proposal predicting progress
        (a distance at least ``reach_tolerance`` below it); None when the goal is reached or none does."""
        d_now = float(normalised_distance(self.models.spaces[space], goal, act.state[space]))
        if d_now <= self.p.reach_tolerance:
            return d_now, None
        return d_now, self.best_proposal(space, act, goal, d_now - self.p.reach_tolerance)

    def propose(self, model, act: Actuator, goal: np.ndarray, direct_only: bool = False,
                within: float = np.inf) -> Proposal | None:
        return propose(self.models, model, act.state, act.context, goal, direct_only, self.failed, within)

    def best_proposal(self, space: str, act: Actuator, goal: np.ndarray, within: float = np.inf) -> Proposal | None:
        """The best-scored proposal of the models of ``space`` among those predicting a distance below ``within``
        (a step that predicts less progress than that is no candidate, however well it scores)."""
        best = None
        for m in self.models.models_of(space):
            prop = self.propose(m, act, goal, within=within)
            if prop is not None and (best is None or prop.score < best.score):
                best = prop
        return best

    def apply(self, act: Actuator, prop: Proposal, space: str, goal: np.ndarray, depth: int,
              protect: tuple[str, ...] = ()) -> None:
        """Apply a proposal's input in one step: execute it (a primitive) or reach it (a subgoal of the input
        space).  A primitive that the models predict to disturb a ``protect`` space is compared with detours
        (see :meth:`detour`)."""
        if act.left <= 0:
            return
        spec = prop.model.spec
        before = np.array(act.state[space], dtype=float)
        if spec.input == ACTIONS:
            a = act.env.action_space.denormalise(prop.input)
            if protect:
                a = self.detour(act, prop, space, goal, a, protect)
            act.act(self._perturb(act.env.action_space, a))
        else:
            sp = self.models.spaces[spec.input]
            if spec.relative:
                target = sp.clip(np.asarray(act.state[spec.input], float) + prop.input * sp.range)
            else:
                target = sp.denormalise(prop.input)
            self.reach(act, spec.input, target, depth + 1, steps=1, protect=protect)
        moved = np.abs((np.asarray(act.state[space], float) - before) / self.models.spaces[space].range).max()
        self._trace("step", space, bool(moved > self.p.change_tolerance))

    def detour(self, act: Actuator, prop: Proposal, space: str, goal: np.ndarray, a: np.ndarray,
               protect: tuple[str, ...]) -> np.ndarray:
        """Going around: when the models predict that the primitive ``a`` towards ``goal`` of ``space`` changes a
        protected space (by more than ``change_tolerance``), it is compared with primitives towards waypoints
        beside the straight path (its midpoint moved perpendicularly by half and by all of the path's length,
        on both sides, in the first two coordinates), each scored by its predicted distance to the goal plus
        ``protect_weight`` times the predicted change of the protected spaces; the best is returned."""
        if not (self._disturbance(act, a[None, :], protect) > 0.0).any():
            return a
        sp = self.models.spaces[space]
        now, g = sp.normalise(act.state[space]), sp.normalise(goal)
        actions, dist = [a], [prop.predicted]
        if now.size >= 2 and np.isfinite(now).all():
            d = g - now
            perp = np.zeros_like(d)
            perp[0], perp[1] = -d[1], d[0]
            ways = np.clip(now[None, :] + 0.5 * d[None, :] + np.array([0.5, -0.5, 1.0, -1.0])[:, None] * perp, 0.0, 1.0)
            for wp in propose_direct(self.models, prop.model, act.state, act.context, sp.denormalise(ways)):
                if wp is not None:
                    actions.append(act.env.action_space.denormalise(wp.input))
                    dist.append(np.nan)
        if len(actions) == 1:                    # no waypoint to compare with
            return a
        actions = np.asarray(actions)
        moved = self.predict_change(space, act, actions[1:])
        after = now[None, :] + (moved if moved is not None else 0.0)
        dist = np.concatenate([dist[:1], norms(after - g, 1)])
        cost = dist + self.p.protect_weight * self._disturbance(act, actions, protect, tolerance=0.0)
        return actions[int(np.argmin(cost))]

    def _disturbance(self, act: Actuator, actions: np.ndarray, protect: tuple[str, ...], tolerance=None) -> np.ndarray:
        """Summed predicted change (norm, normalised) of the ``protect`` spaces for each primitive; with the
        default tolerance, only changes of more than ``change_tolerance`` in some coordinate count."""
        tol = self.p.change_tolerance if tolerance is None else tolerance
        total = np.zeros(len(actions))
        for k in protect:
            c = self.predict_change(k, act, actions)
            if c is not None:
                total += np.where(np.abs(c).max(axis=1) > tol, norms(c, 1), 0.0)
        return total

    def predict_change(self, space: str, act: Actuator, actions: np.ndarray, depth: int = 0) -> np.ndarray | None:
        """The change of ``space`` (normalised, (m, dim)) that the models predict for each primitive of
        ``actions`` (m, p) from the current state (their best guess, also where their data are sparse):
        through its most competent model whose input is the primitive or a space predicted the same way;
        None when no model can tell."""
        if depth > len(self.models.spaces) or not len(actions):
            return None
        ms = self.models
        sp = ms.spaces[space]
        for m in sorted(ms.models_of(space), key=lambda m: -m.competence):
            spec, data = m.spec, m.data
            if len(data) < 2:
                continue
            s = context_now(ms, spec, act.state, act.context)
            if spec.input == ACTIONS:
                c = act.env.action_space.normalise(actions)
            else:
                dc = self.predict_change(spec.input, act, actions, depth + 1)
                if dc is None:
                    continue
                c = dc if spec.relative else ms.spaces[spec.input].normalise(act.state[spec.input])[None, :] + dc
            if not (np.isfinite(s).all() and np.isfinite(c).all()):
                continue
            pred = data.predict(beside(s, c), self.p.neighbours, self.p.ridge)[0]
            return pred if spec.relative else pred - sp.normalise(act.state[space])[None, :]
        return None

    def _perturb(self, action_space, a: np.ndarray) -> np.ndarray:
        if self.rng is None or self.noise <= 0:
            return a
        return action_space.clip(a + self.rng.normal(0.0, 1.0, a.shape) * (self.noise * action_space.range))

    def _trace(self, *event) -> None:
        if self.models.trace is not None:
            self.models.trace.append(event)
