"""Test goals: a fixed set per outcome space, spread over what is reachable (paper section 2.2; docs/design.md).

:func:`goals_for` gives the test goals of an environment as it is configured:

* the shipped set ``sgim/data/test_goals/<name>.npz`` of a built-in environment at its default
  parameters (made by ``scripts/make_test_goals.py``, n = 100, seed 2024, with :func:`generate`);
* otherwise goals generated for these parameters, reproducibly, and cached for the process:
  with the environment's scripted solver where it has one (:func:`generate`), else by random
  exploration (:func:`explore`).

A run writes the goals it is scored on into its folder (``test_goals.npz``), so ``sgim report``
and a resumed run use the same ones; ``sgim run --goals FILE.npz`` and ``test_goals=`` give
one's own (:func:`read`).

Start contexts: test goal i of a space starts from ``env.reset(seed=s_i)``.  A goal set is a
:class:`Goals` dict {space: (n, dim)} whose ``seeds`` give s per space ((n,) integers, the array
``<space>:seed`` of the ``.npz``); without them s_i = i (the shipped sets, and every set of an
environment without context spaces).  Goals generated for an environment with context spaces keep
the seed of the world each one was reached from, so evaluation starts it from that world.

``generate(env, n, seed)``: for each space, from a freshly seeded ``env.reset(seed=s)`` (s from
``default_rng([seed, 1])``: the same starting distribution as evaluation, see
:mod:`sgim.evaluation.evaluate`, also for environments whose world persists across resets), it
runs the scripted solver (``env.demonstrate``, which plans from the current state without
changing it) on random targets drawn from ``numpy.random.default_rng(seed)``, executes it and
keeps the outcomes that really changed the space, until it has ``n``.

``explore(env, n, seed)``: random compound actions of 1 to ``longest`` (4) primitives, uniform
in the action box, from ``default_rng([seed, 3])``, each from ``env.reset(seed=s)`` as above;
an outcome is a candidate when its space changed and it lies at least ``min_change`` (0.01,
normalised) from the space's value at reset.  Exploration stops when every space holds ``10 n``
candidates (or after ``episodes``, default 200 n); the ``n`` goals are then spread over the
candidates by farthest-point sampling in the normalised space (from the candidate nearest their
mean), so they cover what random exploration reaches, its rare far outcomes included.  The
seeds are held out from the runs' (a run's environment draws from ``SeedSequence(run seed)``).
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

import numpy as np

from ..config import ConfigError
from ..envs import Environment, env_reference
from ..files import atomic_path

DEFAULT_N = 100
DEFAULT_SEED = 2024
FILE = "test_goals.npz"
"""The name of the test goals in a run folder."""
SEED = ":seed"
"""The suffix of a space's start seeds in a goal file."""
_CACHE: dict[tuple, dict[str, np.ndarray]] = {}


class Goals(dict):
    """Test goals {space: (n, dim) raw goals}; ``seeds`` {space: (n,) int}: the reset seed each goal starts from
    (a space without one: goal i from ``reset(seed=i)``)."""

    def __init__(self, goals=(), seeds: dict | None = None) -> None:
        super().__init__(goals)
        self.seeds = {k: np.asarray(v, np.int64) for k, v in (seeds or {}).items()}

    def start_seeds(self, space: str) -> np.ndarray:
        """The reset seed of each goal of ``space``."""
        return self.seeds[space] if space in self.seeds else np.arange(len(self[space]))

    def copy(self) -> "Goals":
        return Goals({k: v.copy() for k, v in self.items()}, {k: v.copy() for k, v in self.seeds.items()})


def start_seeds(goals: dict, space: str) -> np.ndarray:
    """The reset seed of each goal of ``space`` in ``goals`` (a plain dict: goal i from seed i)."""
    return goals.start_seeds(space) if isinstance(goals, Goals) else np.arange(len(goals[space]))


def generate(env: Environment, n: int = DEFAULT_N, seed: int = DEFAULT_SEED, max_tries: int = 50) -> dict[str, np.ndarray]:
    """Test goals from the environment's scripted solver (see the module docstring)."""
    rng = np.random.default_rng(seed)
    worlds = np.random.default_rng([seed, 1])
    goals: dict[str, np.ndarray] = {}
    seeds: dict[str, np.ndarray] = {}
    for space in env.outcome_spaces:
        kept: list[np.ndarray] = []
        starts: list[int] = []
        for _ in range(n * max_tries):
            starts.append(int(worlds.integers(2**31)))
            env.reset(seed=starts[-1])
            actions = env.demonstrate(space, rng)
            obs = env.execute(actions)
            if obs.changed[space]:
                kept.append(obs.outcomes[space])
                if len(kept) == n:
                    break
            else:
                starts.pop()
        if len(kept) < n:
            raise RuntimeError(f"{env.name}: only {len(kept)} of {n} test goals reached in {space!r}")
        goals[space] = np.asarray(kept)
        seeds[space] = np.asarray(starts)
    return Goals(goals, seeds if env.context_spaces else None)


def explore(env: Environment, n: int = DEFAULT_N, seed: int = DEFAULT_SEED, episodes: int | None = None,
            longest: int = 4, min_change: float = 0.01) -> dict[str, np.ndarray]:
    """Test goals from random exploration (see the module docstring); ConfigError naming a space that random
    exploration does not reach ``n`` times."""
    rng = np.random.default_rng([seed, 3])
    worlds = np.random.default_rng([seed, 1])
    episodes = 200 * n if episodes is None else int(episodes)
    pool: dict[str, list[np.ndarray]] = {k: [] for k in env.outcome_spaces}
    starts: dict[str, list[int]] = {k: [] for k in env.outcome_spaces}
    for _ in range(episodes):
        world = int(worlds.integers(2**31))
        env.reset(seed=world)
        rest = env.observe().outcomes
        obs = env.execute(env.action_space.sample(rng, int(rng.integers(1, longest + 1))))
        for k, space in env.outcome_spaces.items():
            if obs.changed[k]:
                moved = np.linalg.norm(space.normalise(obs.outcomes[k]) - space.normalise(rest[k]))
                if not moved < min_change:     # NaN at reset counts as a change
                    pool[k].append(np.asarray(obs.outcomes[k], float))
                    starts[k].append(world)
        if all(len(v) >= 10 * n for v in pool.values()):
            break
    goals, seeds = {}, {}
    for k, found in pool.items():
        if len(found) < n:
            raise ConfigError(f"{env.name}: random exploration reached {k!r} only {len(found)} times in {episodes} "
                              f"episodes (n = {n} test goals needed); give test goals (sgim run --goals FILE.npz)")
        chosen = spread(np.asarray(found), env.outcome_spaces[k], n, indices=True)
        goals[k] = np.asarray(found)[chosen].copy()
        seeds[k] = np.asarray(starts[k])[chosen]
    return Goals(goals, seeds if env.context_spaces else None)


def spread(points: np.ndarray, space, n: int, indices: bool = False) -> np.ndarray:
    """``n`` of ``points`` spread by farthest-point sampling in the normalised space, from the point nearest
    their mean (their indices with ``indices``)."""
    u = space.normalise(points)
    chosen = [int(np.argmin(np.linalg.norm(u - u.mean(axis=0), axis=1)))]
    d = np.linalg.norm(u - u[chosen[0]], axis=1)
    for _ in range(n - 1):
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(u - u[i], axis=1))
    return np.asarray(chosen) if indices else points[chosen].copy()


def shipped(env_name: str) -> dict[str, np.ndarray] | None:
    """The shipped test goals of ``env_name`` ({space: (n, dim)}), or None when none are shipped."""
    ref = resources.files("sgim").joinpath(f"data/test_goals/{env_name}.npz")
    if not ref.is_file():
        return None
    with ref.open("rb") as f, np.load(f) as data:
        return {k: data[k].copy() for k in data.files}


def load(env_name: str) -> dict[str, np.ndarray]:
    """The shipped test goals of the built-in environment ``env_name`` at its default parameters."""
    goals = shipped(env_name)
    if goals is None:
        raise FileNotFoundError(f"no test goals shipped for environment {env_name!r}; sgim.evaluation.goals_for(env) "
                                "generates them for any environment")
    return goals


def goals_for(env: Environment, n: int = DEFAULT_N, seed: int = DEFAULT_SEED) -> dict[str, np.ndarray]:
    """The test goals of ``env`` as configured (see the module docstring); generated ones are cached."""
    cls = type(env)
    if n == DEFAULT_N and seed == DEFAULT_SEED and source(env) == "shipped":
        return shipped(env.name)
    key = (env_reference(cls), json.dumps(env.parameters(), sort_keys=True), n, seed)
    if key not in _CACHE:
        _CACHE[key] = make(env.clone(), n, seed)
    made = _CACHE[key]
    return made.copy() if isinstance(made, Goals) else {k: v.copy() for k, v in made.items()}


def make(env: Environment, n: int = DEFAULT_N, seed: int = DEFAULT_SEED) -> dict[str, np.ndarray]:
    """Generate test goals in ``env``: with its scripted solver where it has one, else by random exploration."""
    scripted = type(env).demonstrate is not Environment.demonstrate
    return generate(env, n, seed) if scripted else explore(env, n, seed)


def digest(goals: dict[str, np.ndarray]) -> str:
    """A short sha256 of a goal set (its spaces, shapes and values, and its start seeds where it has some)."""
    h = hashlib.sha256()
    for k in sorted(goals):
        a = np.ascontiguousarray(goals[k], dtype=float)
        h.update(f"{k}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    for k, v in sorted(getattr(goals, "seeds", {}).items()):
        h.update(f"{k}{SEED}\0".encode())
        h.update(np.ascontiguousarray(v, np.int64).tobytes())
    return h.hexdigest()[:16]


def save(path: str | Path, goals: dict[str, np.ndarray]) -> Path:
    """Write a goal set as ``.npz`` (one (n, dim) array per space), atomically."""
    path = Path(path)
    seeds = {f"{k}{SEED}": np.asarray(v, np.int64) for k, v in getattr(goals, "seeds", {}).items()}
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **{k: np.asarray(v, float) for k, v in goals.items()}, **seeds)
    return path


def read(path: str | Path, env: Environment) -> dict[str, np.ndarray]:
    """A goal set from the ``.npz`` file ``path`` for ``env``: ConfigError naming the file and what is wrong (not
    an npz, a space the environment does not have, a wrong shape, a non-finite goal, no goal)."""
    path = Path(path)
    where = f"test goals {path}"
    try:
        exists, regular = path.exists(), path.is_file()
    except OSError as e:                   # a name too long, a folder that cannot be searched
        raise ConfigError(f"{where}: {e.strerror or e}") from None
    if not exists:
        raise ConfigError(f"{where}: no such file")
    if not regular:
        raise ConfigError(f"{where}: not a regular file")
    single = False
    try:
        with open(path, "rb") as f:
            data = np.load(f, allow_pickle=False)
            single = not isinstance(data, np.lib.npyio.NpzFile)     # a plain .npy: one array, no named spaces
            if not single:
                with data:
                    goals = {k: np.asarray(data[k]) for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise ConfigError(f"{where}: not a .npz of goal arrays ({type(e).__name__})") from None
    if single:
        raise ConfigError(f"{where}: a single .npy array, not a .npz of goal arrays named by outcome space")
    return check(goals, env, where)


def check(goals: dict, env: Environment, where: str = "test goals") -> dict[str, np.ndarray]:
    """``goals`` ({space: (n, dim) numbers}, a subset of ``env``'s spaces) as float arrays in the environment's
    order; ConfigError naming ``where`` and what is wrong."""
    if isinstance(goals, Mapping) and not isinstance(goals, dict):     # an opened .npz, a read-only view
        goals = {k: goals[k] for k in goals}
    if not isinstance(goals, dict):
        raise ConfigError(f"{where}: expected a dict of {{space: (n, dim) array}}, got {type(goals).__name__}")
    odd = [k for k in goals if not isinstance(k, str)]
    if odd:
        raise ConfigError(f"{where}: the keys must be outcome space names, got {odd[0]!r}")
    if not goals:
        raise ConfigError(f"{where}: holds no goals")
    seeds = {k: v for k, v in getattr(goals, "seeds", {}).items() if k in goals}   # a Goals with spaces removed
    seeds.update({k[: -len(SEED)]: v for k, v in goals.items() if k.endswith(SEED)})
    goals = {k: v for k, v in goals.items() if not k.endswith(SEED)}
    if not goals:
        raise ConfigError(f"{where}: holds no goals")
    out = {}
    for k, g in goals.items():
        if k not in env.outcome_spaces:
            raise ConfigError(f"{where}: {env.name} has no outcome space {k!r}; spaces: {', '.join(env.outcome_spaces)}")
        try:
            g = np.asarray(g)
        except ValueError:               # ragged rows
            raise ConfigError(f"{where}: {k!r} must be an (n, {env.outcome_spaces[k].dim}) array of numbers, "
                              "got rows of different lengths") from None
        dim = env.outcome_spaces[k].dim
        if g.ndim != 2 or g.shape[1] != dim or len(g) == 0 or g.dtype.kind not in "iuf":
            raise ConfigError(f"{where}: {k!r} must be an (n, {dim}) array of numbers with n >= 1, got {g.dtype} {g.shape}")
        if not np.all(np.isfinite(g)):
            raise ConfigError(f"{where}: {k!r} holds a non-finite goal")
        out[k] = g.astype(float)
    for k, v in seeds.items():
        v = np.asarray(v)
        if (k not in out or v.shape != (len(out[k]),) or v.dtype.kind not in "iu"
                or (v.size and not 0 <= int(v.min()) <= int(v.max()) < 2**63)):
            raise ConfigError(f"{where}: '{k}{SEED}' must be {len(out.get(k, ()))} integer reset seeds in [0, 2^63) of "
                              f"the goals of {k!r}, got {v.dtype} {v.shape}")
    ordered = {k: out[k] for k in env.outcome_spaces if k in out}
    return Goals(ordered, seeds) if seeds else ordered


def source(env: Environment) -> str:
    """Where :func:`goals_for` takes ``env``'s goals from: "shipped" or "generated"."""
    cls = type(env)
    default = env.parameters() == cls.default_parameters() and env_reference(cls) == env.name
    return "shipped" if default and shipped(env.name) is not None else "generated"
