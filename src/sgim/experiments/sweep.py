"""Sweeps: environments x algorithms x a parameter grid x seeds, each combination its own run folder.

A sweep file is TOML::

    [sweep]
    envs = ["arm-pen-joysticks"]
    algorithms = ["random", "sagg-riac"]
    seeds = [0, 1, 2, 3, 4]
    episodes = 25000
    eval_every = 1000          # optional, default 1000
    checkpoint_every = 1000    # optional, default 1000
    out = "../runs/setup1"     # a relative path is relative to the sweep file's folder
    [sweep.set]                # optional grid: every key takes a non-empty list of values
    "interest.split_threshold" = [50, 100]

Folder layout (each folder is a run folder as ``sgim run`` writes it)::

    OUT/ENV/ALGO/seed-N                          without [sweep.set]
    OUT/ENV/ALGO/key=value[,key=value...]/seed-N with it, keys in file order

A grid point whose folder name would be longer than :data:`NAME_MAX` bytes
gets a short one instead, a readable prefix and a hash
(``interest.split_threshold=50,explore.noi~1f3a9c0b2d4e``), and its folder
holds ``variant.toml``, the full point.

A relative ``out`` is taken from the sweep file's folder, so the same file
always means the same folders wherever it is run from (``--out`` on the
command line, relative to the current folder, overrides it).  Every run is
started with ``resume=True``: re-running a sweep skips finished runs (their
summary.json exists) and resumes unfinished ones from their checkpoints.

Runs go to local processes (:class:`concurrent.futures.ProcessPoolExecutor`,
forkserver or spawn context) or to an existing Dask distributed scheduler
(``cluster="tcp://host:port"``), whose workers must see the same output
folder (a shared file system) and have sgim installed (see
:mod:`sgim.experiments.workers`: no worker outlives its sweep; and
:mod:`sgim.experiments.display` for the progress shown).
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import re
import threading
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..algorithms import algorithm, build_learner, make_env_from, resolve_config
from ..config import ConfigError, to_toml
from ..envs import UnknownNameError, env_class, env_reference
from ..files import DamagedFileError, check_folder, read_text, write_text
from ..store.results import is_finished, variant_label
from .folder import RunFolderError, check_same_run, in_use, occupied
from .display import PlainDisplay
from .run import run_table_of, validate
from .workers import SweepOutcome, run_cluster, run_local

KEYS = ("envs", "algorithms", "seeds", "episodes", "eval_every", "checkpoint_every", "out", "set")
REQUIRED = ("envs", "algorithms", "seeds", "episodes", "out")
NAME_MAX = 100
"""Longest grid-point folder name (bytes) written as is; a longer one is shortened (see the module docstring)."""
PATH_MAX = 4000
"""Longest run folder path (bytes): room under Linux's 4096 for the files inside."""


class SweepError(ConfigError):
    """A sweep that cannot start: a bad sweep file, a run folder that belongs to another run, no cluster."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: what ``run_experiment`` needs (``env``: the reference a worker imports, see
    ``sgim.envs.env_reference``), and the folder name relative to the sweep's root."""

    env: str
    algorithm: str
    seed: int
    episodes: int
    eval_every: int
    checkpoint_every: int
    overrides: dict = field(default_factory=dict, hash=False)
    root: str = "."
    label: str = ""

    @property
    def out(self) -> Path:
        return Path(self.root) / self.label


@dataclass
class Sweep:
    """A parsed sweep file: its output root and its runs in a fixed order (env, algorithm, grid, seed)."""

    file: Path
    out: Path
    runs: list[RunSpec]
    grid: dict[str, list]


def _list(section: dict, key: str, kind: type) -> list:
    value = section[key]
    name = f"sweep.{key}"
    if not isinstance(value, list):
        raise SweepError(f"{name} must be a list, got {value!r}")
    if not value:
        raise SweepError(f"{name} is empty")
    for v in value:
        if not isinstance(v, kind) or isinstance(v, bool):
            raise SweepError(f"{name} must hold {kind.__name__}s, got {v!r}")
    dupes = sorted({str(v) for v in value if value.count(v) > 1})
    if dupes:
        raise SweepError(f"{name} has duplicates: {', '.join(dupes)}")
    return value


def _int(section: dict, key: str, default: int | None, low: int) -> int:
    value = section.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise SweepError(f"sweep.{key} must be an integer >= {low}, got {value!r}")
    return value


def load_sweep(path: str | Path, out: str | Path | None = None) -> Sweep:
    """Parse and check a sweep file (every combination's configuration is resolved and its learner built, so
    that a pair that cannot run is refused before any run starts); SweepError names the problem."""
    path = Path(path)
    section = _section(path)
    envs = _list(section, "envs", str)
    algos = _list(section, "algorithms", str)
    seeds = _list(section, "seeds", int)
    episodes = _int(section, "episodes", None, 1)
    eval_every = _int(section, "eval_every", 1000, 1)
    checkpoint_every = _int(section, "checkpoint_every", 1000, 1)
    references = _references(envs)
    for a in algos:
        try:
            algorithm(a)
        except UnknownNameError as err:
            raise SweepError(f"sweep.algorithms: {err}") from None
    for s in seeds:
        if s < 0:
            raise SweepError(f"sweep.seeds must be >= 0, got {s}")
    grid = _grid(section.get("set", None))
    root = _root(section["out"], path, out)
    points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())] if grid else [{}]
    runs: list[RunSpec] = []
    labels: dict[str, dict] = {}
    built: set[tuple[str, str]] = set()
    for env, algo, point in itertools.product(envs, algos, points):
        try:
            config = resolve_config(env, algo, point)
            validate(env, algo, episodes, 0, eval_every, checkpoint_every)
        except (ConfigError, UnknownNameError) as err:
            raise SweepError(f"sweep.set: {err}" if point else str(err)) from None
        if (env, algo) not in built:            # what the pair needs (teachers, spaces): one learner per pair
            built.add((env, algo))
            try:
                build_learner(algo, make_env_from(env, config), config, 0)
            except ConfigError as err:
                raise SweepError(str(err)) from None
        variant = short_label(variant_label(point))
        folder = "/".join(p for p in (env, algo, variant) if p)
        if folder in labels and labels[folder] != point:
            raise SweepError(f"sweep.set: two grid points share the folder name {variant!r}")
        labels[folder] = point
        for seed in seeds:
            runs.append(RunSpec(references[env], algo, seed, episodes, eval_every, checkpoint_every, dict(point),
                                str(root), f"{folder}/seed-{seed}"))
    return Sweep(path, root, runs, grid)


def _section(path: Path) -> dict:
    """The ``[sweep]`` table of the file ``path``, its keys checked."""
    try:
        data = tomllib.loads(read_text(path))
    except DamagedFileError as e:
        raise SweepError(f"sweep file: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"sweep file {path} is not valid TOML: {e}") from None
    extra = [k for k in data if k != "sweep"]
    if extra:
        raise SweepError(f"sweep file {path}: unknown table or key {extra[0]!r} (everything goes under [sweep])")
    section = data.get("sweep")
    if not isinstance(section, dict):
        raise SweepError(f"sweep file {path} has no [sweep] table")
    for key in section:
        if key not in KEYS:
            raise SweepError(f"sweep file {path}: unknown key 'sweep.{key}'; known keys: {', '.join(KEYS)}")
    for key in REQUIRED:
        if key not in section:
            raise SweepError(f"sweep file {path}: missing key 'sweep.{key}'")
    return section


def _references(envs: list[str]) -> dict[str, str]:
    """What a worker process imports to find each environment's class (sgim.envs.env_reference)."""
    references = {}
    for e in envs:
        try:
            references[e] = env_reference(env_class(e))
        except UnknownNameError as err:
            raise SweepError(f"sweep.envs: {err}") from None
    return references


def _grid(grid) -> dict[str, list]:
    """The ``[sweep.set]`` grid: every key a non-empty list of distinct values ({} without one)."""
    if grid is None:
        return {}
    if not isinstance(grid, dict):
        raise SweepError("sweep.set must be a table of key = [values]")
    if not grid:
        raise SweepError("sweep.set is an empty grid (remove it or give each key a list of values)")
    for key, values in grid.items():
        if not isinstance(values, list):
            raise SweepError(f"sweep.set.'{key}' must be a list of values, got {values!r}")
        if not values:
            raise SweepError(f"sweep.set.'{key}' is an empty list")
        if any(values.count(v) > 1 for v in values):
            raise SweepError(f"sweep.set.'{key}' has duplicate values")
    return dict(grid)


def _root(out_value, path: Path, out: str | Path | None) -> Path:
    """The sweep's output root: ``out`` (from the current folder) or ``sweep.out`` (from the file's folder)."""
    if not isinstance(out_value, str) or not out_value.strip():
        raise SweepError(f"sweep.out must be a folder path, got {out_value!r}")
    root = Path(out) if out is not None else Path(out_value)
    if out is None and not root.is_absolute():
        root = path.resolve().parent / root
    return root.resolve()


def short_label(label: str) -> str:
    """``label`` when it has at most NAME_MAX bytes, else a readable prefix and 12 hex digits of its sha256."""
    if len(label.encode()) <= NAME_MAX:
        return label
    prefix = label.encode()[: NAME_MAX - 13].decode(errors="ignore")
    return f"{prefix}~{hashlib.sha256(label.encode()).hexdigest()[:12]}"


def run_state(spec: RunSpec) -> str:
    """"done", "resume" (a run folder of this run, unfinished) or "new"; SweepError if the folder is another's
    or in use by another process."""
    out = spec.out
    if in_use(out):
        raise SweepError(f"run folder {out} is in use by another sgim process; wait for it or stop it "
                         "(nothing was started)")
    if (out / "config.toml").is_file():
        config = resolve_config(spec.env, spec.algorithm, spec.overrides)
        table = run_table_of(spec.env, spec.algorithm, spec.seed, spec.episodes, spec.eval_every, spec.checkpoint_every)
        try:
            check_same_run(out, table, config)
        except RunFolderError as e:
            raise SweepError(str(e)) from None
        return "done" if is_finished(out) else "resume"
    if occupied(out):
        raise SweepError(f"{out} exists, is not empty and is not a run folder; move it away (nothing was started)")
    return "new"


# ----------------------------------------------------------------- clusters
ADDRESS = re.compile(r"^(tcp|tls|ws|wss)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.\-]+):([0-9]{1,5})$")
"""A Dask scheduler address: ``tcp://HOST:PORT`` (or tls, ws, wss), HOST a name, an IPv4 or an [IPv6] address."""


def check_cluster(address: str, timeout: float) -> None:
    """SweepError unless ``address`` looks like a scheduler address and ``timeout`` is a number of seconds
    in (0, 3600]."""
    m = ADDRESS.match(address) if isinstance(address, str) else None
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise SweepError(f"--cluster: expected a Dask scheduler address like tcp://HOST:PORT, got {address!r}")
    if not isinstance(timeout, (int, float)) or not math.isfinite(timeout) or not 0 < timeout <= 3600:
        raise SweepError(f"--cluster-timeout must be a number of seconds in (0, 3600], got {timeout!r}")


def _handshake(address: str, timeout: float) -> None:
    """Open a Dask connection to ``address`` and exchange the handshake, all within ``timeout`` seconds, in a
    thread of its own (``Client`` alone waits for ever on a server that accepts and never answers); SweepError
    when it fails (whatever a server that is not a Dask scheduler answered)."""
    import asyncio

    from distributed.comm import connect as dask_connect

    async def probe():
        comm = await dask_connect(address, timeout=timeout)
        await comm.close()

    failed: list = []

    def attempt() -> None:
        try:
            asyncio.run(asyncio.wait_for(probe(), timeout))
        except Exception as e:      # a closed port, a timeout, or a server speaking another protocol
            failed.append(e)
        else:
            failed.append(None)

    thread = threading.Thread(target=attempt, name="sgim-cluster-probe", daemon=True)
    thread.start()
    thread.join(timeout + 2)
    reason = failed[0] if failed else TimeoutError("no answer")
    if reason is not None:
        why = str(reason).splitlines()[0] if str(reason) else type(reason).__name__
        raise SweepError(f"no Dask scheduler answered at {address} within {timeout:g} s ({why})")


def connect(address: str, timeout: float = 5.0):
    """A ``distributed.Client`` of the scheduler at ``address``, or SweepError within about ``timeout`` seconds."""
    check_cluster(address, timeout)
    try:
        from distributed import Client
    except ImportError:
        raise SweepError("--cluster needs the Dask 'distributed' package: pip install 'sgim[cluster]'") from None
    _handshake(address, timeout)
    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, ValueError) as e:  # the comm layer's errors (TimeoutError is one), a malformed address
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise SweepError(f"no Dask scheduler answered at {address} within {timeout:g} s ({reason})") from None


def run_sweep(sweep: Sweep, jobs: int | None = None, cluster: str | None = None, display=None,
              cluster_timeout: float = 5.0) -> SweepOutcome:
    """Run every unfinished run of ``sweep`` (see the module docstring); SweepError (or OutputError for an
    output root that cannot be written) before anything starts."""
    check_folder(sweep.out)
    for spec in sweep.runs:
        if len(os.fsencode(spec.out)) > PATH_MAX:
            raise SweepError(f"run folder {str(spec.out)[:60]}... is longer than {PATH_MAX} bytes; choose a shorter "
                             "sweep.out (nothing was started)")
    states = {spec.label: run_state(spec) for spec in sweep.runs}
    display = display or PlainDisplay(print)
    outcome = SweepOutcome(skipped=[s.label for s in sweep.runs if states[s.label] == "done"])
    todo = [s for s in sweep.runs if states[s.label] != "done"]
    client = connect(cluster, cluster_timeout) if cluster and todo else None
    for spec in todo:
        variant = spec.out.parent
        if spec.overrides and variant.name != variant_label(spec.overrides) and not (variant / "variant.toml").exists():
            write_text(variant / "variant.toml", to_toml({"variant": {"label": variant_label(spec.overrides)},
                                                           "set": spec.overrides}))
    display.begin(len(sweep.runs), outcome.skipped, {s.label: states[s.label] for s in todo})
    if not todo:
        return outcome
    try:
        if client is not None:
            run_cluster(todo, client, display, outcome)
        else:
            run_local(todo, jobs or os.cpu_count() or 1, display, outcome)
    finally:
        if client is not None:
            client.close()
        display.end(outcome)
    return outcome
