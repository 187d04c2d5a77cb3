"""Environments, by name: ``make_env(name, **parameters)``.

A name is resolved in this order (:func:`env_class`):

1. the registry :data:`ENVIRONMENTS`: the built-in environments and every class given to
   :func:`register_env` (a function or a class decorator);
2. the entry-point group ``sgim.envs`` of the installed packages: a package declares
   ``[project.entry-points."sgim.envs"] my-robot = "my_package.robot:MyRobot"`` and its environment
   appears in ``sgim envs``, ``sgim run --env my-robot``, sweeps (local processes and Dask workers)
   and checkpoints;
3. ``package.module:Class``, the import path of an unregistered Environment subclass.

:func:`env_reference` gives what to record so that another process finds the class again (the name
when the registry or an entry point knows it, else ``module:Class``).
"""

from __future__ import annotations

import importlib
import sys

from .arm_pen_joysticks import ArmPenJoysticks
from .arm_sounds import ArmSounds
from .base import Environment, EnvParam, Observation, teacher
from .gymnasium import GymPusher, GymReacher, GymnasiumEnv
from .mobile_push import MobilePush
from .simple_arm import SimpleArm

ENVIRONMENTS: dict[str, type[Environment]] = {
    cls.name: cls for cls in (ArmPenJoysticks, ArmSounds, MobilePush, SimpleArm, GymnasiumEnv, GymReacher, GymPusher)
}
"""The registered environments by name (the built-in ones and those given to :func:`register_env`)."""

ENTRY_POINTS = "sgim.envs"


class UnknownNameError(ValueError):
    """An environment or algorithm name that does not exist (the message lists the valid ones)."""


def register_env(cls: type[Environment] | None = None, *, name: str | None = None, replace: bool = False):
    """Register the Environment subclass ``cls`` under ``name`` (default ``cls.name``); usable as a class
    decorator, ``@register_env`` or ``@register_env(name="my-robot")``.  Registering another class under
    a taken name raises ValueError unless ``replace``."""

    def register(c: type[Environment]) -> type[Environment]:
        if not (isinstance(c, type) and issubclass(c, Environment)):
            raise TypeError(f"register_env expects an Environment subclass, got {c!r}")
        key = name or c.name
        if not key or not isinstance(key, str) or ":" in key:
            raise ValueError(f"{c.__name__}: an environment needs a name without ':' (class attribute `name`)")
        if not replace and ENVIRONMENTS.get(key, c) is not c:
            raise ValueError(f"environment name {key!r} is taken by {_path(ENVIRONMENTS[key])}; "
                             "give another name or replace=True")
        ENVIRONMENTS[key] = c
        return c

    return register if cls is None else register(cls)


def entry_points() -> dict[str, str]:
    """{name: "module:Class"} of the environments installed packages declare in the ``sgim.envs`` group."""
    from importlib.metadata import entry_points as found

    return {ep.name: ep.value for ep in found(group=ENTRY_POINTS)}


def env_class(name: str, imports: bool = True) -> type[Environment]:
    """The environment class of ``name``: registered, declared by an entry point, or ``module:Class``.

    With ``imports=False`` (a checkpoint being loaded) ``module:Class`` is only looked up in a module already
    imported: reading a file never imports code the file names."""
    if not isinstance(name, str):
        raise UnknownNameError(f"an environment is named by a string, got {name!r}")
    if name in ENVIRONMENTS:
        return ENVIRONMENTS[name]
    declared = entry_points()
    if name in declared:
        return _import(declared[name], f"entry point {name!r} ({declared[name]})")
    if ":" in name:
        return _import(name, repr(name), imports)
    known = list(ENVIRONMENTS) + [n for n in declared if n not in ENVIRONMENTS]
    raise UnknownNameError(f"unknown environment {name!r}; choose one of: {', '.join(known)} "
                           "(or give package.module:Class)")


def env_reference(cls: type[Environment]) -> str:
    """What another process resolves back to ``cls`` with :func:`env_class`."""
    if ENVIRONMENTS.get(cls.name) is cls:
        if cls.name in _BUILTIN or cls.name in entry_points():
            return cls.name
    return _path(cls)


def make_env(name: str, **parameters) -> Environment:
    """The environment ``name`` with its parameters overridden by ``parameters``."""
    return env_class(name)(**parameters)


def _path(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _import(path: str, what: str, imports: bool = True) -> type[Environment]:
    module, _, qualname = path.partition(":")
    if not imports and module not in sys.modules:
        raise UnknownNameError(f"environment {what} is in a module not imported; import it (name it with --env, "
                               "register it, or install it with an entry point) before loading a checkpoint of it")
    try:
        obj = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError, ValueError) as e:
        raise UnknownNameError(f"cannot import environment {what}: {type(e).__name__}: {e}") from None
    if not (isinstance(obj, type) and issubclass(obj, Environment)):
        raise UnknownNameError(f"environment {what} is not an sgim Environment subclass")
    return obj


_BUILTIN = frozenset(ENVIRONMENTS)

__all__ = ["ENVIRONMENTS", "EnvParam", "Environment", "Observation", "UnknownNameError", "entry_points", "env_class",
           "env_reference", "make_env", "register_env", "teacher"]
