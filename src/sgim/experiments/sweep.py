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
folder (a shared file system) and have sgim installed.  A local worker
ignores SIGINT and ends when the sweep's process is gone (even killed by
SIGKILL); an interrupted sweep ends its workers (a run's files are written
atomically and its checkpoints survive any kill, so the next sweep resumes it).
"""

from __future__ import annotations

import hashlib
import itertools
import math
import multiprocessing
import os
import queue
import re
import select
import signal
import threading
import time
import tomllib
import uuid
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..algorithms import algorithm, resolve_config
from ..config import ConfigError, to_toml
from ..envs import UnknownNameError, env_class
from ..files import DamagedFileError, check_folder, read_text, write_text
from ..store.results import is_finished, variant_label
from .folder import RunFolderError, check_same_run, in_use, occupied
from .run import run_experiment, validate

KEYS = ("envs", "algorithms", "seeds", "episodes", "eval_every", "checkpoint_every", "out", "set")
REQUIRED = ("envs", "algorithms", "seeds", "episodes", "out")
TOPIC = "sgim-sweep"
NAME_MAX = 100
"""Longest grid-point folder name (bytes) written as is; a longer one is shortened (see the module docstring)."""
PATH_MAX = 4000
"""Longest run folder path (bytes): room under Linux's 4096 for the files inside."""


class SweepError(ConfigError):
    """A sweep that cannot start: a bad sweep file, a run folder that belongs to another run, no cluster."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: what ``run_experiment`` needs, and the folder name relative to the sweep's root."""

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
    """Parse and check a sweep file (every combination's configuration is resolved); SweepError names the problem."""
    path = Path(path)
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
    envs = _list(section, "envs", str)
    algos = _list(section, "algorithms", str)
    seeds = _list(section, "seeds", int)
    episodes = _int(section, "episodes", None, 1)
    eval_every = _int(section, "eval_every", 1000, 1)
    checkpoint_every = _int(section, "checkpoint_every", 1000, 1)
    for e in envs:
        try:
            env_class(e)
        except UnknownNameError as err:
            raise SweepError(f"sweep.envs: {err}") from None
    for a in algos:
        try:
            algorithm(a)
        except UnknownNameError as err:
            raise SweepError(f"sweep.algorithms: {err}") from None
    for s in seeds:
        if s < 0:
            raise SweepError(f"sweep.seeds must be >= 0, got {s}")
    grid = section.get("set", None)
    if grid is not None:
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
    grid = dict(grid or {})
    out_value = section["out"]
    if not isinstance(out_value, str) or not out_value.strip():
        raise SweepError(f"sweep.out must be a folder path, got {out_value!r}")
    root = Path(out) if out is not None else Path(out_value)
    if out is None and not root.is_absolute():
        root = path.resolve().parent / root
    root = root.resolve()

    points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())] if grid else [{}]
    runs: list[RunSpec] = []
    labels: dict[str, dict] = {}
    for env, algo, point in itertools.product(envs, algos, points):
        try:
            resolve_config(env, algo, point)
            validate(env, algo, episodes, 0, eval_every, checkpoint_every)
        except (ConfigError, UnknownNameError) as err:
            raise SweepError(f"sweep.set: {err}" if point else str(err)) from None
        variant = short_label(variant_label(point))
        folder = "/".join(p for p in (env, algo, variant) if p)
        if folder in labels and labels[folder] != point:
            raise SweepError(f"sweep.set: two grid points share the folder name {variant!r}")
        labels[folder] = point
        for seed in seeds:
            runs.append(RunSpec(env, algo, seed, episodes, eval_every, checkpoint_every, dict(point), str(root),
                                f"{folder}/seed-{seed}"))
    return Sweep(path, root, runs, grid)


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
        table = {"env": spec.env, "algorithm": spec.algorithm, "seed": spec.seed, "episodes": spec.episodes,
                 "eval_every": spec.eval_every}
        try:
            check_same_run(out, table, config)
        except RunFolderError as e:
            raise SweepError(str(e)) from None
        return "done" if is_finished(out) else "resume"
    if occupied(out):
        raise SweepError(f"{out} exists, is not empty and is not a run folder; move it away (nothing was started)")
    return "new"


# ----------------------------------------------------------------- workers
_EVENTS = None


def _init_local(events, parent: int) -> None:
    """A local worker: events go to ``events``; SIGINT is ignored (the sweep ends its workers itself) and
    the worker ends as soon as the sweep's process ``parent`` is gone."""
    global _EVENTS
    _EVENTS = events
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_end_with, args=(parent,), name="sgim-parent-watch", daemon=True).start()


def _end_with(parent: int) -> None:
    """Wait until the process ``parent`` has ended, then end this process at once (no orphan keeps running)."""
    try:
        fd = os.pidfd_open(parent)
    except (AttributeError, OSError):        # no pidfd (not Linux >= 5.3): poll
        while True:
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                break
            time.sleep(0.5)
    else:
        select.select([fd], [], [])
    os._exit(1)


class _Reporter:
    """Sends (label, kind, done, total, text) events from a worker, at most about four a second."""

    def __init__(self, label: str, channel: str | None, topic: str) -> None:
        self.label, self.channel, self.topic = label, channel, topic
        self.last = 0.0
        self.worker = None
        if channel == "dask":
            from distributed import get_worker

            self.worker = get_worker()

    def send(self, kind: str, done: int = 0, total: int = 0, text: str = "") -> None:
        event = (self.label, kind, int(done), int(total), text)
        if self.channel == "local" and _EVENTS is not None:
            _EVENTS.put(event)
        elif self.worker is not None:
            self.worker.log_event(self.topic, event)

    def progress(self, done: int, total: int) -> None:
        now = time.monotonic()
        if now - self.last >= 0.25 or done == total:
            self.last = now
            self.send("progress", done, total)

    def note(self, text: str) -> None:
        self.send("note", text=text)


def run_one(spec: RunSpec, channel: str | None = None, topic: str = TOPIC) -> dict:
    """Run (or resume, or skip when finished) one run of a sweep; returns a small summary."""
    reporter = _Reporter(spec.label, channel, topic)
    reporter.send("start", 0, spec.episodes)
    t0 = time.perf_counter()
    result = run_experiment(spec.env, spec.algorithm, spec.episodes, spec.out, seed=spec.seed,
                            eval_every=spec.eval_every, overrides=spec.overrides, progress=reporter.progress,
                            checkpoint_every=spec.checkpoint_every, resume=True, notify=reporter.note)
    return {"label": spec.label, "status": result.status, "resumed_from": result.resumed_from,
            "seconds": round(time.perf_counter() - t0, 3), "final_error": result.summary.get("final_error", {})}


# ----------------------------------------------------------------- drivers
@dataclass
class SweepOutcome:
    """What a sweep did: labels skipped (already finished), finished now, failed (label -> error)."""

    skipped: list[str] = field(default_factory=list)
    finished: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)


def _drive(specs: list[RunSpec], submit: Callable[[RunSpec], Any], events: Callable[[], list], display,
           outcome: SweepOutcome) -> None:
    futures = {submit(spec): spec for spec in specs}
    try:
        while futures:
            for event in events():
                display.event(*event)
            for fut in [f for f in futures if f.done()]:
                spec = futures.pop(fut)
                try:
                    info = fut.result()
                except Exception as e:  # a run's failure is reported, the others go on
                    outcome.failed[spec.label] = f"{type(e).__name__}: {e}".splitlines()[0]
                    display.failed(spec.label, outcome.failed[spec.label])
                else:
                    outcome.finished.append(spec.label)
                    display.finished(spec.label, info)
            time.sleep(0.05)
        for event in events():
            display.event(*event)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise


def _local_events(q) -> Callable[[], list]:
    def drain() -> list:
        out = []
        while True:
            try:
                out.append(q.get_nowait())
            except queue.Empty:
                return out
    return drain


def start_method() -> str:
    """forkserver where the platform has it (workers forked from a warm server), else spawn."""
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def run_local(specs: list[RunSpec], jobs: int, display, outcome: SweepOutcome) -> None:
    """Run ``specs`` in up to ``jobs`` local processes."""
    ctx = multiprocessing.get_context(start_method())
    if start_method() == "forkserver":
        ctx.set_forkserver_preload(["sgim.experiments.sweep", "sgim.report.plots", "matplotlib.figure",
                                     "matplotlib.backends.backend_agg"])
    events = ctx.Queue()
    with ProcessPoolExecutor(max_workers=max(1, min(jobs, len(specs))), mp_context=ctx,
                             initializer=_init_local, initargs=(events, os.getpid())) as pool:
        try:
            _drive(specs, lambda s: pool.submit(run_one, s, "local"), _local_events(events), display, outcome)
        except BaseException:
            _end_workers(pool)             # before shutdown, which forgets the processes
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes (an interrupted sweep: their runs resume next time)."""
    end = getattr(pool, "terminate_workers", None)    # Python >= 3.14
    if end is not None:
        end()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.join(5)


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
    """Open a Dask connection to ``address`` and exchange the handshake, all within ``timeout`` seconds
    (``Client`` alone waits for ever on a server that accepts and never answers)."""
    import asyncio

    from distributed.comm import connect as dask_connect

    async def probe():
        comm = await dask_connect(address, timeout=timeout)
        await comm.close()

    asyncio.run(asyncio.wait_for(probe(), timeout))


def connect(address: str, timeout: float = 5.0):
    """A ``distributed.Client`` of the scheduler at ``address``, or SweepError within about ``timeout`` seconds."""
    check_cluster(address, timeout)
    try:
        from distributed import Client
    except ImportError:
        raise SweepError("--cluster needs the Dask 'distributed' package: pip install 'sgim[cluster]'") from None
    try:
        _handshake(address, timeout)
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, ValueError) as e:  # the comm layer's errors (TimeoutError is one), a malformed address
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise SweepError(f"no Dask scheduler answered at {address} within {timeout:g} s ({reason})") from None


def run_cluster(specs: list[RunSpec], client, display, outcome: SweepOutcome) -> None:
    """Submit ``specs`` to the Dask scheduler of ``client``; progress comes back as worker events."""
    topic = f"{TOPIC}-{uuid.uuid4().hex[:8]}"
    q: queue.Queue = queue.Queue()
    client.subscribe_topic(topic, lambda event: q.put(tuple(event[1])))
    token = topic.rsplit("-", 1)[1]
    try:
        _drive(specs, lambda s: client.submit(run_one, s, "dask", topic, pure=False,
                                              key=f"sgim-run-{s.label}-{token}"),
               _local_events(q), display, outcome)
    finally:
        client.unsubscribe_topic(topic)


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
    for spec in sweep.runs:
        variant = spec.out.parent
        if spec.overrides and variant.name != variant_label(spec.overrides) and not (variant / "variant.toml").exists():
            write_text(variant / "variant.toml", to_toml({"variant": {"label": variant_label(spec.overrides)},
                                                           "set": spec.overrides}))
    display = display or PlainDisplay(print)
    outcome = SweepOutcome(skipped=[s.label for s in sweep.runs if states[s.label] == "done"])
    todo = [s for s in sweep.runs if states[s.label] != "done"]
    client = connect(cluster, cluster_timeout) if cluster and todo else None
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


# ----------------------------------------------------------------- displays
class PlainDisplay:
    """One line per event (when stdout is not a terminal)."""

    def __init__(self, echo: Callable[[str], None]) -> None:
        self.echo = echo
        self.total = 0
        self.done = 0

    def begin(self, total: int, skipped: list[str], todo: dict[str, str]) -> None:
        self.total, self.done = total, len(skipped)
        resume = sum(1 for s in todo.values() if s == "resume")
        self.echo(f"sweep: {total} runs: {len(skipped)} finished already, {resume} to resume, "
                  f"{len(todo) - resume} to start")

    def event(self, label: str, kind: str, done: int, total: int, text: str) -> None:
        if kind == "start":
            self.echo(f"start    {label}")
        elif kind == "note":
            self.echo(f"note     {label}: {text}")

    def finished(self, label: str, info: dict) -> None:
        self.done += 1
        how = f"resumed from episode {info['resumed_from']}, " if info.get("resumed_from") is not None else ""
        self.echo(f"done     {label} ({how}{info['seconds']:.1f} s) [{self.done}/{self.total}]")

    def failed(self, label: str, error: str) -> None:
        self.done += 1
        self.echo(f"FAILED   {label}: {error} [{self.done}/{self.total}]")

    def end(self, outcome: SweepOutcome) -> None:
        pass


class RichDisplay(PlainDisplay):
    """A rich progress display: one bar for the whole sweep and one per running run."""

    def __init__(self, console) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        super().__init__(console.print)
        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeRemainingColumn(), console=console)
        self.bars: dict[str, Any] = {}
        self.overall = None

    def begin(self, total, skipped, todo) -> None:
        super().begin(total, skipped, todo)
        self.progress.start()
        self.overall = self.progress.add_task("[bold]sweep (runs)", total=total, completed=len(skipped))

    def event(self, label, kind, done, total, text) -> None:
        if kind == "note":
            self.progress.console.print(f"note {label}: {text}")
            return
        if label not in self.bars:
            self.bars[label] = self.progress.add_task(label, total=total)
        self.progress.update(self.bars[label], completed=done, total=total)

    def _close(self, label: str) -> None:
        if label in self.bars:
            self.progress.remove_task(self.bars.pop(label))
        self.progress.advance(self.overall)

    def finished(self, label, info) -> None:
        self._close(label)
        how = f"resumed from {info['resumed_from']}, " if info.get("resumed_from") is not None else ""
        self.progress.console.print(f"done {label} ({how}{info['seconds']:.1f} s)")

    def failed(self, label, error) -> None:
        self._close(label)
        self.progress.console.print(f"[red]FAILED[/red] {label}: {error}")

    def end(self, outcome) -> None:
        self.progress.stop()
