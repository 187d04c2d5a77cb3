"""Checkpoints: the whole state of a run in one ``.npz`` file, restored without executing code.

One generic structural serializer walks the object graph, so a new attribute
of the learner (or of anything it holds) is saved and restored with no new
code.  It handles ``None``, bools, ints, floats (NaN and infinities too),
strings, bytes, paths, numpy scalars and dtypes, lists, tuples, dicts (any
hashable keys, insertion order kept), sets, numpy arrays, numpy Generators,
BitGenerators and SeedSequences, enums, and instances of classes defined in
the ``sgim`` package (their ``__dict__`` and ``__slots__``).  An object
reachable twice (``learner.interest.rng is learner.rng_select``, regions in
both a tree and a list of leaves) is restored as one object.

Loading never unpickles and never calls an arbitrary callable: classes are
looked up by qualified name among classes *defined in sgim modules* (a
whitelist by construction), created with ``cls.__new__(cls)`` and filled with
``object.__setattr__``; bit generators come from a fixed list of numpy's.

Hooks, for what is not structural:

* a class may name attributes to skip, ``_checkpoint_transient = ("tree",)``,
  and rebuild them in ``_checkpoint_restore(self)``, called once the whole
  graph is restored (children before parents); e.g. ``NNIndex`` drops its
  ``cKDTree`` and rebuilds it over the same points;
* :data:`HOOKS` replaces a whole object by a small state: an environment is
  saved as its name, its class reference (``sgim.envs.env_reference``: the
  registry name, or ``module:Class``), ``parameters()`` and ``get_state()``,
  and rebuilt with ``env_class(reference)(**parameters)`` then ``set_state``.

File format (:data:`VERSION` 1): an ordinary ``.npz`` (read with
``allow_pickle=False``) whose members are

    __manifest__   JSON bytes: format, version, sgim (the version that wrote it), sha256, meta (episode, ...)
    __tree__       JSON bytes: the object graph (node kinds below)
    __pool__/<i>   every small array (<= POOL_MAX elements) of one dtype, concatenated
    <path>         every larger array, named by its path in the graph, e.g. learner/memory/actions

``sha256`` covers the tree and every array member (name, dtype, shape,
bytes).  A truncated, altered or malformed file (not a regular file, a
plain ``.npy``, a node of the wrong shape, a graph deeper than
:data:`MAX_DEPTH`, objects that do not fit their classes) fails with
:class:`CorruptCheckpointError`; another format version, or a file another
sgim version wrote that this one cannot restore, with
:class:`CheckpointVersionError`.  Decoding is a table of one function per
node kind (``_Decoder.KINDS``), mirroring the encoder, each checking its
node's shape.

Tree nodes: JSON scalars are themselves (a non-finite float is
``{"$float": "nan"}``); a JSON list is a list; every other node is an object
with one ``$kind`` key: ``$tuple $set $frozenset $dict $items $np $dtype
$bytes $path $array $pool $arrays $rng $bitgen $seedseq $enum $class $func $obj
$hook $ref`` (``$arrays``: a list of small arrays of one shape and dtype,
stored as one block; array nodes record their dtype, checked against the member's).  Identity-bearing nodes (containers, objects, arrays, generators,
hooks) are numbered in depth-first pre-order, identically when saving and
loading, and ``{"$ref": n}`` points back at node n.  Arrays that are views of
one another are stored as independent copies.
"""

from __future__ import annotations

import base64
import enum
import functools
import hashlib
import importlib
import importlib.util
import json
import math
import os
import re
import stat
import sys
import types
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any, Callable

import numpy as np

from ..files import atomic_path

FORMAT = "sgim-checkpoint"
VERSION = 1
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
        env = env_class(state.get("class", state["name"]))(**state["parameters"])
    except (ValueError, TypeError) as e:
        raise CheckpointError(f"cannot rebuild environment {state.get('name')!r}: {e}") from None
    env.set_state(state["state"])
    return env


def _hooks() -> list[Hook]:
    from ..envs.base import Environment

    return [Hook("environment", Environment, _env_save, _env_load)]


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


# ---------------------------------------------------------------- encoding
class _Encoder:
    def __init__(self) -> None:
        self.memo: dict[int, int] = {}
        self.keep: list[Any] = []          # keeps every numbered object alive so ids are never reused
        self.arrays: dict[str, np.ndarray] = {}
        self.pools: dict[str, list[np.ndarray]] = {}
        self.pool_size: dict[str, int] = {}
        self.pool_index: dict[str, int] = {}

    def pooled(self, dt: str, flat: np.ndarray) -> tuple[int, int]:
        """Append ``flat`` to the pool of dtype ``dt``: (pool number, offset)."""
        if dt not in self.pools:
            self.pools[dt], self.pool_size[dt], self.pool_index[dt] = [], 0, len(self.pools)
        offset = self.pool_size[dt]
        self.pools[dt].append(flat)
        self.pool_size[dt] += flat.size
        return self.pool_index[dt], offset

    def number(self, x) -> None:
        self.memo[id(x)] = len(self.keep)
        self.keep.append(x)

    def sequence(self, x: list, path: str):
        """A list; fast paths for lists of plain scalars and of small arrays of one shape and dtype."""
        if x:
            kinds = {type(v) for v in x}
            if kinds <= _PLAIN:
                return list(x)
            if kinds == {float}:
                return [v if math.isfinite(v) else _float(v) for v in x]
            if kinds == {np.ndarray} and len(x) > 1:
                a0 = x[0]
                ids = [id(v) for v in x]
                if (a0.size <= POOL_MAX and a0.dtype.fields is None and not a0.dtype.hasobject
                        and len({v.shape for v in x}) == 1 and len({v.dtype for v in x}) == 1
                        and len(set(ids)) == len(x) and self.memo.keys().isdisjoint(ids)
                        and all(v.flags.writeable and v.flags.c_contiguous for v in x)):
                    base = len(self.keep)
                    self.memo.update(zip(ids, range(base, base + len(x))))
                    self.keep.extend(x)
                    pool, offset = self.pooled(a0.dtype.str, np.stack(x).reshape(-1))
                    return {"$arrays": [pool, offset, list(a0.shape), len(x), a0.dtype.str]}
        return [self.enc(v, f"{path}/{i}") for i, v in enumerate(x)]

    def key(self, path: str) -> str:
        key = re.sub(r"[^A-Za-z0-9_.\-/]", "_", path).strip("/") or "root"
        k, i = key, 1
        while k in self.arrays or k.startswith("__"):
            k, i = f"{key}~{i}", i + 1
        return k

    def array(self, a: np.ndarray, path: str) -> dict:
        if a.dtype.hasobject:
            raise CheckpointError(f"cannot checkpoint {path}: an array of Python objects (would need pickle)")
        node: dict = {}
        fortran = a.ndim > 1 and a.flags.f_contiguous and not a.flags.c_contiguous
        data = np.ascontiguousarray(a)
        if a.size <= POOL_MAX and a.dtype.fields is None:
            node["$pool"] = [*self.pooled(a.dtype.str, data.reshape(-1)), list(a.shape), a.dtype.str]
        else:
            key = self.key(path)
            self.arrays[key] = data
            node["$array"] = key
            node["dt"] = data.dtype.str if data.dtype.fields is None else data.dtype.descr
            node["shape"] = list(data.shape)
        if not a.flags.writeable:
            node["ro"] = True
        if fortran:
            node["F"] = True
        return node

    def enc(self, x, path: str):
        t = type(x)
        if x is None or t is bool or t is int or t is str:
            return x
        if t is float:
            return _float(x)
        if t in _CONTAINERS:
            return self.identified(x, t, path)
        if isinstance(x, enum.Enum):
            if not _in_sgim(t.__module__):
                raise CheckpointError(f"cannot checkpoint {path}: enum {_qualname(t)} is not an sgim class")
            return {"$enum": _qualname(t), "name": x.name}
        if isinstance(x, np.generic):
            if x.dtype.kind not in "biuf" or x.dtype.itemsize > 8:
                raise CheckpointError(f"cannot checkpoint {path}: numpy scalar of dtype {x.dtype}")
            v = x.item()
            return {"$np": x.dtype.str, "v": _float(v) if isinstance(v, float) else v}
        if t is bytes:
            return {"$bytes": base64.b64encode(x).decode()}
        if isinstance(x, PurePath):
            return {"$path": str(x)}
        if isinstance(x, np.dtype):
            if x.hasobject:
                raise CheckpointError(f"cannot checkpoint {path}: object dtype")
            return {"$dtype": x.str if x.fields is None else x.descr}
        if isinstance(x, type):
            if not _in_sgim(x.__module__):
                raise CheckpointError(f"cannot checkpoint {path}: class {_qualname(x)} is not an sgim class")
            return {"$class": _qualname(x)}
        if isinstance(x, types.FunctionType):
            if not _in_sgim(x.__module__) or "<" in x.__qualname__:
                raise CheckpointError(f"cannot checkpoint {path}: {x.__qualname__} is not a module-level sgim function "
                                      "(a lambda or closure); give its class a hook")
            return {"$func": _qualname(x)}
        return self.identified(x, t, path)

    def identified(self, x, t: type, path: str):
        """An identity-bearing node: a reference when seen before, else numbered and encoded."""
        k = id(x)
        if k in self.memo:
            return {"$ref": self.memo[k]}
        if path.count("/") > MAX_DEPTH:
            raise CheckpointError(f"cannot checkpoint {path[:80]}...: nested deeper than {MAX_DEPTH} levels")
        self.number(x)
        if t is np.ndarray:
            return self.array(x, path)
        if t is list:
            return self.sequence(x, path)
        if t is tuple:
            return {"$tuple": [self.enc(v, f"{path}/{i}") for i, v in enumerate(x)]}
        if t is dict:
            if all(type(key) is str for key in x):
                return {"$dict": {key: self.enc(v, f"{path}/{key}") for key, v in x.items()}}
            return {"$items": [[self.enc(key, f"{path}/{i}k"), self.enc(v, f"{path}/{i}")] for i, (key, v) in enumerate(x.items())]}
        if t is set or t is frozenset:
            items = [self.enc(v, f"{path}/{i}") for i, v in enumerate(_ordered(x))]
            return {"$set" if t is set else "$frozenset": items}
        if t is np.random.Generator:
            return {"$rng": self.enc(x.bit_generator, f"{path}/bit_generator")}
        if isinstance(x, np.random.BitGenerator):
            name = t.__name__
            if _BITGENS.get(name) is not t:
                raise CheckpointError(f"cannot checkpoint {path}: bit generator {name}")
            return {"$bitgen": name, "state": self.enc(x.state, f"{path}/state")}
        if t is np.random.SeedSequence:
            fields = {"entropy": x.entropy, "spawn_key": list(x.spawn_key), "pool_size": x.pool_size,
                      "n_children_spawned": x.n_children_spawned}
            return {"$seedseq": self.enc(fields, path)}
        hook = _hook_for(x)
        if hook is not None:
            return {"$hook": hook.name, "state": self.enc(hook.save(x), f"{path}")}
        if _in_sgim(t.__module__) and "<" not in t.__qualname__:
            skip = _transient(t)
            attrs = {}
            for name in _slots(t):
                if name not in skip and hasattr(x, name):
                    attrs[name] = getattr(x, name)
            attrs.update((n, v) for n, v in getattr(x, "__dict__", {}).items() if n not in skip)
            return {"$obj": _qualname(t), "attrs": {n: self.enc(v, f"{path}/{n}") for n, v in attrs.items()}}
        raise CheckpointError(f"cannot checkpoint {path}: a {t.__module__}.{t.__qualname__} is not structural "
                              "(give it a hook in sgim.store.checkpoint or _checkpoint_transient)")

    def members(self) -> dict[str, np.ndarray]:
        out = {f"__pool__/{self.pool_index[dt]}": np.concatenate(parts) for dt, parts in self.pools.items()}
        out.update(self.arrays)
        return out


def _ordered(items) -> list:
    try:
        return sorted(items)
    except TypeError:
        return list(items)


# ---------------------------------------------------------------- decoding
def _bad(what: str, node) -> CorruptCheckpointError:
    keys = f" with keys {', '.join(sorted(map(str, node))[:4])}" if isinstance(node, dict) else ""
    return CorruptCheckpointError(f"malformed {what} node ({type(node).__name__}{keys})"[:120])


def _is_int(v) -> bool:
    return type(v) is int


def _shape(v) -> bool:
    return type(v) is list and all(_is_int(n) and n >= 0 for n in v)


class _Decoder:
    """The inverse of :class:`_Encoder`: one method per node kind (:data:`_Decoder.KINDS`), each checking the
    node's shape; a node of the wrong shape, a bad reference or array, or a graph nested deeper than
    :data:`MAX_DEPTH` raises CorruptCheckpointError."""

    def __init__(self, arrays) -> None:
        self.arrays = arrays
        self.objs: list[Any] = []
        self.restore: list[Any] = []
        self.pools: dict[int, np.ndarray] = {}
        self.depth = 0

    def new(self, value=_RESERVED) -> int:
        self.objs.append(value)
        return len(self.objs) - 1

    def member(self, key, dt=None, shape=None) -> np.ndarray:
        """The array member ``key``, checked to have the dtype ``dt`` and ``shape`` the tree records (when it
        records them)."""
        if type(key) is not str or key not in self.arrays:
            raise CorruptCheckpointError(f"missing array {str(key)[:60]!r}")
        a = self.arrays[key]
        if shape is not None and list(a.shape) != shape:
            raise CorruptCheckpointError(f"array {key!r} has shape {a.shape}, not the recorded {str(shape)[:40]}")
        if dt is not None:
            recorded = a.dtype.str if a.dtype.fields is None else a.dtype.descr
            if json.loads(json.dumps(recorded)) != dt:
                raise CorruptCheckpointError(f"array {key!r} has dtype {a.dtype}, not the recorded {str(dt)[:40]}")
        return a

    def block(self, i, offset, shape, count: int = 1, dt=None) -> np.ndarray:
        """``count`` arrays of ``shape`` from pool ``i`` at ``offset``, as one (count, *shape) block."""
        if not (_is_int(i) and _is_int(offset) and offset >= 0 and _shape(shape) and _is_int(count) and count >= 0):
            raise CorruptCheckpointError(f"malformed pool reference {[i, offset, shape, count]}"[:90])
        if i not in self.pools:
            self.pools[i] = self.member(f"__pool__/{i}", dt)
        pool = self.pools[i]
        if dt is not None and pool.dtype.str != dt:
            raise CorruptCheckpointError(f"pool {i} has dtype {pool.dtype}, not the recorded {str(dt)[:20]}")
        size = int(np.prod(shape, dtype=np.int64)) * count
        if pool.ndim != 1 or offset + size > pool.size:
            raise CorruptCheckpointError(f"pool {i} holds {pool.size} values, not {offset + size}")
        return pool[offset: offset + size].reshape([count, *shape])

    def dec(self, node):
        if node is None or type(node) in (bool, int, str, float):
            return node
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise CorruptCheckpointError(f"the object graph is nested deeper than {MAX_DEPTH} levels")
        try:
            if type(node) is list:
                return self.list_(node)
            if type(node) is not dict:
                raise _bad("unknown", node)
            kinds = [k for k in node if k.startswith("$")]
            if len(kinds) != 1 or kinds[0] not in self.KINDS:
                raise _bad("unknown", node)
            return self.KINDS[kinds[0]](self, node[kinds[0]], node)
        finally:
            self.depth -= 1

    # leaves
    def float_(self, v, node):
        if v not in ("nan", "inf", "-inf"):
            raise _bad("$float", node)
        return float(v)

    def np_(self, v, node):
        try:
            dt = np.dtype(v) if type(v) is str else None
        except TypeError:
            dt = None
        x = self.dec(node.get("v"))
        kinds = {"b": (bool,), "i": (int,), "u": (int,), "f": (int, float)}
        if dt is None or dt.kind not in kinds or dt.itemsize > 8 or type(x) not in kinds[dt.kind]:
            raise _bad("$np", node)
        try:
            return dt.type(x)
        except (OverflowError, ValueError):
            raise _bad("$np", node) from None

    def bytes_(self, v, node):
        try:
            return base64.b64decode(v, validate=True)
        except (TypeError, ValueError):
            raise _bad("$bytes", node) from None

    def path_(self, v, node):
        if type(v) is not str:
            raise _bad("$path", node)
        return Path(v)

    def dtype_(self, v, node):
        try:
            dt = np.dtype(v if type(v) is str else [tuple(f) for f in v])
        except (TypeError, ValueError):
            raise _bad("$dtype", node) from None
        if dt.hasobject:
            raise CheckpointError("refusing to restore an object dtype")
        return dt

    def class_(self, v, node):
        return _lookup(v, "class")

    def func_(self, v, node):
        return _lookup(v, "function")

    def enum_(self, v, node):
        cls = _lookup(v, "class")
        if not issubclass(cls, enum.Enum):
            raise CheckpointError(f"refusing to restore {v!r}: not an enum")
        if type(node.get("name")) is not str or node["name"] not in cls.__members__:
            raise _bad("$enum", node)
        return cls[node["name"]]

    def ref_(self, v, node):
        obj = self.objs[v] if _is_int(v) and 0 <= v < len(self.objs) else None
        if obj is None or obj is _RESERVED:
            raise CorruptCheckpointError(f"bad reference {str(v)[:20]}")
        return obj

    # mutable containers and objects: numbered before their children (they may refer back to them)
    def list_(self, node: list):
        out: list = []
        self.new(out)
        for v in node:
            out.append(self.dec(v))
        return out

    def arrays_(self, v, node):
        if type(v) is not list or len(v) not in (4, 5):
            raise _bad("$arrays", node)
        out: list = []
        self.new(out)
        for row in self.block(*v):
            a = row.copy()
            self.new(a)
            out.append(a)
        return out

    def dict_(self, v, node):
        if type(v) is not dict:
            raise _bad("$dict", node)
        d: dict = {}
        self.new(d)
        for key, val in v.items():
            d[key] = self.dec(val)
        return d

    def items_(self, v, node):
        if type(v) is not list or not all(type(kv) is list and len(kv) == 2 for kv in v):
            raise _bad("$items", node)
        d: dict = {}
        self.new(d)
        for key, val in v:
            k = self.dec(key)
            try:
                d[k] = self.dec(val)
            except TypeError:
                raise _bad("$items", node) from None   # an unhashable key
        return d

    def set_(self, v, node):
        if type(v) is not list:
            raise _bad("$set", node)
        s: set = set()
        self.new(s)
        for x in v:
            try:
                s.add(self.dec(x))
            except TypeError:
                raise _bad("$set", node) from None
        return s

    def obj_(self, v, node):
        cls = _lookup(v, "class")
        attrs = node.get("attrs")
        if type(attrs) is not dict:
            raise _bad("$obj", node)
        obj = cls.__new__(cls)
        self.new(obj)
        for name in _transient(cls):
            object.__setattr__(obj, name, None)
        for name, val in attrs.items():
            if not name.isidentifier():
                raise _bad("$obj", node)
            object.__setattr__(obj, name, self.dec(val))
        if callable(getattr(cls, "_checkpoint_restore", None)):
            self.restore.append(obj)
        return obj

    # immutable or built-at-once nodes: numbered first, filled after their children
    def built(self, make):
        i = self.new()
        self.objs[i] = obj = make()
        return obj

    def array_(self, v, node):
        def make():
            if "$pool" in node:
                if type(v) is not list or len(v) not in (3, 4):
                    raise _bad("$pool", node)
                a = self.block(v[0], v[1], v[2], 1, *v[3:])[0].copy()
            else:
                a = self.member(v, node.get("dt"), node.get("shape"))
            if node.get("F"):
                a = np.asfortranarray(a)
            if node.get("ro"):
                a.flags.writeable = False
            return a
        return self.built(make)

    def tuple_(self, v, node):
        if type(v) is not list:
            raise _bad("$tuple", node)
        return self.built(lambda: tuple([self.dec(x) for x in v]))

    def frozenset_(self, v, node):
        if type(v) is not list:
            raise _bad("$frozenset", node)
        try:
            return self.built(lambda: frozenset([self.dec(x) for x in v]))
        except TypeError:
            raise _bad("$frozenset", node) from None

    def rng_(self, v, node):
        def make():
            bg = self.dec(v)
            if not isinstance(bg, np.random.BitGenerator):
                raise CorruptCheckpointError("a generator without a bit generator")
            return np.random.Generator(bg)
        return self.built(make)

    def bitgen_(self, v, node):
        def make():
            if v not in _BITGENS:
                raise CheckpointError(f"refusing to restore bit generator {str(v)[:40]!r}")
            bg = _BITGENS[v]()
            try:
                bg.state = self.dec(node.get("state"))
            except (TypeError, ValueError, KeyError):
                raise _bad("$bitgen", node) from None
            return bg
        return self.built(make)

    def seedseq_(self, v, node):
        def make():
            f = self.dec(v)
            try:
                return np.random.SeedSequence(f["entropy"], spawn_key=tuple(f["spawn_key"]), pool_size=f["pool_size"],
                                              n_children_spawned=f["n_children_spawned"])
            except (TypeError, ValueError, KeyError):
                raise _bad("$seedseq", node) from None
        return self.built(make)

    def hook_(self, v, node):
        return self.built(lambda: _hook_named(v).load(self.dec(node.get("state"))))

    KINDS: dict[str, Callable] = {
        "$float": float_, "$np": np_, "$bytes": bytes_, "$path": path_, "$dtype": dtype_, "$class": class_,
        "$func": func_, "$enum": enum_, "$ref": ref_, "$arrays": arrays_, "$dict": dict_, "$items": items_,
        "$set": set_, "$obj": obj_, "$array": array_, "$pool": array_, "$tuple": tuple_,
        "$frozenset": frozenset_, "$rng": rng_, "$bitgen": bitgen_, "$seedseq": seedseq_, "$hook": hook_,
    }


def encode(root) -> tuple[Any, dict[str, np.ndarray]]:
    """The JSON-able tree of ``root`` and its arrays by member name (see the module docstring)."""
    e = _Encoder()
    tree = e.enc(root, "")
    return tree, e.members()


RESTORE_ERRORS = (AttributeError, KeyError, TypeError, ValueError, IndexError)
"""What a class's ``_checkpoint_restore`` or a hook raises on a restored object that lacks what it needs."""


def decode(tree, arrays) -> Any:
    """Inverse of :func:`encode`: rebuild the object graph, then run the classes' ``_checkpoint_restore``.

    A tree that does not have the shape :func:`encode` writes raises CorruptCheckpointError."""
    d = _Decoder(arrays)
    try:
        root = d.dec(tree)
        for obj in d.restore:
            obj._checkpoint_restore()
    except CheckpointError:
        raise
    except RESTORE_ERRORS as e:
        raise CorruptCheckpointError(f"the restored objects do not fit together ({type(e).__name__}: "
                                     f"{str(e)[:80]})") from None
    return root


# --------------------------------------------------------------------- files
def _digest(tree_bytes: bytes, members: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256(tree_bytes)
    for name in sorted(members):
        a = np.ascontiguousarray(members[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _json_bytes(x) -> np.ndarray:
    return np.frombuffer(json.dumps(x, separators=(",", ":"), allow_nan=False).encode(), dtype=np.uint8)


def sgim_version() -> str:
    """The installed sgim's version ("unknown" when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sgim")
    except PackageNotFoundError:
        return "unknown"


def save(path: str | Path, root, meta: dict | None = None) -> int:
    """Write ``root`` to the checkpoint file ``path`` atomically; returns its size in bytes."""
    path = Path(path)
    tree, members = encode(root)
    tree_bytes = json.dumps(tree, separators=(",", ":"), allow_nan=False).encode()
    manifest = {"format": FORMAT, "version": VERSION, "sgim": sgim_version(), "sha256": _digest(tree_bytes, members),
                "meta": meta or {}}
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, __manifest__=_json_bytes(manifest), __tree__=np.frombuffer(tree_bytes, dtype=np.uint8), **members)
    return path.stat().st_size


_READ_ERRORS = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, RecursionError)


def _members(path: Path, names: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` file ``path`` (only ``names`` when given); CorruptCheckpointError when it is
    not a regular file or not an ``.npz`` readable without pickle."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise CorruptCheckpointError(f"{path}: not a regular file")
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise CorruptCheckpointError(f"{path}: a single .npy array, not a checkpoint")
        with z:
            missing = [n for n in names or () if n not in z.files]
            if missing:
                raise CorruptCheckpointError(f"{path}: not an sgim checkpoint (no {missing[0]})")
            return {k: z[k] for k in (names or z.files)}
    except CorruptCheckpointError:
        raise
    except _READ_ERRORS as e:
        raise CorruptCheckpointError(f"{path}: unreadable ({type(e).__name__}: {str(e)[:80]})") from None


def _json(data: np.ndarray, what: str, path: Path):
    try:
        return json.loads(data.tobytes())
    except (ValueError, RecursionError) as e:       # JSONDecodeError, bad UTF-8, nested too deep
        raise CorruptCheckpointError(f"{path}: bad {what} ({type(e).__name__}: {str(e)[:60]})") from None


def read_manifest(path: str | Path) -> dict:
    """The manifest of a checkpoint (format, version, sgim, sha256, meta) after checking format and version."""
    path = Path(path)
    manifest = _json(_members(path, ("__manifest__",))["__manifest__"], "manifest", path)
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise CorruptCheckpointError(f"{path}: not an sgim checkpoint")
    if manifest.get("version") != VERSION:
        raise CheckpointVersionError(f"{path} has checkpoint format version {manifest.get('version')!r}; this sgim "
                                     f"reads version {VERSION} only: refusing to resume (nothing was changed)")
    if not isinstance(manifest.get("meta", {}), dict):
        raise CorruptCheckpointError(f"{path}: malformed manifest")
    return manifest


def load(path: str | Path) -> tuple[Any, dict]:
    """Read and verify a checkpoint: returns ``(root, meta)``.

    Raises :class:`CorruptCheckpointError` (truncated, altered, unreadable, malformed) or
    :class:`CheckpointVersionError` (another format version, or written by another sgim version whose
    checkpoint this one cannot restore)."""
    path = Path(path)
    manifest = read_manifest(path)
    members = _members(path)
    tree_bytes = members.pop("__tree__").tobytes()
    members.pop("__manifest__")
    if _digest(tree_bytes, members) != manifest.get("sha256"):
        raise CorruptCheckpointError(f"{path}: checksum mismatch")
    try:
        return decode(_json(np.frombuffer(tree_bytes, np.uint8), "tree", path), members), manifest.get("meta", {})
    except CheckpointError as e:
        reason = str(e).removeprefix(f"{path}: ")
        written = manifest.get("sgim") or manifest.get("meta", {}).get("sgim")
        if written and written != sgim_version():
            raise CheckpointVersionError(f"{path} was written by sgim {written} and this sgim {sgim_version()} "
                                         f"cannot restore it ({reason}); resume it with sgim {written} "
                                         "(nothing was changed)") from None
        raise CorruptCheckpointError(f"{path}: {reason}") from None


# ------------------------------------------------------------ a run's folder
def holds_a_run(root, meta: dict, path: Path) -> None:
    """A ``check`` for :meth:`Checkpoints.latest`: CorruptCheckpointError unless ``root`` is what a run saves,
    ``{"learner": Learner, "eval_env": Environment, "run": ...}`` with the learner at an episode >= 1."""
    from ..envs.base import Environment
    from ..learner import Learner

    learner = root.get("learner") if isinstance(root, dict) else None
    if not (isinstance(learner, Learner) and isinstance(root.get("eval_env"), Environment) and "run" in root
            and type(vars(learner).get("episode")) is int and learner.episode >= 1):
        raise CorruptCheckpointError(f"{path}: does not hold a learner of a run")


class Checkpoints:
    """The checkpoints of one run folder, ``ckpt-<episode>.npz``; the newest ``keep`` are kept."""

    PATTERN = re.compile(r"^ckpt-(\d+)\.npz$")

    def __init__(self, folder: str | Path, keep: int = 2) -> None:
        self.folder = Path(folder)
        self.keep = max(1, int(keep))

    def check(self) -> None:
        """CheckpointError when the folder is not a folder, or a checkpoint's name is taken by a folder
        (the next write would fail)."""
        if (self.folder.exists() or self.folder.is_symlink()) and not self.folder.is_dir():
            raise CheckpointError(f"{self.folder} is not a folder; move it away (nothing was changed)")
        for path in self.files():
            if path.is_dir():
                raise CheckpointError(f"checkpoint {path} is a folder; move it away (nothing was changed)")

    def files(self) -> list[Path]:
        """Checkpoint files, newest (highest episode) first."""
        if not self.folder.is_dir():
            return []
        found = [(int(m.group(1)), p) for p in self.folder.iterdir() if (m := self.PATTERN.match(p.name))]
        return [p for _, p in sorted(found, reverse=True)]

    def write(self, episode: int, root, meta: dict | None = None) -> tuple[Path, int]:
        """Save ``root`` as the checkpoint of ``episode``, then drop all but the newest ``keep``."""
        path = self.folder / f"ckpt-{int(episode):09d}.npz"
        size = save(path, root, {"episode": int(episode), **(meta or {})})
        for old in self.files()[self.keep:]:
            if not old.is_dir():
                old.unlink(missing_ok=True)
        return path, size

    def latest(self, notify: Callable[[str], None] = print,
               check: Callable[[Any, dict, Path], None] | None = None) -> tuple[Any, dict, Path] | None:
        """The newest good checkpoint ``(root, meta, path)``, or None when there is none.

        A corrupted one (or one whose root ``check(root, meta, path)`` finds malformed by raising
        CorruptCheckpointError) is reported by ``notify`` in one line and skipped; a checkpoint of another
        format version raises CheckpointVersionError, and whatever else ``check`` raises propagates."""
        self.check()
        for path in self.files():
            try:
                root, meta = load(path)
                if check is not None:
                    check(root, meta, path)
            except CheckpointVersionError:
                raise
            except CorruptCheckpointError as e:
                reason = str(e).removeprefix(f"{path}: ").splitlines()[0]
                notify(f"checkpoint {path} is corrupted ({reason}); falling back to the previous one")
                continue
            return root, meta, path
        return None
