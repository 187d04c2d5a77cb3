"""A run: environment + algorithm + parameters + seed, written to a folder.

    OUT/config.toml          the fully resolved configuration: [run], [overrides] (what was --set), [parameters]
    OUT/checkpoints/         ckpt-<episode>.npz: the whole state every checkpoint_every episodes and at the
                             end, the last two kept (see :mod:`sgim.store.checkpoint`)
    OUT/episodes.parquet     one row per episode: episode, strategy, teacher, task, goal,
                             reached (outcome in the goal's space, null if none), n_primitives,
                             competence, procedure (subgoal spaces) and subgoals (null if none)
    OUT/metrics.parquet      one row per (evaluation, space): episode, space, error, error_std,
                             error_raw, n_primitives, procedure_share
    OUT/summary.json         env, algorithm, seed, episodes, timings, final errors, test sequence
                             length, strategy shares, learned hierarchy, teacher shares and
                             demonstrations requested; written last: its presence marks a finished run
    OUT/learning_curves.png  test error per space against episodes
    OUT/strategies.png       share of each strategy per task over the run
    OUT/hierarchy.png        the learned hierarchy (when the algorithm uses procedures)
    OUT/teachers.png         share of each teacher per task over the run (when there are teachers)
    OUT/chime_hierarchy.png  CHIME: the discovered hierarchy of models (summary.json: discovered_models,
    OUT/chime_timeline.png   active_models); their competence and events over the run

An existing non-empty OUT is never overwritten.  With ``resume=True`` a run
folder continues from its newest good checkpoint (a corrupted one is reported
and the previous one used), a finished one is left as it is, and an absent
or empty OUT starts a new run.  A resumed run writes exactly the files of
the same run uninterrupted (summary.json apart from its timings).  Every file
is written atomically.
"""

from __future__ import annotations

import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..algorithms import algorithm, build_learner, make_env_from, resolve_config
from ..config import ConfigError, to_toml
from ..envs import env_class
from ..evaluation import evaluate, goals_for
from ..statistics import strategy_share, teacher_share
from ..learner import Learner
from ..store.checkpoint import CheckpointError, Checkpoints
from ..files import atomic_path, write_json, write_text

TIMINGS = ("wall_time_s", "train_time_s", "eval_time_s", "checkpoint_time_s", "episodes_per_s")
"""The summary.json keys that differ between a run and the same run resumed."""


class RunFolderError(ValueError):
    """The output folder cannot be used (it exists and is not empty, or belongs to another run)."""


@dataclass
class RunResult:
    """A run folder's results; ``status`` is "finished", "resumed" or "already finished"."""

    out: Path
    summary: dict
    metrics: pa.Table
    status: str = "finished"
    resumed_from: int | None = None


def check_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise RunFolderError(f"output folder {out} exists and is not empty; choose another --out or --resume it "
                             "(nothing was overwritten)")


def validate(env: str, algo: str, episodes: int, seed: int, eval_every: int, checkpoint_every: int = 1) -> None:
    env_class(env)
    algorithm(algo)
    for name, value, low in (("episodes", episodes, 1), ("eval_every", eval_every, 1), ("seed", seed, 0),
                             ("checkpoint_every", checkpoint_every, 1)):
        if int(value) < low:
            raise ConfigError(f"{name} must be >= {low}, got {value}")


def eval_points(episodes: int, every: int) -> list[int]:
    """Episode counts at which the learner is tested: 0, every, 2 * every, ..., and the last episode."""
    pts = list(range(0, episodes + 1, every))
    if pts[-1] != episodes:
        pts.append(episodes)
    return pts


def is_finished(out: Path) -> bool:
    return (Path(out) / "summary.json").is_file()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sgim")
    except PackageNotFoundError:
        return "unknown"


def _stderr(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def check_same_run(out: Path, run_table: dict, config: dict) -> None:
    """Raise RunFolderError when the run folder ``out`` was made with another env, algorithm, seed,
    episodes, eval_every or parameters than asked (its config.toml is the reference)."""
    try:
        saved = tomllib.loads((out / "config.toml").read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise RunFolderError(f"{out}/config.toml is unreadable ({e}); nothing was changed") from None
    old_run, old_params = saved.get("run", {}), saved.get("parameters", {})
    for key, value in run_table.items():
        if key != "checkpoint_every" and old_run.get(key) != value:
            raise RunFolderError(f"run folder {out} was made with {key} = {old_run.get(key)!r}, not {value!r}; "
                                 "give the same options to resume it (nothing was changed)")
    defaults = resolve_config(run_table["env"], run_table["algorithm"])
    for key in dict.fromkeys([*old_params, *config]):
        was = old_params.get(key, defaults.get(key))   # a key added since the run was made: its default then
        if was != config.get(key):
            raise RunFolderError(f"run folder {out} was made with {key} = {was!r}, not "
                                 f"{config.get(key)!r}; give the same options to resume it (nothing was changed)")


def clean_temporaries(out: Path) -> None:
    """Remove the half-written temporary files a killed run left (``.NAME.*.tmp``, see files.atomic_path)."""
    for folder in (out, out / "checkpoints"):
        if folder.is_dir():
            for p in folder.glob(".*.tmp"):
                p.unlink(missing_ok=True)


def read_result(out: Path, status: str = "already finished") -> RunResult:
    import json

    return RunResult(out, json.loads((out / "summary.json").read_text()), pq.read_table(out / "metrics.parquet"),
                     status)


def run_experiment(env: str, algo: str, episodes: int, out: str | Path, seed: int = 0, eval_every: int = 1000,
                   overrides: dict | None = None, progress: Callable[[int, int], None] | None = None,
                   checkpoint_every: int = 1000, resume: bool = False,
                   notify: Callable[[str], None] | None = None) -> RunResult:
    """Run ``algo`` on ``env`` for ``episodes`` episodes and write the run folder ``out``.

    ``progress(done, total)`` is called after each episode (after each batch with ``learner.batch`` > 1); ``notify(message)``
    reports a skipped corrupted checkpoint (default: a line on stderr)."""
    validate(env, algo, episodes, seed, eval_every, checkpoint_every)
    out = Path(out)
    notify = notify or _stderr
    config = resolve_config(env, algo, overrides)
    run_table = {"env": env, "algorithm": algo, "seed": int(seed), "episodes": int(episodes),
                 "eval_every": int(eval_every), "checkpoint_every": int(checkpoint_every)}
    checkpoints = Checkpoints(out / "checkpoints")
    start = None
    if resume and (out / "config.toml").is_file():
        check_same_run(out, run_table, config)
        if is_finished(out):
            return read_result(out)
        clean_temporaries(out)
        start = checkpoints.latest(notify)
        if start is None and checkpoints.files():
            notify(f"no good checkpoint in {out}/checkpoints; starting again from episode 0")
    elif resume and out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise RunFolderError(f"{out} is not a run folder (no config.toml); nothing was changed")
    else:
        check_out(out)

    if start is not None:
        root, _, _ = start
        learner, eval_env, state = root["learner"], root["eval_env"], root["run"]
        if not isinstance(learner, Learner) or not 0 < learner.episode <= episodes:
            raise CheckpointError(f"{start[2]} does not hold a learner of this run")
    else:
        learner = build_learner(algo, make_env_from(env, config), config, seed)
        eval_env = make_env_from(env, config)
        state = {"rows": [], "next_eval": 0, "pairs": {}, "timings": {"wall": 0.0, "eval": 0.0, "checkpoint": 0.0}}
        out.mkdir(parents=True, exist_ok=True)
        given = {k: config[k] for k in (overrides or {})}
        write_text(out / "config.toml", to_toml({"run": run_table, "overrides": given, "parameters": config}))
    resumed_from = learner.episode if start is not None else None

    goals = goals_for(eval_env)
    points = eval_points(episodes, eval_every)
    timings = state["timings"]
    meta = {"env": env, "algorithm": algo, "seed": int(seed), "sgim": _version()}
    t0 = time.perf_counter()
    wall0 = timings["wall"]
    while True:
        if state["next_eval"] < len(points) and learner.episode == points[state["next_eval"]]:
            te = time.perf_counter()
            scores = evaluate(learner, goals, eval_env)
            for space, s in scores.items():
                state["rows"].append([learner.episode, space, s.error, s.error_std, s.error_raw, s.n_primitives,
                                      s.procedure_share])
            state["pairs"] = {k: s.procedure_pairs for k, s in scores.items() if s.procedure_pairs}
            state["next_eval"] += 1
            timings["eval"] += time.perf_counter() - te
        done = learner.episode == episodes
        if learner.episode != resumed_from and (done or (learner.episode > 0 and learner.episode % checkpoint_every == 0)):
            tc = time.perf_counter()
            timings["wall"] = wall0 + (tc - t0)
            checkpoints.write(learner.episode, {"learner": learner, "eval_env": eval_env, "run": state}, meta)
            timings["checkpoint"] += time.perf_counter() - tc
        if done:
            break
        stop = min(episodes, (learner.episode // checkpoint_every + 1) * checkpoint_every,
                   points[state["next_eval"]] if state["next_eval"] < len(points) else episodes)
        learner.run(min(stop - learner.episode, learner.batch))   # one episode, or up to a batch (learner.batch)
        if progress is not None:
            progress(learner.episode, episodes)
    timings["wall"] = wall0 + (time.perf_counter() - t0)
    result = _write_results(out, learner, state, run_table)
    result.status = "resumed" if resumed_from is not None else "finished"
    result.resumed_from = resumed_from
    return result


def _write_results(out: Path, learner: Learner, state: dict, run_table: dict) -> RunResult:
    """episodes.parquet, metrics.parquet, the run's figures, then summary.json (the end marker)."""
    rows = state["rows"]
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
    episodes = run_table["episodes"]
    last = [r for r in rows if r[0] == episodes]
    t = state["timings"]
    train = t["wall"] - t["eval"] - t["checkpoint"]
    summary = {
        **{k: v for k, v in run_table.items() if k != "checkpoint_every"},
        "wall_time_s": round(t["wall"], 3),
        "train_time_s": round(train, 3),
        "eval_time_s": round(t["eval"], 3),
        "checkpoint_time_s": round(t["checkpoint"], 3),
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
        summary["hierarchy"] = state["pairs"]
    if getattr(learner, "models", None) is not None:   # a dynamic task set (CHIME): every model event, the final models
        summary["discovered_models"] = learner.models.summary()
        summary["active_models"] = learner.models.active_models()
    from ..report.plots import hierarchy_graph, learning_curves, strategy_shares, teacher_shares

    algo, env, seed = run_table["algorithm"], run_table["env"], run_table["seed"]
    title = f"{algo} on {env}, seed {seed}"
    learning_curves(metrics, out / "learning_curves.png", title=title)
    strategy_shares(learner.memory, out / "strategies.png", title=title)
    if learner.memory.teacher_names:
        teacher_shares(learner.memory, out / "teachers.png", title=title)
    if uses_procedures:
        hierarchy_graph(summary["hierarchy"], list(learner.env.outcome_spaces), out / "hierarchy.png", title=title)
    if getattr(learner, "models", None) is not None:
        from ..report.chime import hierarchy_figure, timeline_figure

        hierarchy_figure(learner.models, list(learner.env.outcome_spaces), out / "chime_hierarchy.png", title=title)
        timeline_figure(learner.models, run_table["episodes"], out / "chime_timeline.png", title=title)
    write_json(out / "summary.json", summary)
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
