"""Teachers: experts the learner may ask for a demonstration (SGIM-ACTS, SGIM-PB; paper section 5).

A teacher is expert in some outcome spaces and holds a fixed, finite set of
demonstrations, made once from the run's seed by the environment's own
scripted solver (``env.demonstrate`` for actions, ``env.demonstrate_procedure``
for procedures) and kept with the outcome each one reached.  Asked for a goal
w_g of one of its spaces, it answers with its demonstration whose outcome is
nearest w_g (normalised distance), in one of the kinds it offers:

* ``action``: the demonstrated compound action;
* ``procedure``: the demonstrated procedure, e.g. for a drawing from a to b:
  (pen at a, pen at b), where the environment can decompose the space
  (``env.demonstrate_procedure``; its demonstrations then answer in both kinds).

What to imitate is the learner's choice: one strategy per (teacher, kind)
(:mod:`sgim.strategies.imitation`), chosen by interest.  Teachers are declared
per environment (``env.default_teachers()``) and configured by the keys
``teacher.<name>.spaces``, ``.kinds``, ``.demos`` and ``.cost`` (asking costs
more than autonomous exploration: default 5).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .config import ConfigError

KINDS = ("action", "procedure")


@dataclass
class Teacher:
    """An expert of ``spaces`` with, per space, demonstrations (compound actions, and their procedures when
    the teacher offers that kind) and the normalised outcomes they reach."""

    name: str
    kinds: tuple[str, ...]
    cost: float
    spaces: tuple[str, ...]
    outcomes: dict[str, np.ndarray]
    demos: dict[str, list]
    procedures: dict[str, list] = field(default_factory=dict)

    _checkpoint_transient = ("_trees",)  # a checkpoint drops the cKDTrees; _checkpoint_restore rebuilds them

    def __post_init__(self) -> None:
        self._trees = {s: cKDTree(o) for s, o in self.outcomes.items()}

    def _checkpoint_restore(self) -> None:
        self.__post_init__()

    def answer(self, space: str, goal_u: np.ndarray, kind: str = "action"):
        """The demonstration whose outcome is nearest the normalised goal: its compound action, or with
        ``kind="procedure"`` its Procedure."""
        if space not in self._trees:
            raise ValueError(f"teacher {self.name!r} is not expert in {space!r}; it knows {', '.join(self.spaces)}")
        if kind not in self.kinds:
            raise ValueError(f"teacher {self.name!r} answers with {' or '.join(self.kinds)}, not {kind!r}")
        _, i = self._trees[space].query(goal_u)
        return (self.procedures if kind == "procedure" else self.demos)[space][int(i)]


def teacher_keys(env) -> dict[str, object]:
    """The configuration keys of the environment's teachers with their defaults."""
    out: dict[str, object] = {}
    for name, spec in env.default_teachers().items():
        for key in ("spaces", "kinds", "demos", "cost"):
            out[f"teacher.{name}.{key}"] = spec[key]
    return out


def check_teachers(config: dict, spaces: dict) -> dict[str, dict]:
    """Teacher declarations from ``config``; ConfigError naming the key for an unknown space or kind,
    an empty demonstration set or a cost that is not positive."""
    teachers: dict[str, dict] = {}
    for key, value in config.items():
        if key.startswith("teacher."):
            _, name, what = key.split(".", 2)
            teachers.setdefault(name, {})[what] = value
    for name, spec in teachers.items():
        for space in spec["spaces"]:
            if space not in spaces:
                raise ConfigError(f"teacher.{name}.spaces: unknown outcome space {space!r}; spaces: {', '.join(spaces)}")
        if not spec["spaces"]:
            raise ConfigError(f"teacher.{name}.spaces: a teacher is expert in at least one space")
        if not spec["kinds"] or any(k not in KINDS for k in spec["kinds"]):
            raise ConfigError(f"teacher.{name}.kinds must be a non-empty list of {', '.join(KINDS)}, "
                              f"got {spec['kinds']!r}")
        if spec["demos"] < 1:
            raise ConfigError(f"teacher.{name}.demos must be >= 1, got {spec['demos']}")
        if not spec["cost"] > 0:
            raise ConfigError(f"teacher.{name}.cost must be > 0, got {spec['cost']}")
    return teachers


def build_teachers(env, declarations: dict[str, dict], kinds: tuple[str, ...], rng: np.random.Generator,
                   max_tries: int = 20) -> list[Teacher]:
    """Make the demonstration sets of the declared teachers that offer any of ``kinds`` (each teacher keeps
    those of its kinds), in ``env`` (a copy of the learner's: making them must not disturb the learner's
    world).  A teacher offering procedures demonstrates with ``env.demonstrate_procedure``, whose
    procedures come with the compound actions that realise them."""
    teachers = []
    for name, spec in declarations.items():
        offered = tuple(k for k in KINDS if k in spec["kinds"] and k in kinds)
        if not offered:
            continue
        outcomes, demos, procedures = {}, {}, {}
        for space in spec["spaces"]:
            kept_o, kept_d, kept_p = [], [], []
            for _ in range(spec["demos"] * max_tries):
                if "procedure" in offered:
                    try:
                        procedure, actions = env.demonstrate_procedure(space, rng)
                    except ValueError:
                        raise ConfigError(f"teacher.{name}.kinds: {env.name} cannot demonstrate a procedure for "
                                          f"{space!r}; offer only action there") from None
                else:
                    procedure, actions = None, env.demonstrate(space, rng)
                env.reset()
                obs = env.execute(actions)
                if obs.changed[space]:
                    kept_o.append(env.outcome_spaces[space].normalise(obs.outcomes[space]))
                    kept_d.append(actions)
                    kept_p.append(procedure)
                    if len(kept_o) == spec["demos"]:
                        break
            if not kept_o:
                raise ConfigError(f"teacher.{name}: its solver never reached {space!r}")
            outcomes[space], demos[space] = np.asarray(kept_o), kept_d
            if "procedure" in offered:
                procedures[space] = kept_p
        teachers.append(Teacher(name, offered, float(spec["cost"]), tuple(spec["spaces"]), outcomes, demos,
                                procedures))
    return teachers


__all__ = ["KINDS", "Teacher", "build_teachers", "check_teachers", "teacher_keys"]
