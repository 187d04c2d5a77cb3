"""Test goals: a fixed set per outcome space, spread over what is reachable, shipped as data.

``generate(env, n, seed)`` makes them reproducibly: for each space, from a
freshly seeded ``env.reset(seed=s)`` (s from ``default_rng([seed, 1])``: the
same starting distribution as evaluation, see :mod:`sgim.evaluation.evaluate`,
also for environments whose world persists across resets), it runs the
environment's scripted solver (``env.demonstrate``, which plans from the
current state without changing it) on random targets drawn from
``numpy.random.default_rng(seed)``, executes it and keeps the outcomes that
really changed the space, until it has ``n``.  The files under
``sgim/data/test_goals/<env>.npz`` are made by ``scripts/make_test_goals.py``
(default n = 100, seed = 2024) and loaded by :func:`load`.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from ..envs import Environment

DEFAULT_N = 100
DEFAULT_SEED = 2024


def generate(env: Environment, n: int = DEFAULT_N, seed: int = DEFAULT_SEED, max_tries: int = 50) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    worlds = np.random.default_rng([seed, 1])
    goals: dict[str, np.ndarray] = {}
    for space in env.outcome_spaces:
        kept: list[np.ndarray] = []
        for _ in range(n * max_tries):
            env.reset(seed=int(worlds.integers(2**31)))
            actions = env.demonstrate(space, rng)
            obs = env.execute(actions)
            if obs.changed[space]:
                kept.append(obs.outcomes[space])
                if len(kept) == n:
                    break
        if len(kept) < n:
            raise RuntimeError(f"{env.name}: only {len(kept)} of {n} test goals reached in {space!r}")
        goals[space] = np.asarray(kept)
    return goals


def load(env_name: str) -> dict[str, np.ndarray]:
    """The shipped test goals of ``env_name``: {space: (n, dim) array}."""
    ref = resources.files("sgim").joinpath(f"data/test_goals/{env_name}.npz")
    if not ref.is_file():
        raise FileNotFoundError(f"no test goals shipped for environment {env_name!r} (make them with scripts/make_test_goals.py)")
    with ref.open("rb") as f, np.load(f) as data:
        return {k: data[k].copy() for k in data.files}
