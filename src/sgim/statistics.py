"""What the learner chose over a run: strategy and teacher shares per task."""

from __future__ import annotations

import numpy as np


def strategy_share(memory) -> dict[str, dict[str, float]]:
    """{task: {strategy: fraction of the task's episodes}} over the whole run."""
    n = memory.n
    out: dict[str, dict[str, float]] = {}
    for t, name in enumerate(memory.names):
        rows = memory.task[:n] == t
        total = int(rows.sum())
        if total == 0:
            continue
        counts = np.bincount(memory.strategy[:n][rows], minlength=len(memory.strategy_names))
        out[name] = {s: float(c) / total for s, c in zip(memory.strategy_names, counts)}
    return out


def teacher_share(memory) -> dict[str, dict[str, float]]:
    """{task: {teacher: fraction of the task's episodes with that teacher}}; episodes without one are "none"."""
    n = memory.n
    out: dict[str, dict[str, float]] = {}
    names = list(memory.teacher_names) + ["none"]
    for t, name in enumerate(memory.names):
        rows = memory.task[:n] == t
        total = int(rows.sum())
        if total == 0:
            continue
        codes = memory.teacher[:n][rows].astype(np.int64)
        counts = np.bincount(np.where(codes < 0, len(names) - 1, codes), minlength=len(names))
        out[name] = {k: float(c) / total for k, c in zip(names, counts) if c > 0}
    return out
