"""Algorithms as configurations of the one learner (docs/design.md, "The loop").

An algorithm is a name, a preset of configuration keys, and the strategies
it gives the learner.  ``make_learner(name, env, seed, overrides)`` resolves
the configuration (defaults < algorithm preset < overrides) and builds it.

=========  ==================================================  ===========  ==================
name       strategies                                          task set     compound actions
=========  ==================================================  ===========  ==================
random     random compound actions                             none         1..max_primitives
sagg-riac  goal-directed action exploration, interest regions  static       one primitive
sgim-acts  SAGG-RIAC + mimicry of each teacher's actions        static       one primitive
im-pb      action exploration, procedure babbling              static       procedures
sgim-pb    IM-PB + mimic an action / emulate a procedure,      static       procedures
           per teacher and kind it offers
chime      action-space exploration, outcome-space             dynamic      planning
           exploration (sgim.chime)                            (emerging)
sgim-saht  CHIME's two + procedure babbling over the           dynamic      planning and
           discovered tasks + mimic / emulate per teacher      (emerging)   procedures, closed
           (where the env has teachers)                                     loop (chime.unified)
=========  ==================================================  ===========  ==================

An algorithm with a dynamic task set also builds the learner's ``models``
(``Algorithm.models``); its strategies builder then receives them and the
learner starts with no task.

Teachers are the environment's (``env.default_teachers()``), configured by
``teacher.<name>.*`` keys; their demonstration sets are made from the run's
seed (``SeedSequence(seed)`` child 3; the learner uses children 0 to 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .config import PARAMETERS, ConfigError, integer, resolve
from .envs import Environment, UnknownNameError, env_class
from .learner import Learner
from .strategies import (ActionExploration, EmulateProcedure, MimicAction, ProcedureBabbling, RandomAction,
                         Strategy)
from .teachers import build_teachers, check_teachers, teacher_keys


@dataclass(frozen=True)
class Algorithm:
    name: str
    description: str
    strategies: Callable[..., list[Strategy]]
    preset: dict = field(default_factory=dict)
    models: Callable[[dict, Environment, int], object] | None = None


def teacher_rng(seed: int) -> np.random.Generator:
    """The generator of the teachers' demonstration sets: child 3 of the run's SeedSequence."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(3,)))


def _teachers(c: dict, env: Environment, seed: int, kinds: tuple[str, ...]):
    declared = check_teachers(c, env.outcome_spaces)
    teachers = build_teachers(env.clone(), declared, kinds, teacher_rng(seed))
    if not teachers:
        raise ConfigError(f"{env.name} has no {' or '.join(kinds)} teacher to imitate (env.default_teachers(), "
                          "teacher.<name>.* keys): use an algorithm without teachers (sagg-riac"
                          + (", im-pb" if len(env.outcome_spaces) > 1 else "") + ")")
    return teachers


def _random(c: dict, env: Environment, seed: int) -> list[Strategy]:
    return [RandomAction(c["explore.max_primitives"])]


def _sagg_riac(c: dict, env: Environment, seed: int) -> list[Strategy]:
    return [ActionExploration(c["explore.noise"], c["explore.random_rate"], c["explore.max_primitives"])]


def _sgim_acts(c: dict, env: Environment, seed: int) -> list[Strategy]:
    mimicry = [MimicAction(t, c["explore.noise"], c["explore.max_primitives"])
               for t in _teachers(c, env, seed, ("action",))]
    return _sagg_riac(c, env, seed) + mimicry


def _procedures(kind: type, c: dict, env: Environment, instead: str) -> Strategy:
    """Procedure babbling of class ``kind`` (its parameters checked): procedures need two outcome spaces."""
    if len(env.outcome_spaces) < 2:
        raise ConfigError(f"procedures decompose a goal into subgoals of other outcome spaces; {env.name} has one "
                          f"({', '.join(env.outcome_spaces)}): use {instead} there")
    try:
        return kind(c["procedure.length"], c["procedure.noise"], c["explore.max_primitives"])
    except ValueError as e:
        raise ConfigError(str(e)) from None


def _imitation(c: dict, env: Environment, seed: int) -> list[Strategy]:
    """SGIM-PB's social strategies: per teacher, what to imitate, one strategy per kind it answers with."""
    social: list[Strategy] = []
    for t in _teachers(c, env, seed, ("action", "procedure")):
        if "action" in t.kinds:
            social.append(MimicAction(t, c["explore.noise"], c["explore.max_primitives"]))
        if "procedure" in t.kinds:
            social.append(EmulateProcedure(t, c["procedure.noise"], c["explore.max_primitives"]))
    return social


def _im_pb(c: dict, env: Environment, seed: int) -> list[Strategy]:
    procedure = _procedures(ProcedureBabbling, c, env, "sagg-riac or sgim-acts")
    # as in IM-PB: the action strategy explores primitives (SAGG-RIAC); sequences come from procedures
    return [ActionExploration(c["explore.noise"], c["explore.random_rate"], 1), procedure]


def _sgim_pb(c: dict, env: Environment, seed: int) -> list[Strategy]:
    return _im_pb(c, env, seed) + _imitation(c, env, seed)


def _chime_models(c: dict, env: Environment, seed: int, unified: bool = False):
    from .chime import ModelSet, Params, UnifiedTasks

    for key in ("chime.max_plan_length", "chime.random_length"):
        if c[key] > c["explore.max_primitives"]:
            raise ConfigError(f"{key} ({c[key]}) must be <= explore.max_primitives ({c['explore.max_primitives']})")
    for name in c["chime.observables"]:
        if name not in env.outcome_spaces:
            raise ConfigError(f"chime.observables: unknown observable {name!r}; observables: {', '.join(env.outcome_spaces)}")
    return (UnifiedTasks if unified else ModelSet)(Params.from_config(c), seed)


def _chime(c: dict, env: Environment, seed: int, models) -> list[Strategy]:
    from .chime import ActionSpaceExploration, OutcomeSpaceExploration

    return [ActionSpaceExploration(models, c["chime.random_length"]), OutcomeSpaceExploration(models, c["explore.noise"])]


def _saht_models(c: dict, env: Environment, seed: int):
    return _chime_models(c, env, seed, unified=True)


def _sgim_saht(c: dict, env: Environment, seed: int, models) -> list[Strategy]:
    from .chime import DiscoveredProcedureBabbling

    procedure = _procedures(DiscoveredProcedureBabbling, c, env, "chime")
    social = _imitation(c, env, seed) if check_teachers(c, env.outcome_spaces) else []   # where the env has teachers
    return _chime(c, env, seed, models) + [procedure] + social


ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in [
        Algorithm("random", "Random: random compound actions of 1..max_primitives primitives, no goals",
                  _random, {"explore.max_primitives": 4}),
        Algorithm("sagg-riac", "SAGG-RIAC: goal babbling by interest regions, perturbed best known primitive",
                  _sagg_riac, {"explore.max_primitives": 1}),
        Algorithm("sgim-acts", "SGIM-ACTS: SAGG-RIAC + choosing when and which action teacher to mimic",
                  _sgim_acts, {"explore.max_primitives": 1}),
        Algorithm("im-pb", "IM-PB: interest-driven choice of action exploration or procedure babbling per task",
                  _im_pb, {"explore.max_primitives": 4}),
        Algorithm("sgim-pb", "SGIM-PB: IM-PB + choosing who, what (action or procedure) and when to imitate",
                  _sgim_pb, {"explore.max_primitives": 4}),
        Algorithm("chime", "CHIME: models discovered from data (tasks emerge), closed-loop planning through them",
                  _chime, {"explore.max_primitives": 10}, models=_chime_models),
        Algorithm("sgim-saht", "SGIM-SAHT: CHIME's emerging tasks and plans + procedure babbling over them + "
                  "choosing who, what and when to imitate, in one learner", _sgim_saht,
                  {"explore.max_primitives": 10}, models=_saht_models),
    ]
}


UNUSED: dict[str, tuple[str, ...]] = {
    "random": ("interest.", "explore.noise", "explore.random_rate", "procedure.", "teacher.", "chime."),
    "sagg-riac": ("procedure.", "teacher.", "chime."),
    "sgim-acts": ("procedure.", "chime."),
    "im-pb": ("teacher.", "chime."),
    "sgim-pb": ("chime.",),
    "chime": ("procedure.", "teacher.", "chime.plan_record"),
    "sgim-saht": (),
}
"""Keys (or key prefixes) an algorithm never reads: random has no goals, only IM-PB and SGIM-PB have
procedures, only the SGIM algorithms ask teachers, only CHIME has models."""


def unused_keys(algo_name: str, keys) -> list[str]:
    """The keys among ``keys`` that the algorithm never reads (a ``--set`` of one is warned about, not
    refused: a sweep may cross algorithms with one grid)."""
    unused = UNUSED.get(algo_name, ())
    return [k for k in keys if any(k == u or (u.endswith(".") and k.startswith(u)) for u in unused)]


def algorithm(name: str) -> Algorithm:
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise UnknownNameError(f"unknown algorithm {name!r}; choose one of: {', '.join(ALGORITHMS)}") from None


def resolve_config(env: str | Environment, algo_name: str, overrides: dict | None = None) -> dict:
    """The full configuration of (env, algorithm) with ``overrides`` (dotted keys; ``env.<param>`` for the env).

    ``env`` is a registered name or an environment object (its current parameters are taken)."""
    algo = algorithm(algo_name)
    if isinstance(env, type) and issubclass(env, Environment):
        raise TypeError(f"env must be an environment object or a name, got the class {env.__name__}: give {env.__name__}()")
    if not isinstance(env, (str, Environment)):
        raise TypeError(f"env must be an environment object or a registered name, got {env!r}")
    env_obj = env_class(env)() if isinstance(env, str) else env
    defaults = {k: p.default for k, p in PARAMETERS.items()}
    defaults.update(algo.preset)
    table = {f"env.{k}": p for k, p in type(env_obj).parameter_table().items()}
    defaults.update({f"env.{k}": v for k, v in env_obj.parameters().items()})
    defaults.update(teacher_keys(env_obj))
    config = resolve(defaults, dict(overrides or {}), {**PARAMETERS, **table})
    total = config["interest.p_interest"] + config["interest.p_random"] + config["interest.p_poor"]
    if abs(total - 1) > 1e-9:
        raise ConfigError(f"interest.p_interest + interest.p_random + interest.p_poor must sum to 1, got {total:g}")
    return config


def env_parameters(config: dict) -> dict:
    return {k[4:]: v for k, v in config.items() if k.startswith("env.")}


def make_env_from(env_name: str, config: dict) -> Environment:
    try:
        return env_class(env_name)(**env_parameters(config))
    except ValueError as e:
        raise ConfigError(str(e)) from None


def make_learner(algo_name: str, env: Environment | str, seed: int = 0, overrides: dict | None = None,
                 **kw_overrides) -> Learner:
    """A learner running algorithm ``algo_name`` on ``env`` (an environment or its name).

    Overrides are dotted keys, given as a dict or as keywords with ``__`` for
    the dot (``make_learner("sagg-riac", "arm-pen-joysticks", interest__window=30)``).
    """
    seed = integer("seed", seed, 0, 2 ** 63 - 1)
    if overrides is not None and not isinstance(overrides, dict):
        raise TypeError(f"overrides must be a dict of key: value, got {overrides!r}")
    overrides = dict(overrides or {})
    overrides.update({k.replace("__", "."): v for k, v in kw_overrides.items()})
    if not isinstance(env, str) and any(k.startswith("env.") for k in overrides):
        raise ConfigError("env.* parameters go to make_env when an environment object is given")
    config = resolve_config(env, algo_name, overrides)
    if isinstance(env, str):
        env = make_env_from(env, config)
    return build_learner(algo_name, env, config, seed)


def build_learner(algo_name: str, env: Environment, config: dict, seed: int) -> Learner:
    """The learner of algorithm ``algo_name`` with a resolved ``config`` on ``env``."""
    algo = algorithm(algo_name)
    if algo.models is None:
        return Learner(env, algo.strategies(config, env, seed), config, seed)
    models = algo.models(config, env, seed)
    return Learner(env, algo.strategies(config, env, seed, models), config, seed, tasks=[], models=models)
