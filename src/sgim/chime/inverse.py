"""The inverse of a CHIME model, L_T : (S_T, Omega_j) -> C_i (paper section 4.2): one step towards a goal.

In the model's normalised units (:mod:`sgim.chime.models`), for the current
context s and the wanted output y* (the goal itself for a *value* model,
the change ``u(w) - u(w_now)`` for a *change* model), aiming at y* itself
and at half of the way there (successive, gentler steps: in Setup3 a big
push is a kick whose outcome is hard to predict).  Every data point n has a
local linear fit of the forward model around it (``b_n``, Jacobian ``J_n``,
local noise, neighbourhood radius r_n; :meth:`~sgim.chime.data.ModelData.fits`,
cached until the data have grown by a tenth):

* direct: the ``k / 2`` data points nearest (s, y*) in (context, output)
  give candidates: their input c_n again (a replay), predicting their
  recorded outcome moved to the current context, ``y_0 = y_n + J_s^T (s -
  s_n)``, and c_n moved by a Jacobian step towards y*, ``c = c_n + (J_c
  J_c^T + mu I)^-1 J_c (y* - y_0)`` (at most as far as the inputs of the
  fit's neighbours, inside the data's input range), predicting ``y_0 + J_c^T
  (c - c_n)``.  These predictions are trusted where the context is that of
  the data point (within ``context_tolerance``: the push replayed from where
  it was recorded).  Elsewhere the ``CHECKED`` best candidates are predicted
  by a fit around each x = (s, c) itself (its own k nearest data points),
  trusted only where the model has data (their mean distance to x at most
  ``trust`` times the model's typical one,
  :meth:`~sgim.chime.data.ModelData.spread`), and take one more Jacobian
  step with that fit.  Without a trusted candidate there is no direct
  proposal (a push is not predicted from far away);
* through the context ("going around the object first"): for the context
  spaces that are observables with models and that can be reached *without
  disturbing the output* (the output changed in less than ``disturbance`` of
  the transitions that changed the context space), the data points whose
  output is nearest y* among those matching the other context spaces (the
  ``VIA k`` nearest) give a context to reach first; the one with the least
  predicted distance times ``gamma^(1 + n + m)`` is proposed, n the steps
  its context is away (its distance over the typical one-step change of that
  space, rounded up: whole steps to take) and m how far the output was, when
  the data point was recorded, from where it is now (the same ratio in the
  output's space, not rounded: a likeness of the situations, not steps taken):
  a context nearby, recorded in a situation like the current one, is
  preferred to a far one, which may not be reachable at all (behind an
  object at a wall is out of the world); a context the plan failed to reach
  is not proposed again in that plan.

A proposal's score is its predicted distance to the goal plus the local
noise of the fit that predicts it, times ``gamma`` for a direct step (the
paper's gamma^n penalty of a plan of n steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..memory.index import first_k
from ..spaces import norms
from .models import beside, local_linear, started

CHECKED = 3   # direct candidates checked with a fit around themselves
VIA = 4       # contexts to reach: the VIA * k data points whose output is nearest the target


@dataclass
class Proposal:
    """One step towards a goal: the model, its predicted normalised distance to the goal after the step, its
    score, the normalised input to apply, and contexts to reach first (raw, per space; None for a direct step)."""

    model: object
    predicted: float
    score: float
    input: np.ndarray
    context_goal: dict | None = None
    source: int = -1          # the data point whose context is to be reached (a step through a context)


def context_now(models, spec, state: dict, context: dict) -> np.ndarray:
    """The model's context at the current state, normalised."""
    parts = []
    for name in spec.context:
        k = started(name)
        if k in models.spaces:
            parts.append(models.spaces[k].normalise(state[k]))
        else:
            parts.append(models.contexts[name].normalise(context.get(name, np.nan)))
    return np.concatenate(parts) if parts else np.zeros(0)


def propose(models, model, state: dict, context: dict, goal: np.ndarray, direct_only: bool = False,
            failed: set = frozenset(), within: float = np.inf):
    """The best-scored step of ``model`` towards the raw ``goal`` of its output among those predicting progress
    (a normalised distance to the goal below the current one and below ``within``; see the module docstring),
    or None."""
    wanted = _wanted(models, model, state, context, np.asarray(goal, dtype=float)[None, :])
    if wanted is None:
        return None
    s, y_star, targets, d_now = wanted
    found = [_direct(models, model, s, y_star, targets)[0]]
    if not direct_only:
        now = np.asarray(state[model.spec.output], dtype=float)
        found.append(_via_context(models, model, s, y_star[0], list(targets[0]), failed, now))
    found = [f for f in found if f is not None and f.predicted < min(d_now[0], within)]
    return min(found, key=lambda f: f.score) if found else None


def propose_direct(models, model, state: dict, context: dict, goals: np.ndarray) -> list:
    """For each raw goal (g, dim) of the output, the best direct step predicting progress, or None."""
    wanted = _wanted(models, model, state, context, np.asarray(goals, dtype=float))
    if wanted is None:
        return [None] * len(goals)
    s, y_star, targets, d_now = wanted
    return [f if f is not None and f.predicted < d else None for f, d in zip(_direct(models, model, s, y_star, targets), d_now)]


def _wanted(models, model, state: dict, context: dict, goals: np.ndarray):
    """(s, y* (g, e), targets (g, 2, e), distance now (g,)) for raw goals of the model's output, None when the
    model cannot tell (no data, or a missing feature)."""
    spec, data = model.spec, model.data
    if len(data) < 2:
        return None
    out = models.spaces[spec.output]
    now = np.asarray(state[spec.output], dtype=float)
    if not np.isfinite(now).all():
        if spec.relative:
            return None
        y_star = out.normalise(goals)
        return _wanted_at(models, spec, state, context, y_star, np.stack([y_star, y_star], axis=1), np.full(len(goals), np.inf))
    u = out.normalise(now)
    if spec.relative:
        y_star = (goals - now) / out.range
        targets = np.stack([y_star, 0.5 * y_star], axis=1)
        d_now = np.linalg.norm(y_star, axis=1)
    else:
        y_star = out.normalise(goals)
        targets = np.stack([y_star, 0.5 * (y_star + u)], axis=1)
        d_now = np.linalg.norm(y_star - u, axis=1)
    return _wanted_at(models, spec, state, context, y_star, targets, d_now)


def _wanted_at(models, spec, state, context, y_star, targets, d_now):
    s = context_now(models, spec, state, context)
    return None if not np.isfinite(s).all() else (s, y_star, targets, d_now)


def _direct(models, model, s: np.ndarray, y_star: np.ndarray, targets: np.ndarray) -> list:
    """The best direct proposal for each of g wanted outputs ``y_star`` (g, e) with their ``targets`` (g, t, e)."""
    p, data = models.params, model.data
    S, C, Y = data.S, data.C, data.Y
    g, t = targets.shape[:2]
    near = data.like(s, targets.reshape(g * t, -1), max(1, p.neighbours // 2))      # (g t, m)
    A = near.ravel()
    group = np.repeat(np.arange(g), t * near.shape[1])
    T = np.repeat(targets.reshape(g * t, -1), near.shape[1], axis=0)
    f = data.fits(A, p.neighbours, p.ridge)
    Jc = f["J"][:, data.ds:, :]
    away, CA = s[None, :] - S[A], C[A]
    y0 = Y[A] + np.einsum("md,mde->me", away, f["J"][:, : data.ds, :])   # at the current context
    step = np.clip(CA + _step(Jc, T - y0, f["span"]), data.lo, data.hi) - CA
    c = np.concatenate([CA, CA + step])
    group2 = np.concatenate([group, group])
    pred = np.concatenate([y0, y0 + np.einsum("md,mde->me", step, Jc)])
    miss = norms(pred - y_star[group2], 1) + np.concatenate([f["noise"], f["noise"]])
    exact = norms(away, 1) <= p.context_tolerance
    exact = np.concatenate([exact, exact])
    best: list = [None] * g
    for k in range(g):
        mine = np.flatnonzero(group2 == k)
        if exact[mine].any():                                   # a replay where the data were recorded
            j = mine[int(np.argmin(np.where(exact[mine], miss[mine], np.inf)))]
            best[k] = Proposal(model, float(miss[j]), float(miss[j]) * p.gamma, c[j])
    order = np.lexsort((miss, group2))                          # by goal, then by miss
    checked = np.concatenate([order[group2[order] == k][:CHECKED] for k in range(g)])
    for k, prop in _checked(model, data, s, c[checked], group2[checked], y_star, p).items():
        if best[k] is None or prop.score < best[k].score:
            best[k] = prop
    return best


def _checked(model, data, s: np.ndarray, c: np.ndarray, group: np.ndarray, y_star: np.ndarray, p) -> dict:
    """The candidate inputs ``c`` (m, dc) for the goals ``group`` (m,) predicted by a fit around each x = (s, c)
    itself (its k nearest data points), trusted when their mean distance to x is at most ``trust`` times the
    data's spread, and moved by one more Jacobian step: per goal, the best trusted one by its predicted miss
    (distance to its y* plus the fit's noise)."""
    x = beside(s, c)
    nn = data.neighbours(x, p.neighbours)
    gap = data.X[nn] - x[:, None, :]
    b, J, noise = local_linear(gap, data.Y[nn], p.ridge, residual=True)
    Jc = J[:, data.ds:, :]
    c1 = np.clip(c + _step(Jc, y_star[group] - b, norms(gap[:, :, data.ds:], 2).max(axis=1)), data.lo, data.hi)
    miss = norms(b + np.einsum("md,mde->me", c1 - c, Jc) - y_star[group], 1) + noise
    miss = np.where(norms(gap, 2).mean(axis=1) <= p.trust * data.spread(p.neighbours), miss, np.inf)
    out = {}
    for k in np.unique(group):
        mine = np.flatnonzero(group == k)
        j = mine[int(np.argmin(miss[mine]))]
        if np.isfinite(miss[j]):
            out[int(k)] = Proposal(model, float(miss[j]), float(miss[j]) * p.gamma, c1[j])
    return out


def _step(Jc: np.ndarray, want: np.ndarray, span: np.ndarray) -> np.ndarray:
    """The Jacobian steps ``(J_c J_c^T + mu I)^-1 J_c want`` (m, dc) of fits with input Jacobians ``Jc`` (m, dc, e)
    towards output changes ``want`` (m, e), each at most ``span`` long."""
    G = np.einsum("mie,mje->mij", Jc, Jc) + 1e-6 * np.eye(Jc.shape[1])[None]
    step = np.linalg.solve(G, np.einsum("mie,me->mi", Jc, want)[..., None])[..., 0]
    return step * np.minimum(1.0, span / np.maximum(norms(step, 1), 1e-12))[:, None]


def _via_context(models, model, s: np.ndarray, y_star: np.ndarray, targets: list, failed, now: np.ndarray) -> Proposal | None:
    p, data, spec = models.params, model.data, model.spec
    dims = models.context_dims(spec)
    reach = {name: sl for name, sl in dims.items()
             if (k := started(name)) in models.spaces and k != spec.output and models.models_of(k)
             and models.disturbs(k, spec.output) < p.disturbance}
    if not reach:
        return None
    S, Y = data.S, data.Y
    out = models.spaces[spec.output]
    gap = S - s[None, :]
    reachable = np.zeros(S.shape[1], dtype=bool)
    for sl in reach.values():
        reachable[sl] = True
    fixed = ~reachable
    ok = np.sqrt((gap[:, fixed] ** 2).sum(axis=1)) <= p.context_tolerance if fixed.any() else np.ones(len(S), bool)
    far = np.sqrt((gap[:, reachable] ** 2).sum(axis=1)) > p.context_tolerance
    idx = np.flatnonzero(ok & far)
    if failed:
        idx = idx[~np.isin(idx, [i for m, i in failed if m == model.id])]
    if not idx.size:
        return None
    tops = [idx[first_k(norms(Y[idx] - t[None, :], 1)[None, :], VIA * p.neighbours)[0]] for t in targets]
    noises = data.fits(np.concatenate(tops), p.neighbours, p.ridge)["noise"].reshape(len(tops), -1)   # fitted at once
    best = None
    for top, noise in zip(tops, noises):
        steps = sum(np.ceil(norms(gap[top, sl], 1) / models.step_size(started(name))) for name, sl in reach.items())
        predicted = norms(Y[top] - y_star[None, :], 1) + noise
        then = out.normalise(models.store.before[spec.output][data.rows[top]])
        away = np.nan_to_num(norms(then - out.normalise(now)[None, :], 1) / models.step_size(spec.output))
        score = predicted * p.gamma ** (1.0 + steps + away)
        j = int(np.argmin(score))
        if best is None or score[j] < best.score:
            i = int(top[j])
            goals = {started(name): models.spaces[started(name)].denormalise(S[i, sl]) for name, sl in reach.items()}
            best = Proposal(model, float(predicted[j]), float(score[j]), data.C[i], context_goal=goals, source=i)
    return best
