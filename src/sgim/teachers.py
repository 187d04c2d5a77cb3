"""Teachers: experts the learner may ask for a demonstration (SGIM-ACTS, SGIM-PB; paper section 5).

A teacher is expert in some outcome spaces and holds a fixed, finite set of
demonstrations, made once from the run's seed by the environment's own
scripted solver (``env.demonstrate`` for actions, ``env.demonstrate_procedure``
for procedures) and kept with the outcome each one reached.  Asked for a goal
w_g of one of its spaces, it answers with its demonstration whose outcome is
nearest w_g (normalised distance).  Two kinds:

* ``action`` teachers (simple tasks) demonstrate a compound action;
* ``procedure`` teachers (complex tasks) demonstrate a procedure, e.g. for a
  drawing from a to b: (pen at a, pen at b).

Teachers are declared per environment (``env.default_teachers()``) and
configured by the keys ``teacher.<name>.spaces``, ``.kind``, ``.demos`` and
``.cost`` (asking costs more than autonomous exploration: default 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .config import ConfigError

KINDS = ("action", "procedure")


@dataclass
class Teacher:
    """An expert of ``spaces`` with, per space, demonstrations and the normalised outcomes they reach."""

    name: str
    kind: str
    cost: float
    spaces: tuple[str, ...]
    outcomes: dict[str, np.ndarray]
    demos: dict[str, list]

    _checkpoint_transient = ("_trees",)  # a checkpoint drops the cKDTrees; _checkpoint_restore rebuilds them

    def __post_init__(self) -> None:
        self._trees = {s: cKDTree(o) for s, o in self.outcomes.items()}

    def _checkpoint_restore(self) -> None:
        self.__post_init__()

    def answer(self, space: str, goal_u: np.ndarray):
        """The demonstration (compound action or Procedure) whose outcome is nearest the normalised goal."""
        if space not in self._trees:
            raise ValueError(f"teacher {self.name!r} is not expert in {space!r}; it knows {', '.join(self.spaces)}")
        _, i = self._trees[space].query(goal_u)
        return self.demos[space][int(i)]


def teacher_keys(env) -> dict[str, object]:
    """The configuration keys of the environment's teachers with their defaults."""
    out: dict[str, object] = {}
    for name, spec in env.default_teachers().items():
        for field in ("spaces", "kind", "demos", "cost"):
            out[f"teacher.{name}.{field}"] = spec[field]
    return out


def check_teachers(config: dict, spaces: dict) -> dict[str, dict]:
    """Teacher declarations from ``config``; ConfigError naming the key for an unknown space or kind,
    an empty demonstration set or a cost that is not positive."""
    teachers: dict[str, dict] = {}
    for key, value in config.items():
        if key.startswith("teacher."):
            _, name, field = key.split(".", 2)
            teachers.setdefault(name, {})[field] = value
    for name, spec in teachers.items():
        for space in spec["spaces"]:
            if space not in spaces:
                raise ConfigError(f"teacher.{name}.spaces: unknown outcome space {space!r}; spaces: {', '.join(spaces)}")
        if not spec["spaces"]:
            raise ConfigError(f"teacher.{name}.spaces: a teacher is expert in at least one space")
        if spec["kind"] not in KINDS:
            raise ConfigError(f"teacher.{name}.kind must be one of {', '.join(KINDS)}, got {spec['kind']!r}")
        if spec["demos"] < 1:
            raise ConfigError(f"teacher.{name}.demos must be >= 1, got {spec['demos']}")
        if not spec["cost"] > 0:
            raise ConfigError(f"teacher.{name}.cost must be > 0, got {spec['cost']}")
    return teachers


def build_teachers(env, declarations: dict[str, dict], kinds: tuple[str, ...], rng: np.random.Generator,
                   max_tries: int = 20) -> list[Teacher]:
    """Make the demonstration sets of the declared teachers of the given kinds, in ``env`` (a copy of the
    learner's: making them must not disturb the learner's world)."""
    teachers = []
    for name, spec in declarations.items():
        if spec["kind"] not in kinds:
            continue
        outcomes, demos = {}, {}
        for space in spec["spaces"]:
            kept_o, kept_d = [], []
            for _ in range(spec["demos"] * max_tries):
                if spec["kind"] == "procedure":
                    procedure, actions = env.demonstrate_procedure(space, rng)
                else:
                    procedure, actions = None, env.demonstrate(space, rng)
                env.reset()
                obs = env.execute(actions)
                if obs.changed[space]:
                    kept_o.append(env.outcome_spaces[space].normalise(obs.outcomes[space]))
                    kept_d.append(procedure if procedure is not None else actions)
                    if len(kept_o) == spec["demos"]:
                        break
            if not kept_o:
                raise ConfigError(f"teacher.{name}: its solver never reached {space!r}")
            outcomes[space], demos[space] = np.asarray(kept_o), kept_d
        teachers.append(Teacher(name, spec["kind"], float(spec["cost"]), tuple(spec["spaces"]), outcomes, demos))
    return teachers


__all__ = ["KINDS", "Teacher", "build_teachers", "check_teachers", "teacher_keys"]
