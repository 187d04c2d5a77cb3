"""The object graph of a checkpoint as a JSON tree: what may be saved, its limits, its errors, its hooks.

See :mod:`sgim.store.checkpoint` for the tree's node kinds; :mod:`sgim.store.encode` writes the tree,
:mod:`sgim.store.decode` reads it back.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import math
import sys
import types
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

POOL_MAX = 256
MAX_DEPTH = 200
"""Deepest object graph a checkpoint holds: SAGG-RIAC's learner on Setup1 is 34 levels deep at 20,000 episodes,
42 at 100,000 (its region trees grow like a log); 200 keeps the recursive encoder within Python's limit."""
_BITGENS = {c.__name__: c for c in (np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937,
                                    np.random.Philox, np.random.SFC64)}
_RESERVED = object()
_PLAIN = {int, str, bool, type(None)}
_CONTAINERS = {np.ndarray, list, dict, tuple}


class CheckpointError(ValueError):
    """A state that cannot be checkpointed, or a checkpoint that cannot be restored."""


class CorruptCheckpointError(CheckpointError):
    """A checkpoint file that is truncated, unreadable or fails its checksum."""


class CheckpointVersionError(CheckpointError):
    """A checkpoint written in another format version: refused, never silently restarted."""


@dataclass(frozen=True)
class Hook:
    """Save an instance of ``kind`` as ``save(obj)`` (structural) and rebuild it with ``load(state)``."""

    name: str
    kind: type
    save: Callable[[Any], Any]
    load: Callable[[Any], Any]


def _env_save(env) -> dict:
    from ..envs import env_reference

    return {"name": env.name, "class": env_reference(type(env)), "parameters": env.parameters(),
            "state": env.get_state()}


def _env_load(state: dict):
    from ..envs import env_class

    try:
        env = env_class(state.get("class", state["name"]), imports=False)(**state["parameters"])
    except (ValueError, TypeError) as e:
        raise CheckpointError(f"cannot rebuild environment {state.get('name')!r}: {e}") from None
    env.set_state(state["state"])
    return env


def _partition_load(state: dict):
    from ..interest.state import partition_from_state

    try:
        return partition_from_state(state)
    except (ValueError, TypeError, KeyError, IndexError) as e:
        raise CorruptCheckpointError(f"cannot restore an interest map's partition: {e}") from None


def _hooks() -> list[Hook]:
    from ..envs.base import Environment
    from ..interest.interest_map import TaskPartition
    from ..interest.state import partition_state

    return [Hook("environment", Environment, _env_save, _env_load),
            Hook("interest_partition", TaskPartition, partition_state, _partition_load)]


HOOKS: list[Hook] = []


def _hook_for(x) -> Hook | None:
    if not HOOKS:
        HOOKS.extend(_hooks())
    return next((h for h in HOOKS if isinstance(x, h.kind)), None)


def _hook_named(name: str) -> Hook:
    _hook_for(None)
    for h in HOOKS:
        if h.name == name:
            return h
    raise CheckpointError(f"unknown checkpoint hook {name!r}")


# ------------------------------------------------------------------ names
def _qualname(x) -> str:
    return f"{x.__module__}:{x.__qualname__}"


def _in_sgim(module: str) -> bool:
    return module == "sgim" or module.startswith("sgim.")


def _lookup(name: str, what: str):
    """The class or function ``module:qualname`` defined in an sgim module, or CheckpointError."""
    module, _, qual = str(name).partition(":")
    parts = module.split(".") + qual.split(".")
    if not _in_sgim(module) or not all(p.isidentifier() and not p.startswith("__") for p in parts):
        raise CheckpointError(f"refusing to restore {what} {name!r}: only names defined in the sgim package are allowed")
    if module not in sys.modules:
        if importlib.util.find_spec(module) is None:
            raise CheckpointError(f"cannot restore {what} {name!r}: no module {module}")
        importlib.import_module(module)
    obj: Any = sys.modules[module]
    for p in qual.split("."):
        obj = vars(obj).get(p)
        if obj is None:
            raise CheckpointError(f"cannot restore {what} {name!r}: {module} has no {qual}")
    ok = isinstance(obj, type) if what == "class" else isinstance(obj, types.FunctionType)
    if not ok or obj.__module__ != module or obj.__qualname__ != qual:
        raise CheckpointError(f"refusing to restore {what} {name!r}: not a {what} defined in {module}")
    return obj


@functools.cache
def _slots(cls: type) -> list[str]:
    names: list[str] = []
    for c in cls.__mro__:
        s = c.__dict__.get("__slots__", ())
        for n in (s,) if isinstance(s, str) else s:
            if n in ("__dict__", "__weakref__"):
                continue
            if n.startswith("__") and not n.endswith("__"):
                n = f"_{c.__name__.lstrip('_')}{n}"
            if n not in names:
                names.append(n)
    return names


@functools.cache
def _transient(cls: type) -> tuple[str, ...]:
    return tuple(getattr(cls, "_checkpoint_transient", ()))


def _float(x: float):
    return x if math.isfinite(x) else {"$float": repr(x)}
