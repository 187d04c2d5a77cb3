"""A run folder: whether it is free for a new run, its lock, its config.toml and whether another run made it.

A run owns its folder: it holds an exclusive ``flock`` on ``OUT/.sgim.lock`` for
its whole life, so a second run, resume or sweep job on the folder refuses in
one line, and the lock of a process that died is released with it.  A folder
holding only that lock and sgim's half-written temporary files (a run killed
before its first file was complete) is free for a new run.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from contextlib import contextmanager
from pathlib import Path

from ..algorithms import resolve_config
from ..files import TEMPORARY, DamagedFileError, OutputError, read_toml

LOCK = ".sgim.lock"
"""The lock file of a run folder: held (``flock``) by the process running it, for the run's whole life."""


class RunFolderError(ValueError):
    """The output folder cannot be used (it exists and is not empty, belongs to another run, or is in use)."""


def occupied(out: Path) -> bool:
    """True when ``out`` exists and holds anything but sgim's own lock and half-written temporary files
    (``.NAME.*.tmp`` of a run killed before its first file was complete): a new run may not use it."""
    out = Path(out)
    if not out.is_dir():
        return out.exists() or out.is_symlink()
    return any(p.name != LOCK and not p.match(TEMPORARY) for p in out.iterdir())


def occupied_error(out: Path) -> RunFolderError:
    return RunFolderError(f"output folder {out} exists and is not empty; choose another --out or --resume it "
                          "(nothing was overwritten)")


@contextmanager
def folder_lock(out: Path):
    """Hold the run folder's lock file (:data:`LOCK`, ``fcntl.flock``) for the body; RunFolderError when
    another process holds it.  The lock dies with its process: a stale lock file of a killed run blocks nothing."""
    path = Path(out) / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:
        raise OutputError(f"cannot create the lock file {path}: {e.strerror or e}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 20, 0).decode(errors="replace").strip()
            raise RunFolderError(f"run folder {out} is in use by another sgim process"
                                 + (f" (pid {holder})" if holder.isdigit() else "")
                                 + "; wait for it or stop it (nothing was changed)") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)


def in_use(out: Path) -> bool:
    """True when a live process holds the lock of the run folder ``out``."""
    try:
        fd = os.open(Path(out) / LOCK, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def config_digest(saved: dict) -> str:
    """sha256 of a config.toml's [run] (but checkpoint_every, which a resume may change) and [parameters]:
    what a checkpoint records to say which run it belongs to."""
    run = {k: v for k, v in saved.get("run", {}).items() if k != "checkpoint_every"}
    text = json.dumps({"run": run, "parameters": saved.get("parameters", {})}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def read_config(out: Path) -> dict:
    """The run folder's config.toml, checked to hold a [run] table (DamagedFileError naming the file)."""
    path = Path(out) / "config.toml"
    saved = read_toml(path)
    run = saved.get("run")
    if not isinstance(run, dict) or not isinstance(saved.get("parameters", {}), dict):
        raise DamagedFileError(f"{path} has no [run] table")
    for key, kind in (("env", str), ("algorithm", str), ("seed", int), ("episodes", int), ("eval_every", int)):
        if not isinstance(run.get(key), kind) or isinstance(run.get(key), bool):
            raise DamagedFileError(f"{path}: run.{key} is missing or not a{'n integer' if kind is int else ' name'}")
    return saved


def check_same_run(out: Path, run_table: dict, config: dict) -> dict:
    """Raise RunFolderError when the run folder ``out`` was made with another env, algorithm, seed,
    episodes, eval_every or parameters than asked (its config.toml is the reference); returns that config."""
    try:
        saved = read_config(out)
    except DamagedFileError as e:
        raise RunFolderError(f"{e}; nothing was changed") from None
    old_run, old_params = saved["run"], saved.get("parameters", {})
    for key, value in run_table.items():
        if key != "checkpoint_every" and old_run.get(key) != value:
            raise RunFolderError(f"run folder {out} was made with {key} = {old_run.get(key)!r}, not {value!r}; "
                                 "give the same options to resume it (nothing was changed)")
    defaults = resolve_config(run_table.get("env_class", run_table["env"]), run_table["algorithm"])
    for key in dict.fromkeys([*old_params, *config]):
        was = old_params.get(key, defaults.get(key))   # a key added since the run was made: its default then
        if was != config.get(key):
            raise RunFolderError(f"run folder {out} was made with {key} = {was!r}, not "
                                 f"{config.get(key)!r}; give the same options to resume it (nothing was changed)")
    return saved


def clean_temporaries(out: Path) -> None:
    """Remove the half-written temporary files a killed run left (``.NAME.*.tmp``, see files.atomic_path)."""
    for folder in (out, out / "checkpoints"):
        if folder.is_dir():
            for p in folder.glob(TEMPORARY):
                if p.is_file():
                    p.unlink(missing_ok=True)
