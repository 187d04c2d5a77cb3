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
  and rebuilt with ``env_class(reference, imports=False)(**parameters)`` then
  ``set_state`` (a ``module:Class`` reference is only found in a module already imported); an interest
  map's partition of a task as a few flat arrays (:mod:`sgim.interest.state`: 10^4 small objects
  otherwise).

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
stored as one block; array nodes record their dtype, and large ones their
shape, checked against the member's).  Identity-bearing nodes (containers,
objects, arrays, generators, hooks) are numbered in depth-first pre-order,
identically when saving and loading, and ``{"$ref": n}`` points back at node
n.  Arrays that are views of one another are stored as independent copies.

Modules: :mod:`sgim.store.tree` (what may be saved: limits, errors, hooks,
names), :mod:`sgim.store.encode`, :mod:`sgim.store.decode`, and this one (the
file, and a run folder's checkpoints).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import zipfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..files import atomic_path
from .decode import decode
from .encode import encode
from .tree import (HOOKS, MAX_DEPTH, POOL_MAX, CheckpointError, CheckpointVersionError, CorruptCheckpointError,
                   Hook)

__all__ = ["FORMAT", "VERSION", "MAX_DEPTH", "POOL_MAX", "HOOKS", "Hook", "CheckpointError", "CorruptCheckpointError",
           "CheckpointVersionError", "encode", "decode", "save", "load", "read_manifest", "sgim_version",
           "holds_a_run", "Checkpoints"]

FORMAT = "sgim-checkpoint"
VERSION = 1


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
