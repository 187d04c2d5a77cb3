"""Check an environment against the contract of :mod:`sgim.envs.base` (as Gymnasium's env_checker)."""

from __future__ import annotations

import numpy as np

from ..spaces import ActionSpace, OutcomeSpace
from .base import Environment, Observation


def check_env(env: Environment, episodes: int = 20, seed: int = 0) -> None:
    """Raise AssertionError naming the first broken promise of ``env``."""
    assert env.name, "an environment needs a name"
    assert isinstance(env.action_space, ActionSpace), "action_space must be an ActionSpace"
    assert env.outcome_spaces, "an environment declares at least one outcome space"
    for name, space in {**env.outcome_spaces, **env.context_spaces}.items():
        assert isinstance(space, OutcomeSpace) and space.name == name, f"space {name!r} is misnamed"
    context = env.reset(seed=seed)
    assert isinstance(context, dict) and set(context) == set(env.context_spaces), "reset returns {context space: array}"
    for name, value in context.items():
        assert np.shape(value) == (env.context_spaces[name].dim,), f"context {name!r} has the wrong shape"
    runs = []
    for _ in range(2):
        env.reset(seed=seed)
        local = np.random.default_rng(seed)
        obs_list = []
        for _ in range(episodes):
            env.reset()
            actions = env.action_space.sample(local, int(local.integers(1, 4)))
            obs = env.execute(actions)
            _check_obs(env, obs)
            obs_list.append(obs)
        runs.append(obs_list)
    for a, b in zip(*runs):
        for k in env.outcome_spaces:
            assert np.array_equal(a.outcomes[k], b.outcomes[k], equal_nan=True), f"{k}: not deterministic for one seed"
    env.reset()
    _check_obs(env, env.observe())
    p = env.action_space.dim
    for bad in (np.zeros((1, p + 1)), np.zeros((0, p)), np.zeros((1, 1, p)), np.full((1, p), np.nan),
                np.full((1, p), np.inf), env.action_space.high[None] + 1.0):
        env.reset()
        try:
            env.execute(bad)
        except ValueError:
            continue
        raise AssertionError(f"execute accepted an invalid action of shape {bad.shape}: {bad.ravel()[:3]}")


def _check_obs(env: Environment, obs: Observation) -> None:
    assert isinstance(obs, Observation), "execute must return an Observation"
    assert set(obs.outcomes) == set(env.outcome_spaces), "every outcome space is observed"
    assert set(obs.changed) == set(env.outcome_spaces), "changed has one flag per outcome space"
    for k, space in env.outcome_spaces.items():
        v = np.asarray(obs.outcomes[k])
        assert v.shape == (space.dim,), f"{k}: outcome of shape {v.shape}, expected ({space.dim},)"
        if obs.changed[k]:
            assert np.all(np.isfinite(v)), f"{k}: a changed outcome must be finite"
            assert np.all(v >= space.low - 1e-6) and np.all(v <= space.high + 1e-6), f"{k}: outcome {v} out of its bounds"
