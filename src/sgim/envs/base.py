"""The environment contract (docs/design.md, "Environments").

An environment is non-rewarding and episodic (paper section 2.1).  It declares

* ``action_space``: the primitive action space A (an :class:`~sgim.spaces.ActionSpace` of R^p);
* ``outcome_spaces``: its named observable spaces Omega_i, in a fixed order;
* ``context_spaces``: named spaces of the context S observed at reset (e.g.
  object sizes), empty when the world always starts the same;
* ``context_frames``: the outcome spaces observed relative to where the episode
  started, {outcome space: context space holding its value at reset (same
  dimension)}: the static inverse models compare such an outcome as its
  displacement w - s (an object pushed from where it lay); empty by default;
* ``model_context``: the task's context S_T of the static algorithms' predefined
  tasks, {outcome space: the context spaces its inverse model compares contexts
  on}; a space not listed (and every space by default) uses every context space;
* its parameters: the arguments of ``__init__``, each with a default and a type
  annotation, and in ``PARAMETERS`` their meaning and rule (:class:`EnvParam`); a
  subclass (a preset) may change defaults in ``DEFAULTS`` without repeating ``__init__``.
  They are validated before the body of ``__init__`` runs (a bad value raises
  :class:`~sgim.config.ConfigError` naming ``env.<key>``), are what
  ``parameters()`` returns and ``config.toml`` records, and are what
  ``clone()`` rebuilds from.

and implements

* ``reset(seed=None) -> context``: put the world in its initial state.  With a
  seed, the base class (re)creates ``self.np_random``, the environment's only
  ``numpy.random.Generator`` (call ``super().reset(seed=seed)`` first, as in
  Gymnasium); the context ({name: array} over ``context_spaces``, empty when
  there are none) is what the robot observes before acting.
* ``execute(actions, record=False) -> Observation``: run a compound action
  ``[a_1 .. a_n]`` (an (n, p) array, any n >= 1) from the current state and
  observe every outcome space.  Running the primitives one call at a time from
  the same reset gives the same final observation as the compound action
  (closed-loop planners rely on it).  Invalid actions raise ``ValueError``
  before anything moves.  With ``record=True`` the observation's ``trace``
  holds what happened (paths, grabs, strokes, sounds, bodies): what
  :mod:`sgim.report.episodes` draws.  An environment draws nothing.
* ``observe() -> Observation``: the outcomes of the current state without acting.
* ``execute_many(actions) -> (outcomes, changed)``: ``reset`` and ``execute`` each of a list of
  compound actions, as columns (a batch, ``learner.batch``); the default loops.
* ``demonstrate(space, rng)`` (optional): the environment's own solver, a compound action
  reaching a random reachable point of ``space``, planned from the current state, which it
  leaves unchanged; ``demonstrate_procedure(space, rng)`` likewise as subgoals
  (test goals and teachers).
* ``get_state() / set_state(state)``: what a checkpoint needs to continue
  identically (JSON-able values and numpy arrays).

``changed`` of an outcome follows one rule (:meth:`Environment.changed`): it has a
value (no NaN) that differs from its value at reset by more than the
environment's ``change_tolerance`` in some coordinate.  Which observable spaces
are tasks is the algorithm's business, not the environment's.  Given the same
seed and the same calls an environment returns the same observations;
:func:`sgim.envs.checker.check_env` checks every promise above.
"""

from __future__ import annotations

import functools
import inspect
import typing
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..config import ConfigError, Param, convert
from ..spaces import ActionSpace, OutcomeSpace

TEACHER_DEMOS = 200
"""Demonstrations a teacher holds per space, unless its declaration says otherwise."""
TEACHER_COST = 5.0
"""The cost of asking a teacher, against 1 for autonomous exploration, unless its declaration says otherwise."""


@dataclass
class Observation:
    """What one episode produced.

    ``outcomes[name]``: the point reached in each outcome space (NaN where the
    space has no value this episode, e.g. no stroke was drawn).
    ``changed[name]``: whether that outcome differs from its value at reset;
    a learner only learns to control what it changed.
    ``trace``: what happened during the episode, filled when ``record=True``.
    """

    outcomes: dict[str, np.ndarray]
    changed: dict[str, bool]
    trace: dict = field(default_factory=dict)


@dataclass(frozen=True)
class EnvParam:
    """The meaning of an environment parameter and its rule: ``check(value) -> bool`` on the converted
    value, ``rule`` the same in words (``config.positive()`` and friends give both)."""

    doc: str
    rule: tuple[Callable[[Any], bool], str] | None = None


def teacher(spaces: list[str], kinds: list[str], demos: int = TEACHER_DEMOS, cost: float = TEACHER_COST) -> dict:
    """A teacher declaration for ``default_teachers`` (see :mod:`sgim.teachers`): what it answers with,
    ``["action"]``, or ``["action", "procedure"]`` where ``demonstrate_procedure`` decomposes its spaces."""
    return {"spaces": list(spaces), "kinds": list(kinds), "demos": int(demos), "cost": float(cost)}


class Environment(ABC):
    """Base class of every sgim environment (see the module docstring for the contract)."""

    name: str = ""
    description: str = ""
    action_space: ActionSpace
    outcome_spaces: dict[str, OutcomeSpace]
    context_spaces: dict[str, OutcomeSpace] = {}
    context_frames: dict[str, str] = {}
    model_context: dict[str, tuple[str, ...]] = {}
    PARAMETERS: dict[str, EnvParam] = {}
    DEFAULTS: dict = {}
    change_tolerance: float = 1e-9
    _parameters: dict = {}

    def __init_subclass__(cls, **kwargs) -> None:
        """Wrap a subclass's ``__init__`` so that its arguments are converted and validated before its body
        runs, and recorded as the environment's ``parameters()``."""
        super().__init_subclass__(**kwargs)
        init = cls.__dict__.get("__init__")
        if init is None:
            return

        @functools.wraps(init)
        def __init__(self, *args, **kw) -> None:
            outermost = "_parameters" not in self.__dict__
            values = (type(self) if outermost else cls)._bind(args, kw)   # the outermost: the class's own defaults
            if outermost:
                self._parameters = values
            init(self, **values)

        cls.__init__ = __init__
        cls._original_init = init

    def __init__(self) -> None:
        self.np_random = np.random.default_rng(0)

    # -------------------------------------------------------------- parameters
    @classmethod
    def parameter_table(cls) -> dict[str, Param]:
        """Every parameter of the environment: its default and type (from ``__init__``'s signature), meaning
        and rule (from ``PARAMETERS``), as configuration keys without the ``env.`` prefix."""
        init = cls.__dict__.get("_original_init")
        if init is None:
            for base in cls.__mro__[1:]:
                init = base.__dict__.get("_original_init")
                if init is not None:
                    break
        if init is None:
            return {}
        return _table(cls, init)

    @classmethod
    def default_parameters(cls) -> dict:
        """The default value of every parameter (without building the environment)."""
        return {k: p.default for k, p in cls.parameter_table().items()}

    @classmethod
    def _bind(cls, args: tuple, kw: dict) -> dict:
        """The arguments of one ``__init__`` call, defaults filled in, converted and checked (ConfigError)."""
        table = cls.parameter_table()
        names = list(table)
        if len(args) > len(names):
            raise TypeError(f"{cls.__name__} takes {len(names)} parameters, got {len(args)} positional arguments")
        given = dict(zip(names, args))
        for k, v in kw.items():
            if k not in table:
                raise ConfigError(f"unknown parameter 'env.{k}' of {cls.name or cls.__name__}; parameters: "
                                  f"{', '.join(names) or 'none'}")
            if k in given:
                raise TypeError(f"{cls.__name__} got two values for {k!r}")
            given[k] = v
        values = {}
        for k, p in table.items():
            value = given.get(k, p.default)
            if value is inspect.Parameter.empty:
                raise ConfigError(f"env.{k} has no default: give it a value")
            v = convert(f"env.{k}", value, p.hint) if p.hint is not None else value
            if p.check is not None and v is not None and not p.check(v):
                raise ConfigError(f"env.{k} must be {p.rule}, got {value!r}")
            values[k] = v
        return values

    def parameters(self) -> dict:
        """The environment's parameters and their values (written to config.toml; ``clone()`` rebuilds from them)."""
        return {k: list(v) if isinstance(v, list) else dict(v) if isinstance(v, dict) else v
                for k, v in self._parameters.items()}

    def clone(self) -> "Environment":
        """A new environment of the same class and parameters, in its initial state (``np_random`` seeded 0):
        the copy in which teachers make their demonstrations and the test phase runs."""
        return type(self)(**self.parameters())

    # ----------------------------------------------------------------- contract
    @abstractmethod
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Return the world to its initial state and give the context {name: array}.  With ``seed``:
        ``self.np_random = default_rng(seed)`` first (subclasses call ``super().reset(seed=seed)``)."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        return {}

    @abstractmethod
    def execute(self, actions: np.ndarray, record: bool = False) -> Observation:
        """Run a compound action from the current state and observe every outcome space."""

    @abstractmethod
    def observe(self) -> Observation:
        """The outcomes of the current state, as an empty compound action would leave them."""

    def changed(self, value: np.ndarray, rest: np.ndarray) -> bool:
        """``changed`` of an outcome: it has a value (no NaN) that differs from ``rest``, its value at reset, by
        more than ``change_tolerance`` in some coordinate (any value differs from a NaN at reset).  Plain
        Python: outcomes are a few numbers, checked every episode."""
        tolerance = self.change_tolerance
        changed = False
        for x, y in zip(np.asarray(value).ravel().tolist(), np.asarray(rest).ravel().tolist()):
            if x != x:
                return False
            if not abs(x - y) <= tolerance:
                changed = True
        return changed

    def execute_many(self, actions: list[np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``reset()`` then ``execute(a)`` for each compound action in turn (a batch of episodes,
        ``learner.batch``), as columns: ({space: (m, dim)}, {space: (m,) bool}).  An environment may do it
        in one vectorised pass with the same outcome distribution."""
        observations = []
        for a in actions:
            self.reset()
            observations.append(self.execute(a))
        outcomes = {k: np.array([o.outcomes[k] for o in observations], dtype=float).reshape(len(actions), s.dim)
                    for k, s in self.outcome_spaces.items()}
        return outcomes, {k: np.array([o.changed[k] for o in observations], dtype=bool) for k in self.outcome_spaces}

    def record_episode(self, actions: np.ndarray) -> Observation:
        """``reset()`` then ``execute(actions, record=True)``: the episode with its trace (for drawing it)."""
        self.reset()
        return self.execute(actions, record=True)

    def demonstrate(self, space: str, rng: np.random.Generator) -> np.ndarray:
        """A scripted compound action reaching a random reachable point of ``space``, planned from the
        current state, which it leaves unchanged (the environment's own solver: used for test goals and
        teachers)."""
        raise NotImplementedError(f"{type(self).__name__} has no scripted solver")

    def demonstrate_procedure(self, space: str, rng: np.random.Generator):
        """A scripted decomposition of a random reachable goal of ``space``: ``(Procedure, actions)``, the
        subgoals and the compound action that realises them (for procedure teachers), leaving the state
        unchanged.  ValueError for a space the environment does not decompose."""
        raise ValueError(f"{type(self).__name__} has no scripted procedure for {space!r}")

    def default_teachers(self) -> dict[str, dict]:
        """The teachers of this environment, {name: :func:`teacher`} (see :mod:`sgim.teachers`)."""
        return {}

    def get_state(self) -> dict:
        """Everything needed to continue identically after a checkpoint: JSON-able values and numpy arrays.

        The default holds the generator's state; an environment whose world
        persists across episodes (objects not put back at reset) adds it."""
        return {"np_random": self.np_random.bit_generator.state}

    def set_state(self, state: dict) -> None:
        """Inverse of :meth:`get_state`."""
        self.np_random.bit_generator.state = state["np_random"]


@functools.cache
def _table(cls: type, init: Callable) -> dict[str, Param]:
    signature = inspect.signature(init)
    try:
        hints = typing.get_type_hints(init)
    except Exception:   # an annotation that does not resolve: take the defaults' types
        hints = {}
    table = {}
    for name, p in list(signature.parameters.items())[1:]:
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        hint = hints.get(name)
        default = cls.DEFAULTS.get(name, p.default)
        if hint is None and default is not inspect.Parameter.empty and default is not None:
            hint = _hint_of(default)
        declared = cls.PARAMETERS.get(name, EnvParam(""))
        check, rule = declared.rule if declared.rule else (None, "")
        if isinstance(default, tuple):
            default = list(default)
        table[name] = Param(default, declared.doc, check, rule, hint)
    return table


def _hint_of(value) -> Any:
    """The type of a default value without an annotation."""
    if isinstance(value, (list, tuple)):
        items = {type(v) for v in value}
        return list[items.pop()] if len(items) == 1 else list
    return type(value)
