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
    """{task: {"teacher:kind": fraction of the task's episodes asking that teacher for that kind}}, the kind
    being the imitation strategy's (``mimic_action``, ``emulate_procedure``); episodes without a teacher are
    "none"."""
    n = memory.n
    out: dict[str, dict[str, float]] = {}
    teacher = memory.teacher[:n].astype(np.int64)
    strategy = memory.strategy[:n].astype(np.int64)
    for t, name in enumerate(memory.names):
        rows = memory.task[:n] == t
        total = int(rows.sum())
        if total == 0:
            continue
        shares: dict[str, float] = {}
        pairs, counts = np.unique(np.stack([teacher[rows], strategy[rows]]), axis=1, return_counts=True)
        for (who, kind), count in zip(pairs.T.tolist(), counts.tolist()):
            label = "none" if who < 0 else f"{memory.teacher_names[who]}:{memory.strategy_names[kind]}"
            shares[label] = shares.get(label, 0.0) + float(count) / total
        out[name] = dict(sorted(shares.items(), key=lambda kv: (kv[0] == "none", kv[0])))
    return out


def uses_procedures(memory) -> bool:
    """Whether any episode of the run was executed through a procedure."""
    return bool((memory.procedure_spaces[: memory.n, 0] >= 0).any())
