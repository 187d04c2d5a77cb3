"""Files: atomic writing, output locations checked before any work, and the run folder's files read strictly.

Every output goes to a temporary file in the same folder, is flushed and
fsync'ed, then renamed over the target (``os.replace`` is atomic on POSIX),
so a file is either absent or complete, never half-written.  A write that
fails (a full disk, a read-only folder) raises :class:`OutputError` naming
the file; an input that is not what it should be (not UTF-8, not TOML, not
a JSON object, not a regular file) raises :class:`DamagedFileError` naming
the file.  JSON is written strictly: a non-finite number becomes ``null``.
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any

TEMPORARY = ".*.tmp"
"""The glob of :func:`atomic_path`'s temporary files (``.NAME.<random>.tmp``)."""


class OutputError(OSError):
    """An output location that cannot be written (the message names the file or folder and why)."""


class DamagedFileError(ValueError):
    """A file that cannot be read as what it should be (the message names the file and why)."""


def _why(e: OSError) -> str:
    return e.strerror or str(e) or type(e).__name__


def check_folder(path: str | Path) -> Path:
    """Check, creating nothing, that ``path`` is or can be made a writable folder; OutputError says why not
    (a file on the way, a dangling symlink or a loop, a name too long, a folder that cannot be written)."""
    path = Path(path)
    try:
        return _check_folder(path)
    except OSError as e:
        if isinstance(e, OutputError):
            raise
        raise OutputError(f"output folder {path}: {_why(e)}") from None


def _check_folder(path: Path) -> Path:
    limit = _name_max(Path(path.anchor or "."))
    for part in path.parts:
        if len(os.fsencode(part)) > limit:
            raise OutputError(f"output folder {path}: the name {part[:40]!r}... is longer than the file system "
                              f"allows ({limit} bytes)")
    if path.is_symlink() and not path.exists():
        try:
            os.stat(path)
            why = "a symlink that cannot be followed"
        except OSError as e:
            why = "a symlink loop" if e.errno == errno.ELOOP else f"a symlink to a missing target ({os.readlink(path)})"
        raise OutputError(f"output folder {path} is {why}")
    existing = next((p for p in (path, *path.parents) if p.exists() or p.is_symlink()), Path("."))
    if not existing.is_dir():
        raise OutputError(f"output folder {path}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {path}: {existing} is not writable")
    return path


def make_folder(path: str | Path) -> Path:
    """Create the folder ``path`` (and its parents) if absent, after :func:`check_folder`."""
    path = check_folder(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create the output folder {path}: {_why(e)}") from None
    return path


def check_file_target(path: str | Path) -> Path:
    """Check, creating nothing, that the file ``path`` can be written; OutputError says why not."""
    path = Path(path)
    check_folder(path.parent)
    if len(os.fsencode(path.name)) > _name_max(path.parent):
        raise OutputError(f"output file {path}: the name is longer than the file system allows")
    if path.is_dir():
        raise OutputError(f"output file {path} is a folder")
    return path


def _name_max(folder: Path) -> int:
    for p in (folder, *folder.parents):
        try:
            return os.pathconf(p, "PC_NAME_MAX")
        except (OSError, ValueError):
            continue
    return 255


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; on success fsync it and rename it to ``path``.

    An OSError while writing (no space, too large, no permission) becomes OutputError naming ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise OutputError(f"cannot write {path}: {_why(e)}") from None
    os.close(fd)
    try:
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are meant to be read by others too
        yield Path(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(f"cannot write {path}: {_why(e)}") from e
        raise


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)
    return Path(path)


def finite(data: Any) -> Any:
    """``data`` with every non-finite float (NaN, +-inf) replaced by None, i.e. JSON ``null``."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: finite(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite(v) for v in data]
    return data


def write_json(path: str | Path, data) -> Path:
    """Write ``data`` as strict JSON (non-finite numbers as ``null``), atomically."""
    return write_text(path, json.dumps(finite(data), indent=2, sort_keys=False, allow_nan=False) + "\n")


# ---------------------------------------------------------------- reading
def read_bytes(path: str | Path) -> bytes:
    """The bytes of the regular file ``path`` (never a FIFO or a device); DamagedFileError names it."""
    path = Path(path)
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise DamagedFileError(f"{path} is not a regular file")
        return path.read_bytes()
    except OSError as e:
        raise DamagedFileError(f"cannot read {path}: {_why(e)}") from None


def read_text(path: str | Path) -> str:
    try:
        return read_bytes(path).decode("utf-8")
    except UnicodeDecodeError:
        raise DamagedFileError(f"{path} is not UTF-8 text") from None


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; DamagedFileError when it is unreadable, not UTF-8 or not TOML."""
    try:
        return tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as e:
        raise DamagedFileError(f"{path} is not valid TOML ({e})") from None


def read_json_object(path: str | Path) -> dict:
    """A JSON file holding an object; DamagedFileError when it is unreadable, empty, not JSON or not an object."""
    text = read_text(path)
    if not text.strip():
        raise DamagedFileError(f"{path} is empty")
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as e:
        raise DamagedFileError(f"{path} is not valid JSON ({str(e)[:80]})") from None
    if not isinstance(data, dict):
        raise DamagedFileError(f"{path} holds a JSON {type(data).__name__}, not an object")
    return data
