"""Decoding: the inverse of :mod:`sgim.store.encode`, one function per node kind, each checking its node."""

from __future__ import annotations

import base64
import enum
import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..learner import StateLayoutError
from .tree import (_BITGENS, _RESERVED, MAX_DEPTH, CheckpointError, CorruptCheckpointError, _hook_named, _lookup,
                   _transient)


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
            try:
                object.__setattr__(obj, name, self.dec(val))
            except AttributeError:
                raise CheckpointError(f"cannot restore {v}: it has no attribute {name!r} in this sgim (a checkpoint "
                                      "of an older layout); start the run again") from None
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
    except StateLayoutError as e:   # a learner of another state layout: refused, in its own words
        raise CheckpointError(str(e)) from None
    except RESTORE_ERRORS as e:
        raise CorruptCheckpointError(f"the restored objects do not fit together ({type(e).__name__}: "
                                     f"{str(e)[:80]})") from None
    return root
