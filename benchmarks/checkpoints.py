"""Timing shared by the benchmark runners (standard library only: it also runs under the explauto venv)."""

from __future__ import annotations

import time
from typing import Callable


def timed_checkpoints(train: Callable[[int], object], test: Callable[[], float], checkpoints: list[int]) -> list[dict]:
    """``train(n)`` up to each checkpoint, then ``test()`` there (untimed).

    Returns one row per checkpoint: iterations, cumulative training time by the
    wall clock (``train_time_s``) and by this process's CPU time
    (``train_cpu_s``, less sensitive to other jobs on the machine), and the error.
    """
    done, wall, cpu, rows = 0, 0.0, 0.0, []
    for c in checkpoints:
        t0, c0 = time.perf_counter(), time.process_time()
        train(c - done)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        done = c
        rows.append({"iterations": c, "train_time_s": wall, "train_cpu_s": cpu, "error": float(test())})
    return rows
