"""A run: environment + algorithm + parameters + seed, written to a folder.

    OUT/config.toml          the fully resolved configuration (rerun with `sgim run --config`)
    OUT/episodes.parquet     one row per episode: episode, strategy, teacher, task, goal,
                             reached (outcome in the goal's space, null if none), n_primitives,
                             competence, procedure (subgoal spaces) and subgoals (null if none)
    OUT/metrics.parquet      one row per (evaluation, space): episode, space, error, error_std,
                             error_raw, n_primitives, procedure_share
    OUT/summary.json         env, algorithm, seed, episodes, timings, final errors, test sequence
                             length, strategy shares, learned hierarchy, teacher shares and
                             demonstrations requested
    OUT/learning_curves.png  test error per space against episodes
    OUT/strategies.png       share of each strategy per task over the run
    OUT/hierarchy.png        the learned hierarchy (when the algorithm uses procedures)
    OUT/teachers.png         share of each teacher per task over the run (when there are teachers)
    OUT/chime_hierarchy.png  CHIME: the discovered hierarchy of models (summary.json: discovered_models,
    OUT/chime_timeline.png   active_models); their competence and events over the run

An existing non-empty OUT is never overwritten.  Every file is written atomically.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..algorithms import algorithm, build_learner, make_env_from, resolve_config
from ..config import ConfigError, to_toml
from ..envs import env_class
from ..evaluation import evaluate, load
from ..statistics import strategy_share, teacher_share
from ..learner import Learner
from .files import atomic_path, write_json, write_text


class RunFolderError(ValueError):
    """The output folder cannot be used (it exists and is not empty)."""


@dataclass
class RunResult:
    out: Path
    summary: dict
    metrics: pa.Table


def check_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise RunFolderError(f"output folder {out} exists and is not empty; choose another --out (nothing was overwritten)")


def validate(env: str, algo: str, episodes: int, seed: int, eval_every: int) -> None:
    env_class(env)
    algorithm(algo)
    if int(episodes) < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    if int(eval_every) < 1:
        raise ConfigError(f"eval_every must be >= 1, got {eval_every}")
    if int(seed) < 0:
        raise ConfigError(f"seed must be >= 0, got {seed}")


def eval_points(episodes: int, every: int) -> list[int]:
    """Episode counts at which the learner is tested: 0, every, 2 * every, ..., and the last episode."""
    pts = list(range(0, episodes + 1, every))
    if pts[-1] != episodes:
        pts.append(episodes)
    return pts


def run_experiment(env: str, algo: str, episodes: int, out: str | Path, seed: int = 0, eval_every: int = 1000,
                   overrides: dict | None = None, progress: Callable[[int, int], None] | None = None) -> RunResult:
    """Run ``algo`` on ``env`` for ``episodes`` episodes and write the run folder ``out``."""
    validate(env, algo, episodes, seed, eval_every)
    out = Path(out)
    check_out(out)
    config = resolve_config(env, algo, overrides)
    env_obj = make_env_from(env, config)
    learner = build_learner(algo, env_obj, config, seed)
    goals = load(env)
    eval_env = make_env_from(env, config)
    out.mkdir(parents=True, exist_ok=True)
    run_table = {"env": env, "algorithm": algo, "seed": int(seed), "episodes": int(episodes), "eval_every": int(eval_every)}
    write_text(out / "config.toml", to_toml({"run": run_table, "parameters": config}))

    rows: list[tuple] = []
    scores = {}
    t_eval = 0.0
    t0 = time.perf_counter()
    for target in eval_points(episodes, eval_every):
        while learner.episode < target:
            learner.step()
            if progress is not None:
                progress(learner.episode, episodes)
        te = time.perf_counter()
        scores = evaluate(learner, goals, eval_env)
        for space, s in scores.items():
            rows.append((learner.episode, space, s.error, s.error_std, s.error_raw, s.n_primitives, s.procedure_share))
        t_eval += time.perf_counter() - te
    wall = time.perf_counter() - t0

    metrics = pa.table({
        "episode": pa.array([r[0] for r in rows], pa.int64()),
        "space": pa.array([r[1] for r in rows], pa.string()),
        "error": pa.array([r[2] for r in rows], pa.float64()),
        "error_std": pa.array([r[3] for r in rows], pa.float64()),
        "error_raw": pa.array([r[4] for r in rows], pa.float64()),
        "n_primitives": pa.array([r[5] for r in rows], pa.float64()),
        "procedure_share": pa.array([r[6] for r in rows], pa.float64()),
    })
    write_parquet(out / "episodes.parquet", episodes_table(learner))
    write_parquet(out / "metrics.parquet", metrics)
    last = [r for r in rows if r[0] == episodes]
    train = wall - t_eval
    summary = {
        **run_table,
        "wall_time_s": round(wall, 3),
        "train_time_s": round(train, 3),
        "eval_time_s": round(t_eval, 3),
        "episodes_per_s": round(episodes / train, 1) if train > 0 else None,
        "final_error": {r[1]: r[2] for r in last},
        "final_error_raw": {r[1]: r[4] for r in last},
        "test_sequence_length": {r[1]: r[5] for r in last},
        "test_procedure_share": {r[1]: r[6] for r in last},
        "strategy_share": strategy_share(learner.memory),
    }
    if learner.memory.teacher_names:
        summary["teacher_share"] = teacher_share(learner.memory)
        summary["demonstrations_requested"] = int((learner.memory.teacher[: learner.memory.n] >= 0).sum())
    uses_procedures = bool((learner.memory.procedure_spaces[: learner.memory.n, 0] >= 0).any())
    if uses_procedures:
        summary["hierarchy"] = {k: s.procedure_pairs for k, s in scores.items() if s.procedure_pairs}
    if learner.models is not None:            # a dynamic task set (CHIME): every model event, the final models
        summary["discovered_models"] = learner.models.summary()
        summary["active_models"] = learner.models.active_models()
    write_json(out / "summary.json", summary)
    from ..report.plots import hierarchy_graph, learning_curves, strategy_shares, teacher_shares

    title = f"{algo} on {env}, seed {seed}"
    learning_curves(metrics, out / "learning_curves.png", title=title)
    strategy_shares(learner.memory, out / "strategies.png", title=title)
    if learner.memory.teacher_names:
        teacher_shares(learner.memory, out / "teachers.png", title=title)
    if uses_procedures:
        hierarchy_graph(summary["hierarchy"], list(env_obj.outcome_spaces), out / "hierarchy.png", title=title)
    if learner.models is not None:
        from ..chime.figures import hierarchy_figure, timeline_figure

        hierarchy_figure(learner.models, list(env_obj.outcome_spaces), out / "chime_hierarchy.png", title=title)
        timeline_figure(learner.models, episodes, out / "chime_timeline.png", title=title)
    return RunResult(out, summary, metrics)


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


def episodes_table(learner: Learner) -> pa.Table:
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
