"""Encoding: the object graph of a run as a JSON tree and its arrays (see :mod:`sgim.store.checkpoint`)."""

from __future__ import annotations

import base64
import enum
import math
import re
import types
from pathlib import PurePath
from typing import Any

import numpy as np

from .tree import (_BITGENS, _CONTAINERS, _PLAIN, MAX_DEPTH, POOL_MAX, CheckpointError, _float, _hook_for, _in_sgim,
                   _qualname, _slots, _transient)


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


def encode(root) -> tuple[Any, dict[str, np.ndarray]]:
    """The JSON-able tree of ``root`` and its arrays by member name (see the module docstring)."""
    e = _Encoder()
    tree = e.enc(root, "")
    return tree, e.members()
