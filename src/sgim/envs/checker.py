"""Check an environment against the contract of :mod:`sgim.envs.base` (as Gymnasium's env_checker).

:func:`check_env` runs every check of :data:`CHECKS` in turn; the first broken
promise raises :class:`EnvCheckError` naming the check, what differed and its
likely cause.  Each check is a function ``check(env, episodes, seed)``:

=============================== ================================================================
spaces                          named ActionSpace / OutcomeSpaces, parameters that rebuild the env
observations                    reset's context and every observation have the declared shapes,
                                changed outcomes are finite and in their bounds
same_seed_same_trajectory       two runs from ``reset(seed)`` with the same actions are equal
different_seeds_differ          an environment that draws from ``np_random`` differs for two seeds
state_round_trip                ``set_state(get_state())`` continues identically
clone_round_trip                ``clone()`` has the same parameters and the same trajectories
execute_many_equals_execute     the batched form equals reset + execute in turn
step_by_step_equals_compound    the primitives run one call at a time end as the compound action
bad_actions_rejected            wrong shapes, NaN, infinities, out-of-bounds values raise ValueError
demonstrate_leaves_state        the scripted solver plans without changing the state
=============================== ================================================================
"""

from __future__ import annotations

import copy
from typing import Callable

import numpy as np

from ..config import ConfigError
from ..spaces import ActionSpace, OutcomeSpace
from .base import Environment, Observation


class EnvCheckError(AssertionError):
    """A broken promise of the environment contract: ``"<check>: <what> (likely cause: ...)"``."""


def check_env(env: Environment, episodes: int = 20, seed: int = 0) -> None:
    """Run every check of :data:`CHECKS` on ``env``; raise EnvCheckError at the first that fails."""
    for check in CHECKS:
        check(env, episodes, seed)


def _fail(check: Callable, what: str, cause: str) -> None:
    raise EnvCheckError(f"{check.__name__}: {what} (likely cause: {cause})")


# ------------------------------------------------------------------ helpers
def _actions(env: Environment, seed: int, episodes: int, longest: int = 3) -> list[np.ndarray]:
    rng = np.random.default_rng([seed, 7])
    return [env.action_space.sample(rng, int(rng.integers(1, longest + 1))) for _ in range(episodes)]


def _run(env: Environment, actions: list[np.ndarray]) -> list[Observation]:
    out = []
    for a in actions:
        env.reset()
        out.append(env.execute(a))
    return out


def _trajectory(env: Environment, seed: int, actions: list[np.ndarray]) -> list[Observation]:
    env.reset(seed=seed)
    return _run(env, actions)


def _equal(a: list[Observation], b: list[Observation], atol: float = 0.0) -> str | None:
    """None when the observations agree, else where they first differ."""
    for i, (x, y) in enumerate(zip(a, b)):
        for k in x.outcomes:
            if not np.allclose(x.outcomes[k], y.outcomes[k], rtol=0.0, atol=atol, equal_nan=True):
                return f"episode {i}, space {k!r}: {np.ravel(x.outcomes[k])[:4]} vs {np.ravel(y.outcomes[k])[:4]}"
            if bool(x.changed[k]) != bool(y.changed[k]):
                return f"episode {i}, space {k!r}: changed {x.changed[k]} vs {y.changed[k]}"
    return None


def _same(a, b) -> bool:
    """Deep equality of states (dicts, lists, arrays; NaN equals NaN)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.shape != b.shape:
            return False
        if a.dtype.kind in "fc" or b.dtype.kind in "fc":
            return bool(np.array_equal(a, b, equal_nan=True))
        return bool(np.array_equal(a, b))
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    return a == b


def _draws(env: Environment, seed: int, actions: list[np.ndarray], during_execute: bool = False) -> bool:
    """Whether ``env`` draws from its generator over these episodes (during ``execute`` alone, if asked)."""
    env.reset(seed=seed)
    start = copy.deepcopy(env.np_random.bit_generator.state)
    for a in actions:
        env.reset()
        before = copy.deepcopy(env.np_random.bit_generator.state)
        env.execute(a)
        if during_execute and not _same(before, env.np_random.bit_generator.state):
            return True
    return not during_execute and not _same(start, env.np_random.bit_generator.state)


def _check_obs(env: Environment, obs: Observation, where: str) -> None:
    if not isinstance(obs, Observation):
        _fail(observations, f"{where} returned a {type(obs).__name__}", "execute/observe must return an Observation")
    if set(obs.outcomes) != set(env.outcome_spaces) or set(obs.changed) != set(env.outcome_spaces):
        _fail(observations, f"{where} observed {sorted(obs.outcomes)} (changed: {sorted(obs.changed)})",
              f"every outcome space must be observed and flagged: {sorted(env.outcome_spaces)}")
    for k, space in env.outcome_spaces.items():
        v = np.asarray(obs.outcomes[k])
        if v.shape != (space.dim,):
            _fail(observations, f"{where}: {k!r} has shape {v.shape}, expected ({space.dim},)", "a wrong outcome shape")
        if obs.changed[k]:
            if not np.all(np.isfinite(v)):
                _fail(observations, f"{where}: {k!r} changed to {v}", "a changed outcome must be finite")
            if not (np.all(v >= space.low - 1e-6) and np.all(v <= space.high + 1e-6)):
                _fail(observations, f"{where}: {k!r} = {v} is outside [{space.low}, {space.high}]",
                      "the outcome space's bounds are too small for what the environment reaches")


# ------------------------------------------------------------------- checks
def spaces(env: Environment, episodes: int, seed: int) -> None:
    """Named action and outcome spaces; ``parameters()`` rebuild an environment with the same parameters."""
    if not env.name:
        _fail(spaces, "the environment has no name", "set the class attribute `name`")
    if not isinstance(env.action_space, ActionSpace):
        _fail(spaces, f"action_space is a {type(env.action_space).__name__}", "action_space must be an ActionSpace")
    if not env.outcome_spaces:
        _fail(spaces, "no outcome space", "declare at least one OutcomeSpace in outcome_spaces")
    for name, space in {**env.outcome_spaces, **env.context_spaces}.items():
        if not isinstance(space, OutcomeSpace) or space.name != name:
            _fail(spaces, f"space {name!r} is misnamed", "the dict key must be the OutcomeSpace's name")
    for name, frame in env.context_frames.items():
        if name not in env.outcome_spaces or frame not in env.context_spaces \
                or env.context_spaces[frame].dim != env.outcome_spaces[name].dim:
            _fail(spaces, f"context_frames maps {name!r} to {frame!r}",
                  "context_frames maps an outcome space to a context space of the same dimension")
    for name, used in env.model_context.items():
        if name not in env.outcome_spaces or not set(used) <= set(env.context_spaces):
            _fail(spaces, f"model_context maps {name!r} to {list(used)}",
                  "model_context maps an outcome space to context spaces")
    params = env.parameters()
    rebuilt = type(env)(**params).parameters()
    if not _same(params, rebuilt):
        _fail(spaces, f"parameters() {params} rebuild an environment with parameters {rebuilt}",
              "__init__ changes or drops a parameter it was given")


def observations(env: Environment, episodes: int, seed: int) -> None:
    """reset's context and every observation have the declared shapes; changed outcomes are finite and in bounds."""
    context = env.reset(seed=seed)
    if not isinstance(context, dict) or set(context) != set(env.context_spaces):
        _fail(observations, f"reset returned {type(context).__name__} {sorted(context) if isinstance(context, dict) else ''}",
              "reset must return {context space name: array} over context_spaces")
    for name, value in context.items():
        if np.shape(value) != (env.context_spaces[name].dim,):
            _fail(observations, f"context {name!r} has shape {np.shape(value)}", "a wrong context shape")
    for i, obs in enumerate(_run(env, _actions(env, seed, episodes))):
        _check_obs(env, obs, f"episode {i}")
    env.reset()
    _check_obs(env, env.observe(), "observe() after reset")


def same_seed_same_trajectory(env: Environment, episodes: int, seed: int) -> None:
    """Two runs from ``reset(seed)`` with the same actions give the same observations."""
    actions = _actions(env, seed, episodes)
    where = _equal(_trajectory(env, seed, actions), _trajectory(env, seed, actions))
    if where:
        _fail(same_seed_same_trajectory, f"two runs of one seed differ at {where}",
              "a random draw outside self.np_random (np.random.*, random.*), or state kept across reset(seed=...)")


def different_seeds_differ(env: Environment, episodes: int, seed: int) -> None:
    """An environment that draws from ``np_random`` gives different observations for two seeds."""
    actions = _actions(env, seed, episodes)
    if not _draws(env, seed, actions):
        return
    if _equal(_trajectory(env, seed, actions), _trajectory(env, seed + 1, actions)) is None:
        _fail(different_seeds_differ, f"seeds {seed} and {seed + 1} give the same observations",
              "reset(seed=...) does not reseed self.np_random (call super().reset(seed=seed))")


def state_round_trip(env: Environment, episodes: int, seed: int) -> None:
    """After ``set_state(get_state())`` the environment continues as it would have."""
    actions = _actions(env, seed, 2 * episodes)
    env.reset(seed=seed)
    _run(env, actions[:episodes])
    state = copy.deepcopy(env.get_state())
    ahead = _run(env, actions[episodes:])
    env.reset(seed=seed + 1)           # disturb, then restore
    _run(env, actions[:3])
    env.set_state(copy.deepcopy(state))
    where = _equal(ahead, _run(env, actions[episodes:]))
    if where:
        _fail(state_round_trip, f"the restored environment differs at {where}",
              "get_state misses something execute or reset changes (the generator, a world that persists)")


def clone_round_trip(env: Environment, episodes: int, seed: int) -> None:
    """``clone()`` is an environment of the same class and parameters, with the same trajectories."""
    twin = env.clone()
    if type(twin) is not type(env) or not _same(twin.parameters(), env.parameters()):
        _fail(clone_round_trip, f"clone() gave a {type(twin).__name__} with {twin.parameters()}",
              "clone must rebuild from parameters()")
    actions = _actions(env, seed, episodes)
    where = _equal(_trajectory(env, seed, actions), _trajectory(twin, seed, actions))
    if where:
        _fail(clone_round_trip, f"the clone differs at {where}", "the environment depends on state its parameters miss")


def execute_many_equals_execute(env: Environment, episodes: int, seed: int) -> None:
    """``execute_many`` gives, as columns, what reset + execute give in turn (to 1e-9)."""
    actions = _actions(env, seed, episodes)
    env.reset(seed=seed)
    outcomes, changed = env.execute_many(actions)
    one_by_one = _trajectory(env, seed, actions)
    for k, space in env.outcome_spaces.items():
        if np.shape(outcomes.get(k)) != (len(actions), space.dim) or np.shape(changed.get(k)) != (len(actions),):
            _fail(execute_many_equals_execute, f"{k!r}: columns of shape {np.shape(outcomes.get(k))}",
                  f"execute_many returns ({{space: (m, dim)}}, {{space: (m,)}}) for m = {len(actions)} actions")
    batched = [Observation({k: outcomes[k][i] for k in env.outcome_spaces},
                           {k: bool(changed[k][i]) for k in env.outcome_spaces}) for i in range(len(actions))]
    where = _equal(one_by_one, batched, atol=1e-9)
    if where:
        _fail(execute_many_equals_execute, f"the batch differs at {where}",
              "the vectorised pass draws or computes otherwise than execute")


def step_by_step_equals_compound(env: Environment, episodes: int, seed: int) -> None:
    """Executing the primitives one call at a time from one reset ends as the compound action does (for an
    environment that draws nothing during execute: observation noise differs with the number of calls)."""
    actions = [a for a in _actions(env, seed, episodes, longest=3) if len(a) > 1][:5]
    if not actions or _draws(env, seed, actions, during_execute=True):
        return
    env.reset(seed=seed)
    for i, a in enumerate(actions):
        state = copy.deepcopy(env.get_state())
        env.reset()
        whole = env.execute(a)
        env.set_state(copy.deepcopy(state))
        env.reset()
        for primitive in a:
            last = env.execute(primitive[None])
        where = _equal([whole], [last])
        if where:
            _fail(step_by_step_equals_compound, f"compound action {i} of {len(a)} primitives: {where}",
                  "execute resets something at each call (a trace, a counter) that the compound action keeps")


def bad_actions_rejected(env: Environment, episodes: int, seed: int) -> None:
    """Wrong shapes, NaN, infinities and out-of-bounds actions raise ValueError."""
    p = env.action_space.dim
    for bad in (np.zeros((1, p + 1)), np.zeros((0, p)), np.zeros((1, 1, p)), np.full((1, p), np.nan),
                np.full((1, p), np.inf), env.action_space.high[None] + 1.0):
        env.reset()
        try:
            env.execute(bad)
        except ValueError:
            continue
        _fail(bad_actions_rejected, f"execute accepted an invalid action of shape {bad.shape}: {bad.ravel()[:3]}",
              "execute must start with self.action_space.check_compound(actions)")


def demonstrate_leaves_state(env: Environment, episodes: int, seed: int) -> None:
    """The scripted solver (``demonstrate``, ``demonstrate_procedure``) plans without changing the state."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for space in env.outcome_spaces:
        for solver in (env.demonstrate, env.demonstrate_procedure):
            env.reset()
            before, observed = copy.deepcopy(env.get_state()), env.observe()
            try:
                solver(space, rng)
            except (NotImplementedError, ValueError):
                continue
            if not _same(before, env.get_state()) or _equal([observed], [env.observe()]):
                _fail(demonstrate_leaves_state, f"{solver.__name__}({space!r}) changed the state",
                      "the solver must plan on a copy (or restore what it simulates)")


CHECKS = [spaces, observations, same_seed_same_trajectory, different_seeds_differ, state_round_trip,
          clone_round_trip, execute_many_equals_execute, step_by_step_equals_compound, bad_actions_rejected,
          demonstrate_leaves_state]
"""Every check, in the order :func:`check_env` runs them."""


class EnvOutputError(ConfigError):
    """An environment returned what its declaration rules out (a user's environment, not the learner, is wrong)."""


def output_problem(env: Environment, obs=None, context=None) -> str | None:
    """What is wrong with what ``env`` returned, in one line, or None: an observation ``obs`` (default: a fresh
    ``observe()``) whose outcomes miss a declared space, have another shape than the space's (dim,) or hold
    an infinity; a reset ``context`` (when given) that misses or misshapes a declared context space."""
    obs = env.observe() if obs is None else obs
    outcomes = getattr(obs, "outcomes", None)
    if not isinstance(outcomes, dict):
        return f"{env.name}: observe() or execute() returned {obs!r}, not an Observation with an outcomes dict"
    for k, space in env.outcome_spaces.items():
        if k not in outcomes:
            return f"{env.name}: the observation has no outcome {k!r} (it has {', '.join(map(str, outcomes))})"
        v = np.asarray(outcomes[k])
        if v.shape != (space.dim,):
            return f"{env.name}: outcome {k!r} has shape {v.shape}, its space declares ({space.dim},)"
        if v.dtype.kind not in "iuf" or np.isinf(v).any():
            return f"{env.name}: outcome {k!r} is {v!r}: numbers (NaN for none), never infinite"
    if context is not None:
        for k, space in env.context_spaces.items():
            if not isinstance(context, dict) or k not in context:
                return f"{env.name}: reset() returned no context {k!r}: it returns every declared context space"
            if np.shape(context[k]) != (space.dim,):
                return f"{env.name}: context {k!r} has shape {np.shape(context[k])}, its space declares ({space.dim},)"
    return None
