"""CHIME's execution and planning: reach a goal through the discovered models, in closed loop (paper section 4.2).

Execution (the paper's "execute a sequence of controllables"): to reach a
goal w in Omega_j, pick a model of Omega_j and invert it to a controllable c;
if c is a primitive, execute it; otherwise c is a subgoal of the input
space, reached the same way, recursively.  When the goal is out of reach of
one step, the planner chains steps: after every primitive it observes the
world and plans again from there (closed loop), until the goal is reached,
no model predicts progress, the actual distance stops decreasing twice, or
the episode has used ``max_plan_length`` primitives.

Inverse of a model (in its normalised units, :mod:`sgim.chime.models`), for
the current context s and the wanted output y* (the goal itself for a
*value* model, the change ``u(w) - u(w_now)`` for a *change* model), aiming
at y* itself and at half of the way there (successive, gentler steps: in
Setup3 a big push is a kick whose outcome is hard to predict):

* direct: the ``k / 2`` data points nearest (s, y*) in (context, output);
  each one's input c_n is moved by a local linear step (Jacobian J of the
  forward model at (s, c_n)): ``c = c_n + (J J^T + mu I)^-1 J (y* - M(s,
  c_n))`` (at most the neighbourhood's radius), and the c whose prediction
  M(s, c) is nearest y* is proposed.  A prediction is trusted only where the
  model has data: when the mean distance from (s, c) to its k nearest data
  points is at most ``trust`` times the model's typical one
  (:meth:`~sgim.chime.models.ModelData.spread`); otherwise there is no
  direct proposal (a push is not predicted from far away);
* through the context ("going around the object first"): for the context
  spaces that are observables with models and that can be reached *without
  disturbing the output* (the output changed in less than ``disturbance`` of
  the transitions that changed the context space), the data point whose
  output is nearest y* among those matching the other context spaces gives
  a context to reach first (a subgoal per such space, at most
  ``subgoal_steps`` steps each, *protecting* the output: see below), then
  that data point's input is applied again (a change model: the same push
  from the same place), or, for a value model (whose recorded input is a
  place of another world), its direct step from the context reached: the
  plan "go around the object, then push"; the planner then plans again.

A model's input is applied in one step (a model maps one primitive's
change).  While a context is being reached the output must stay put: a
primitive is compared with primitives towards detour waypoints by the
models' one-step simulation (:meth:`Planner.predict_change`, inputs first
through the hierarchy), predicted progress plus ``protect_weight`` times the
predicted change of the protected output.

Proposals of every active model of Omega_j are compared by their predicted
distance to the goal plus the local noise of the prediction (the root mean
square residual of the local linear fit it comes from), times ``gamma^n``
(n = 1 for a direct step, 2 through a context); the best one is executed
when it predicts progress.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..competence import normalised_distance
from .models import ACTIONS, START, local_linear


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


@dataclass
class Proposal:
    """One step towards a goal: the model, its predicted normalised distance to the goal after the step, the
    normalised input to apply, and contexts to reach first (raw, per space; None for a direct step)."""

    model: object
    predicted: float
    score: float
    input: np.ndarray
    context_goal: dict | None = None


class Planner:
    """Closed-loop reaching through a :class:`~sgim.chime.discovery.ModelSet` (see the module docstring).
    ``rng`` and ``noise`` perturb primitives during exploration (Gaussian, ``noise`` of the action range)."""

    def __init__(self, models, rng: np.random.Generator | None = None, noise: float = 0.0) -> None:
        self.models = models
        self.rng = rng
        self.noise = float(noise)
        p = models.params
        self.k = p["neighbours"]
        self.ridge = p["ridge"]
        self.ctx_tol = p["context_tolerance"]
        self.reach_tol = p["reach_tolerance"]
        self.gamma = p["gamma"]
        self.sub_steps = p["subgoal_steps"]
        self.trust = p["trust"]
        self.protect_weight = p["protect_weight"]

    # -------------------------------------------------------------- reaching
    def reach(self, act: Actuator, space: str, goal: np.ndarray, depth: int = 0, steps: int | None = None,
              protect: tuple[str, ...] = ()) -> None:
        """Act until ``space`` is at ``goal`` (raw), as far as the models and the budget allow, disturbing the
        ``protect`` spaces as little as the models predict possible."""
        sp = self.models.spaces[space]
        goal = sp.clip(np.asarray(goal, dtype=float))
        stalls, done = 0, 0
        while act.left > 0 and (steps is None or done < steps) and depth <= len(self.models.spaces):
            d_now = float(normalised_distance(sp, goal, act.state[space]))
            if d_now <= self.reach_tol:
                return
            best = self.best_proposal(space, act, goal)
            if best is None or best.predicted >= d_now - self.reach_tol:
                return
            used = len(act.actions)
            if best.context_goal:
                for name, target in best.context_goal.items():
                    self.reach(act, name, target, depth + 1, steps=self.sub_steps, protect=protect + (space,))
                if not best.model.spec.relative:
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

    def best_proposal(self, space: str, act: Actuator, goal: np.ndarray) -> Proposal | None:
        best = None
        for m in self.models.models_of(space):
            prop = self.propose(m, act, goal)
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
        if spec.input == ACTIONS:
            a = act.env.action_space.denormalise(prop.input)
            if protect and not prop.context_goal:
                a = self.detour(act, prop, space, goal, a, protect)
            act.act(self._perturb(act.env.action_space, a))
            return
        sp = self.models.spaces[spec.input]
        if spec.relative:
            target = sp.clip(np.asarray(act.state[spec.input], float) + prop.input * sp.range)
        else:
            target = sp.denormalise(prop.input)
        self.reach(act, spec.input, target, depth + 1, steps=1, protect=protect)

    def detour(self, act: Actuator, prop: Proposal, space: str, goal: np.ndarray, a: np.ndarray,
               protect: tuple[str, ...]) -> np.ndarray:
        """Going around: the primitive ``a`` towards ``goal`` of ``space`` against primitives towards waypoints
        beside the straight path (its midpoint moved perpendicularly by half and by all of the path's length,
        on both sides, in the first two coordinates), each scored by its predicted distance to the goal plus
        ``protect_weight`` times the predicted change of the protected spaces; the best is returned."""
        sp = self.models.spaces[space]
        now, g = sp.normalise(act.state[space]), sp.normalise(goal)
        candidates = [(a, prop.predicted)]
        if now.size >= 2 and np.all(np.isfinite(now)):
            d = g - now
            perp = np.zeros_like(d)
            perp[0], perp[1] = -d[1], d[0]
            for f in (0.5, -0.5, 1.0, -1.0):
                w = np.clip(now + 0.5 * d + f * perp, 0.0, 1.0)
                wp = self.propose(prop.model, act, sp.denormalise(w))
                if wp is not None and wp.context_goal is None:
                    aw = act.env.action_space.denormalise(wp.input)
                    moved = self.predict_change(space, act, aw)
                    after = now + (moved if moved is not None else 0.0)
                    candidates.append((aw, float(np.linalg.norm(after - g))))
        best, best_cost = a, np.inf
        for cand, dist in candidates:
            cost = dist + self.protect_weight * sum(
                float(np.linalg.norm(c)) for c in (self.predict_change(k, act, cand) for k in protect) if c is not None)
            if cost < best_cost:
                best, best_cost = cand, cost
        return best

    def predict_change(self, space: str, act: Actuator, a: np.ndarray, depth: int = 0) -> np.ndarray | None:
        """The change of ``space`` (normalised) that the models predict for the primitive ``a`` from the current
        state: through its most competent model whose input is the primitive or a space predicted the same
        way; zero where that model's data do not reach, None when no model can tell."""
        if depth > len(self.models.spaces):
            return None
        sp = self.models.spaces[space]
        for m in sorted(self.models.models_of(space), key=lambda m: -m.competence):
            spec, data = m.spec, m.data.refresh(self.models.store)
            if len(data) < 2:
                continue
            s = self.context_now(spec, act)
            if spec.input == ACTIONS:
                c = act.env.action_space.normalise(a)
            else:
                dc = self.predict_change(spec.input, act, a, depth + 1)
                if dc is None:
                    continue
                c = dc if spec.relative else self.models.spaces[spec.input].normalise(act.state[spec.input]) + dc
            if not (np.all(np.isfinite(s)) and np.all(np.isfinite(c))):
                continue
            q = np.concatenate([s, c])[None, :]
            nn = data.neighbours(q, self.k)
            pred, _ = local_linear(data.X, data.Y, q, nn, self.ridge)
            change = pred[0] if spec.relative else pred[0] - sp.normalise(act.state[space])
            if np.linalg.norm(data.X[nn[0]] - q, axis=1).mean() > self.trust * data.spread(self.k):
                return np.zeros(sp.dim)
            return change
        return None

    def _perturb(self, action_space, a: np.ndarray) -> np.ndarray:
        if self.rng is None or self.noise <= 0:
            return a
        return action_space.clip(a + self.rng.normal(0.0, 1.0, a.shape) * (self.noise * action_space.range))

    # -------------------------------------------------------------- inverse
    def context_now(self, spec, act: Actuator) -> np.ndarray:
        """The model's context at the current state, normalised."""
        parts = []
        for name in spec.context:
            if name.endswith(START) and name[: -len(START)] in self.models.spaces:
                k = name[: -len(START)]
                parts.append(self.models.spaces[k].normalise(act.state[k]))
            else:
                parts.append(self.models.contexts[name].normalise(act.context.get(name, np.nan)))
        return np.concatenate(parts) if parts else np.zeros(0)

    def propose(self, model, act: Actuator, goal: np.ndarray, direct_only: bool = False) -> Proposal | None:
        """The best step of ``model`` towards the raw ``goal`` of its output (see the module docstring)."""
        spec = model.spec
        data = model.data.refresh(self.models.store)
        if len(data) < 2:
            return None
        out = self.models.spaces[spec.output]
        now = np.asarray(act.state[spec.output], dtype=float)
        if spec.relative:
            if not np.all(np.isfinite(now)):
                return None
            y_star = (goal - now) / out.range
            base = out.normalise(now)
        else:
            y_star = out.normalise(goal)
            base = np.zeros_like(y_star)
        s = self.context_now(spec, act)
        if not np.all(np.isfinite(s)):
            return None
        S, C, Y = data.S, data.C, data.Y
        dims = self.models.context_dims(spec)
        reachable = np.zeros(S.shape[1], dtype=bool)
        for name, sl in dims.items():
            k = name[: -len(START)] if name.endswith(START) else None
            if (k is not None and k != spec.output and k in self.models.spaces and self.models.models_of(k)
                    and self.models.disturbs(k, spec.output) < self.models.params["disturbance"]):
                reachable[sl] = True
        gap = S - s[None, :]
        ctx_d2 = (gap ** 2).sum(axis=1)
        # the whole remaining change, or half of it (successive, gentler steps): scored by the distance of the
        # predicted outcome to the goal itself plus the local noise of the prediction
        targets = [y_star, 0.5 * y_star if spec.relative else 0.5 * (y_star + out.normalise(now))]
        if not np.all(np.isfinite(targets[1])):
            targets = targets[:1]
        best: Proposal | None = None
        for t in targets:
            joint = ctx_d2 + ((Y - t[None, :]) ** 2).sum(axis=1)
            m = min(max(1, self.k // 2), len(joint))
            cand = np.argpartition(joint, m - 1)[:m] if m < len(joint) else np.arange(len(joint))
            cand = cand[np.argsort(joint[cand], kind="stable")]
            c, pred, reach, noise = self._refine(data, s, C[cand], t)
            miss = np.linalg.norm(pred - y_star[None], axis=1) + noise
            miss = np.where(reach <= self.trust * data.spread(self.k), miss, np.inf)
            j = int(np.argmin(miss))
            if np.isfinite(miss[j]) and (best is None or miss[j] * self.gamma < best.score):
                best = Proposal(model, float(miss[j]), float(miss[j]) * self.gamma, c[j])
        if reachable.any() and not direct_only:
            fixed = ~reachable
            ok = np.sqrt((gap[:, fixed] ** 2).sum(axis=1)) <= self.ctx_tol if fixed.any() else np.ones(len(S), bool)
            far = np.sqrt((gap[:, reachable] ** 2).sum(axis=1)) > self.ctx_tol
            idx = np.flatnonzero(ok & far)
            for t in targets if idx.size else ():
                top = idx[np.argsort(np.linalg.norm(Y[idx] - t[None], axis=1), kind="stable")[: self.k]]
                X = data.X
                _, _, noise = local_linear(X, Y, X[top], data.neighbours(X[top], self.k, exclude=data.rows[top]),
                                           self.ridge, residual=True)
                predicted = np.linalg.norm(Y[top] - y_star[None], axis=1) + noise
                j = int(np.argmin(predicted))
                score = float(predicted[j]) * self.gamma ** 2
                if best is None or score < best.score:
                    i = int(top[j])
                    goals = {}
                    for name, sl in dims.items():
                        if reachable[sl].any():
                            k = name[: -len(START)]
                            goals[k] = self.models.spaces[k].denormalise(S[i, sl])
                    best = Proposal(model, float(predicted[j]), score, C[i], context_goal=goals)
        return best

    def _refine(self, data, s: np.ndarray, C0: np.ndarray, y_star: np.ndarray):
        """Move each candidate input by a local linear (Jacobian) step towards y*; returns (inputs, predictions,
        mean distance from each final query to the k data points its prediction came from, local noise)."""
        m = len(C0)
        X, Y = data.X, data.Y
        dc = s.size
        S = np.repeat(s[None, :], m, axis=0)
        Q = np.concatenate([S, C0], axis=1)
        nn = data.neighbours(Q, self.k)
        pred, J, noise = local_linear(X, Y, Q, nn, self.ridge, residual=True)
        Jc = J[:, dc:, :]                                            # (m, d_in, e)
        r = (y_star[None, :] - pred)                                 # (m, e)
        A = np.einsum("mie,mje->mij", Jc, Jc) + 1e-6 * np.eye(Jc.shape[1])[None]
        step = np.linalg.solve(A, np.einsum("mie,me->mi", Jc, r)[..., None])[..., 0]
        radius = np.linalg.norm(X[nn][:, :, dc:] - C0[:, None, :], axis=2).max(axis=1)
        norm = np.linalg.norm(step, axis=1)
        step *= np.minimum(1.0, radius / np.maximum(norm, 1e-12))[:, None]
        lo, hi = data.C.min(axis=0), data.C.max(axis=0)
        C1 = np.clip(C0 + step, lo, hi)
        Q1 = np.concatenate([S, C1], axis=1)
        nn1 = data.neighbours(Q1, self.k)
        pred1, _, noise1 = local_linear(X, Y, Q1, nn1, self.ridge, residual=True)
        better = np.linalg.norm(pred1 - y_star, axis=1) < np.linalg.norm(pred - y_star, axis=1)
        nn = np.where(better[:, None], nn1, nn)
        final = np.where(better[:, None], Q1, Q)
        reach = np.linalg.norm(X[nn] - final[:, None, :], axis=2).mean(axis=1)
        return (np.where(better[:, None], C1, C0), np.where(better[:, None], pred1, pred), reach,
                np.where(better, noise1, noise))
