"""A sweep's runs in worker processes: local (a process pool) or on a Dask cluster, with their progress.

A local worker ignores SIGINT (the sweep ends its workers itself) and ends as soon as the sweep's process
is gone, even killed by SIGKILL, so no orphan keeps writing into run folders; an interrupted sweep
terminates its workers (a run's files are written atomically and its checkpoints survive any kill, so
the next sweep resumes it).
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import select
import signal
import threading
import time
import uuid
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

from .run import run_experiment

if TYPE_CHECKING:
    from .sweep import RunSpec

TOPIC = "sgim-sweep"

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
           outcome: SweepOutcome, cancel: bool = True) -> None:
    """Submit every spec and report each as it ends; on an interruption, cancel what has not run (with
    ``cancel``; a local pool's futures are instead failed by the pool once its workers are ended: cancelled
    first, they make the pool's manager thread raise InvalidStateError)."""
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
        if cancel:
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
        ctx.set_forkserver_preload(["sgim.experiments.sweep", "sgim.experiments.workers", "sgim.report.plots",
                                     "matplotlib.figure", "matplotlib.backends.backend_agg"])
    events = ctx.Queue()
    with ProcessPoolExecutor(max_workers=max(1, min(jobs, len(specs))), mp_context=ctx,
                             initializer=_init_local, initargs=(events, os.getpid())) as pool:
        try:
            _drive(specs, lambda s: pool.submit(run_one, s, "local"), _local_events(events), display, outcome,
                   cancel=False)
        except BaseException:
            _end_workers(pool)             # before shutdown, which forgets the processes
            pool.shutdown(wait=True)       # the manager marks the pending futures broken, then ends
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
