"""The tables of a run folder, as pyarrow Tables written to Parquet: the episode log (episodes.parquet), the
test metrics (metrics.parquet) and each test goal's distances (goal_distances.parquet); the columns are listed in :mod:`sgim.experiments.run`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..files import atomic_path

METRICS = (("episode", pa.int64()), ("space", pa.string()), ("error", pa.float64()), ("error_std", pa.float64()),
           ("error_raw", pa.float64()), ("n_primitives", pa.float64()), ("procedure_share", pa.float64()))
"""The columns of metrics.parquet, one row per (evaluation, space)."""


def metrics_table(rows: list) -> pa.Table:
    """metrics.parquet from rows (episode, space, error, error_std, error_raw, n_primitives, procedure_share)."""
    return pa.table({name: pa.array([r[i] for r in rows], kind) for i, (name, kind) in enumerate(METRICS)})


GOAL_DISTANCES = (("episode", pa.int64()), ("space", pa.string()), ("goal", pa.int64()), ("seed", pa.int64()),
                  ("error", pa.float64()), ("error_raw", pa.float64()))
"""The columns of goal_distances.parquet, one row per (evaluation, space, test goal)."""


def goal_distances_table(rows: list) -> pa.Table:
    """goal_distances.parquet from rows (episode, space, seeds, normalised distances, raw distances), one per
    (evaluation, space), each list over the space's test goals."""
    cols: dict[str, list] = {name: [] for name, _ in GOAL_DISTANCES}
    for episode, space, seeds, d, raw in rows:
        n = len(d)
        cols["episode"] += [episode] * n
        cols["space"] += [space] * n
        cols["goal"] += list(range(n))
        cols["seed"] += list(seeds)
        cols["error"] += list(d)
        cols["error_raw"] += list(raw)
    return pa.table({name: pa.array(cols[name], kind) for name, kind in GOAL_DISTANCES})


def success_share(table: pa.Table, thresholds: dict[str, float]) -> dict[str, float]:
    """Per space of ``thresholds`` {space: raw threshold}: the share of the last evaluation's test goals whose
    raw distance is within it (goal_distances.parquet)."""
    episode = np.asarray(table.column("episode"))
    space = np.asarray(table.column("space").to_pylist(), dtype=object)
    raw = np.asarray(table.column("error_raw"), float)
    last = episode == episode.max() if len(episode) else np.zeros(0, bool)
    out = {}
    for k, t in thresholds.items():
        rows = last & (space == k)
        out[k] = float((raw[rows] <= t).mean()) if rows.any() else float("nan")
    return out


def write_parquet(path: Path, table: pa.Table) -> None:
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def _ragged(values: np.ndarray, dims: np.ndarray, valid: np.ndarray) -> pa.Array:
    """A list<float64> column from NaN-padded rows cut to ``dims``; null where not ``valid``."""
    lengths = np.where(valid, dims, 0)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
    mask = np.arange(values.shape[1])[None, :] < lengths[:, None]
    flat = pa.array(values[mask], pa.float64())
    return pa.ListArray.from_arrays(pa.array(offsets), flat, mask=pa.array(~valid))


def episodes_table(learner) -> pa.Table:
    """The episode log of ``learner`` (see the module docstring for the columns)."""
    m = learner.memory
    n = m.n
    names = m.names
    task = m.task[:n].astype(np.int64)
    has_task = task >= 0
    dims = np.array([m.spaces[k].dim for k in names])[np.maximum(task, 0)]
    reached = np.full((n, m.goal_dim), np.nan)
    for j, k in enumerate(names):
        rows = task == j
        reached[rows, : m.spaces[k].dim] = m.outcomes[k][:n][rows]
    strategy = pa.DictionaryArray.from_arrays(pa.array(m.strategy[:n].astype(np.int32)), pa.array(m.strategy_names))
    task_col = pa.DictionaryArray.from_arrays(pa.array(np.where(has_task, task, 0).astype(np.int32), mask=~has_task),
                                              pa.array(names))
    teacher = m.teacher[:n].astype(np.int32)
    teacher_col = pa.DictionaryArray.from_arrays(pa.array(np.maximum(teacher, 0), mask=teacher < 0),
                                                 pa.array(m.teacher_names or [""], pa.string()))
    comp = m.competence[:n]
    codes = m.procedure_spaces[:n]
    has_proc = codes[:, 0] >= 0
    return pa.table({
        "episode": pa.array(np.arange(n), pa.int64()),
        "strategy": strategy.cast(pa.string()),
        "teacher": teacher_col.cast(pa.string()),
        "task": task_col.cast(pa.string()),
        "goal": _ragged(m.goal[:n], dims, has_task),
        "reached": _ragged(reached, dims, has_task & ~np.isnan(reached).all(axis=1)),
        "n_primitives": pa.array(m.n_primitives[:n], pa.int16()),
        "competence": pa.array(comp, pa.float64(), mask=np.isnan(comp)),
        **procedure_columns(m, codes, has_proc),
        **{f"context.{k}": _ragged(m.context[k][:n], np.full(n, c.dim), np.ones(n, dtype=bool))
           for k, c in m.contexts.items()},
    })


def procedure_columns(m, codes: np.ndarray, has_proc: np.ndarray) -> dict[str, pa.Array]:
    """``procedure``: list<string> of subgoal spaces; ``subgoals``: list<list<float64>>; null without a procedure."""
    n, L = codes.shape
    valid = codes >= 0
    counts = valid.sum(axis=1)
    offsets = pa.array(np.concatenate([[0], np.cumsum(counts)]).astype(np.int32))
    names = pa.array(np.asarray(m.names, dtype=object)[codes[valid]].tolist(), pa.string())
    dims = np.array([m.spaces[k].dim for k in m.names])[codes[valid]]
    goals = m.procedure_goals[:n][valid]
    inner = _ragged(goals, dims, np.ones(len(dims), dtype=bool))
    mask = pa.array(~has_proc)
    return {"procedure": pa.ListArray.from_arrays(offsets, names, mask=mask),
            "subgoals": pa.ListArray.from_arrays(offsets, inner, mask=mask)}
