"""A run: environment + algorithm + parameters + seed, written to a folder.

    OUT/config.toml          the fully resolved configuration: [run] (env, env_class for an environment found
                             by its import path, algorithm, options), [overrides] (what was --set), [parameters]
    OUT/test_goals.npz       the test goals the run is scored on (given, shipped or generated: sgim.evaluation)
    OUT/spaces.json          every outcome and context space's bounds (what normalised the errors)
    OUT/checkpoints/         ckpt-<episode>.npz: the whole state every checkpoint_every episodes and at the
                             end, the last two kept (see :mod:`sgim.store.checkpoint`)
    OUT/episodes.parquet     one row per episode: episode, strategy, teacher, task, goal,
                             reached (outcome in the goal's space, null if none), n_primitives,
                             competence, procedure (subgoal spaces) and subgoals (null if none), and
                             in an environment with context spaces ``context.<space>``: the context at reset
    OUT/metrics.parquet      one row per (evaluation, space): episode, space, error, error_std,
                             error_raw, n_primitives, procedure_share
    OUT/goal_distances.parquet  one row per (evaluation, space, test goal): episode, space, goal (its
                             index), seed (the reset it started from), error, error_raw: what a success
                             share within a raw threshold is computed from (``sgim results --success``)
    OUT/summary.json         env, algorithm, seed, episodes, timings, final errors, test sequence
                             length, strategy shares, the hierarchy (test phase ``hierarchy``; learned
                             while exploring ``hierarchy_learned``, and at every evaluation
                             ``hierarchy_learned_during_run``), teacher shares per (teacher, kind) and
                             demonstrations requested; written last: its presence marks a finished run
    OUT/learning_curves.png  test error per space against episodes
    OUT/strategies.png       share of each strategy per task over the run
    OUT/hierarchy.png        the hierarchy learned while exploring and the test phase's (with procedures)
    OUT/teachers.png         share of each teacher per task over the run (when there are teachers)
    OUT/chime_hierarchy.png  CHIME: the discovered hierarchy of models (summary.json: discovered_models,
    OUT/chime_timeline.png   active_models); their competence and events over the run
    OUT/hierarchy_merged.png sgim-saht: one H of model edges and procedure pairs (summary.json: hierarchy_merged)

An existing non-empty OUT is never overwritten.  With ``resume=True`` a run folder continues from its newest
good checkpoint (a corrupted one is reported and the previous one used), a finished one is left as it is, and
an absent or empty OUT starts a new run.  A resumed run writes exactly the files of the same run
uninterrupted (summary.json apart from its timings).  Every file is written atomically.
"""

from __future__ import annotations

import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pyarrow as pa

from ..algorithms import algorithm, build_learner, make_env_from, resolve_config, unused_keys
from ..config import ConfigError, integer, to_toml
from ..envs import Environment, env_class, env_reference
from ..evaluation import evaluate, test_goals as goal_sets
from ..report.plots import run_figures
from ..statistics import strategy_share, teacher_share, uses_procedures
from ..learner import Learner
from ..store.checkpoint import Checkpoints, CorruptCheckpointError, holds_a_run
from ..store.results import is_finished, read_parquet, read_summary
from ..store.tables import episodes_table, goal_distances_table, metrics_table, write_parquet
from ..files import DamagedFileError, check_folder, make_folder, write_json, write_text
from .folder import RunFolderError, check_same_run, clean_temporaries, config_digest, folder_lock, occupied, occupied_error

TIMINGS = ("wall_time_s", "train_time_s", "train_cpu_s", "eval_time_s", "checkpoint_time_s", "episodes_per_s")
"""The summary.json keys that differ between a run and the same run resumed."""

LIMITS = {"episodes": (1, 10 ** 8), "eval_every": (1, 10 ** 8), "checkpoint_every": (1, 10 ** 8),
          "seed": (0, 2 ** 63 - 1)}
"""Ranges of a run's options.  Memory grows with the episodes (about 1 kB each, benchmarks/results/scaling.md),
and episodes.parquet's list columns have 32-bit offsets: 10^8 episodes keeps both within reach."""


@dataclass
class RunState:
    """What a run carries besides its learner, saved in every checkpoint: the metrics rows so far
    (episode, space, error, error_std, error_raw, n_primitives, procedure_share), the index of the
    next evaluation, the last evaluation's procedure pairs, the hierarchy learned while exploring at
    each evaluation, and the seconds spent so far (wall; and the CPU seconds of training, which a shared
    machine inflates less)."""

    rows: list = field(default_factory=list)
    goal_rows: list = field(default_factory=list)
    next_eval: int = 0
    pairs: dict = field(default_factory=dict)
    learned: list = field(default_factory=list)
    wall_s: float = 0.0
    eval_s: float = 0.0
    checkpoint_s: float = 0.0
    train_cpu_s: float = 0.0


@dataclass
class RunResult:
    """A run folder's results; ``status`` is "finished", "resumed" or "already finished"."""

    out: Path
    summary: dict
    metrics: pa.Table
    status: str = "finished"
    resumed_from: int | None = None


def validate(env: str | Environment, algo: str, episodes: int, seed: int, eval_every: int,
             checkpoint_every: int = 1) -> None:
    """Check a run's options: known names, integers (numpy's too) in :data:`LIMITS` (TypeError or ConfigError
    naming the option)."""
    if not isinstance(env, Environment):
        env_class(env)
    algorithm(algo)
    for name, value in (("episodes", episodes), ("eval_every", eval_every), ("seed", seed),
                        ("checkpoint_every", checkpoint_every)):
        integer(name, value, *LIMITS[name])


def run_table_of(env: str | Environment, algo: str, seed: int, episodes: int, eval_every: int,
                 checkpoint_every: int) -> dict:
    """The ``[run]`` table of config.toml: the environment's name (and ``env_class``, what another process
    imports to find its class, when that is not the name: ``sgim.envs.env_reference``), the algorithm and
    the options."""
    cls = type(env) if isinstance(env, Environment) else env_class(env)
    table = {"env": cls.name, "algorithm": algo, "seed": int(seed), "episodes": int(episodes),
             "eval_every": int(eval_every), "checkpoint_every": int(checkpoint_every)}
    reference = env_reference(cls)
    if reference != cls.name:
        table["env_class"] = reference
    return table


def eval_point(i: int, episodes: int, every: int) -> int | None:
    """The episode count of the i-th test: 0, every, 2 * every, ..., and the last episode; None past it."""
    n = -(-episodes // every)
    return i * every if i < n else episodes if i == n else None


def _stderr(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def read_result(out: Path, status: str = "already finished") -> RunResult:
    """The results of the finished run folder ``out``; RunFolderError naming a file that cannot be read."""
    try:
        summary = read_summary(out)
        metrics = read_parquet(out / "metrics.parquet")
    except DamagedFileError as e:
        raise RunFolderError(f"{e}; nothing was changed") from None
    return RunResult(out, summary, metrics, status)


def _checkpoint_check(run_table: dict, digest: str, episodes: int):
    """``check(root, meta, path)`` for Checkpoints.latest: RunFolderError for a checkpoint of another run
    (env, algorithm, seed or configuration), CorruptCheckpointError for one that holds no learner of a run."""
    def check(root, meta: dict, path: Path) -> None:
        for key in ("env", "algorithm", "seed"):
            if key in meta and meta[key] != run_table[key]:
                raise RunFolderError(f"checkpoint {path} belongs to another run ({key} = {meta[key]!r}, not "
                                     f"{run_table[key]!r}); move it away (nothing was changed)")
        if "config" in meta and meta["config"] != digest:
            raise RunFolderError(f"checkpoint {path} belongs to another run (its configuration is not the one in "
                                 f"{path.parent.parent / 'config.toml'}); move it away (nothing was changed)")
        holds_a_run(root, meta, path)
        if not isinstance(root["run"], RunState) or root["learner"].episode > episodes:
            raise CorruptCheckpointError(f"{path}: does not hold a learner of this run")
    return check


def run_experiment(env: str | Environment, algo: str, episodes: int, out: str | Path, seed: int = 0,
                   eval_every: int = 1000, overrides: dict | None = None,
                   progress: Callable[[int, int], None] | None = None, checkpoint_every: int = 1000,
                   resume: bool = False, notify: Callable[[str], None] | None = None,
                   test_goals: dict | str | Path | None = None) -> RunResult:
    """Run ``algo`` on ``env`` (a name, ``package.module:Class``, or an environment object, whose parameters
    become the run's ``env.*`` keys) for ``episodes`` episodes and write the run folder ``out``.

    The run is scored on ``test_goals`` ({space: (n, dim)} or a ``.npz`` file) when given, else on the
    environment's (:func:`sgim.evaluation.goals_for`); they are written to ``OUT/test_goals.npz`` and a
    resumed run reads them there.  ``progress(done, total)`` is called after each episode (after each batch
    with ``learner.batch`` > 1); ``notify(message)`` reports a skipped corrupted checkpoint or a parameter the
    algorithm does not use (default: a line on stderr).  Everything is checked before anything is written:
    the options (TypeError, ConfigError), the environment's parameters and the test goals (ConfigError), the
    folder (RunFolderError, OutputError).  The folder is locked for the run's life (:func:`folder_lock`)."""
    validate(env, algo, episodes, seed, eval_every, checkpoint_every)
    if not isinstance(out, (str, Path)):
        raise TypeError(f"out must be a path, got {out!r}")
    if overrides is not None and not isinstance(overrides, dict):
        raise TypeError(f"overrides must be a dict of key: value, got {overrides!r}")
    if not isinstance(resume, bool):
        raise TypeError(f"resume must be True or False, got {resume!r}")
    for name, f in (("progress", progress), ("notify", notify)):
        if f is not None and not callable(f):
            raise TypeError(f"{name} must be a function (or None), got {f!r}")
    out = Path(out)
    notify = notify or _stderr
    run_table = run_table_of(env, algo, seed, episodes, eval_every, checkpoint_every)
    if isinstance(env, Environment):
        overrides = _object_overrides(env, overrides)
    reference = run_table.get("env_class", run_table["env"])
    config = resolve_config(reference, algo, overrides)
    for key in unused_keys(algo, overrides or {}):
        notify(f"{key} is not used by {algo}; it is recorded in config.toml but changes nothing")
    eval_env = make_env_from(reference, config)         # the environment's own checks, before anything is written
    given = _given_goals(test_goals, eval_env)
    check_folder(out)
    built = None                                        # a new run: what the pair needs (teachers, spaces)
    if not (out / "config.toml").exists():
        built = build_learner(algo, make_env_from(reference, config), config, seed)
    if (out / "config.toml").exists() and not resume:
        raise occupied_error(out)
    if not (out / "config.toml").exists() and out.is_dir() and occupied(out):
        raise (RunFolderError(f"{out} is not a run folder (no config.toml); nothing was changed") if resume
               else occupied_error(out))
    make_folder(out)
    with folder_lock(out):
        return _run_locked(reference, algo, out, config, run_table, overrides, progress, resume, notify,
                           eval_env, given, built)


def _object_overrides(env: Environment, overrides: dict | None) -> dict:
    """The ``env.*`` keys of an environment object's parameters that differ from its class's defaults, with
    ``overrides``; ConfigError when ``overrides`` sets ``env.*`` keys too."""
    overrides = dict(overrides or {})
    if any(k.startswith("env.") for k in overrides):
        raise ConfigError("env.* parameters go to the environment when an environment object is given")
    defaults = type(env).default_parameters()
    overrides.update({f"env.{k}": v for k, v in env.parameters().items() if v != defaults.get(k)})
    return overrides


def _given_goals(goals, env: Environment) -> tuple[dict, str] | None:
    """(goals, source) of the test goals given to a run, checked against ``env``; None when none are given."""
    if goals is None:
        return None
    if isinstance(goals, (str, Path)):
        return goal_sets.read(goals, env), "given"
    if isinstance(goals, dict):
        return goal_sets.check(goals, env, "test_goals"), "given"
    raise TypeError(f"test_goals must be a dict of goal arrays or a .npz path, got {goals!r}")


def _folder_goals(out: Path, env: Environment, given) -> tuple[dict, str]:
    """The goals a resumed run is scored on: its folder's test_goals.npz (RunFolderError when other goals are
    given now), or, in a folder made before runs recorded them, the environment's."""
    path = out / goal_sets.FILE
    if not path.exists():
        return given or (goal_sets.goals_for(env), goal_sets.source(env))
    try:
        goals = goal_sets.read(path, env)
    except ConfigError as e:
        raise RunFolderError(f"{e}; nothing was changed") from None
    if given is not None and goal_sets.digest(given[0]) != goal_sets.digest(goals):
        raise RunFolderError(f"run folder {out} was scored on other test goals ({path}); give the same ones or "
                             "none to resume it (nothing was changed)")
    return goals, "folder"


def _start(env, algo, out: Path, config: dict, run_table: dict, overrides, resume, notify, eval_env, given,
           built=None):
    """(learner, eval_env, state, config digest, episode resumed from or None, (goals, source)) of the locked
    folder ``out``, or a RunResult when it is finished already; a new run writes config.toml, its test goals
    and its spaces' bounds (spaces.json)."""
    checkpoints = Checkpoints(out / "checkpoints")
    kept = None                        # a resumed folder's goals: what it is scored on, even from episode 0
    if (out / "config.toml").exists():
        if not resume:
            raise occupied_error(out)
        saved = check_same_run(out, run_table, config)
        goals = kept = _folder_goals(out, eval_env, given)
        if is_finished(out):
            return read_result(out)
        clean_temporaries(out)
        digest = config_digest(saved)
        start = checkpoints.latest(notify, _checkpoint_check(run_table, digest, run_table["episodes"]))
        if start is not None:
            root = start[0]
            return (root["learner"], root["eval_env"], root["run"], digest, root["learner"].episode,
                    goals)
        if checkpoints.files():
            notify(f"no good checkpoint in {out}/checkpoints; starting again from episode 0")
    elif occupied(out):
        raise occupied_error(out)
    learner = built if built is not None else build_learner(algo, make_env_from(env, config), config, run_table["seed"])
    goals = kept or given or (goal_sets.goals_for(eval_env), goal_sets.source(eval_env))
    clean_temporaries(out)
    set_keys = {k: config[k] for k in (overrides or {})}
    text = to_toml({"run": run_table, "overrides": set_keys, "parameters": config})
    write_text(out / "config.toml", text)
    goal_sets.save(out / goal_sets.FILE, goals[0])
    write_json(out / "spaces.json", spaces_record(eval_env))
    return learner, eval_env, RunState(), config_digest(tomllib.loads(text)), None, goals


def spaces_record(env: Environment) -> dict:
    """Every outcome and context space's bounds and meaning (spaces.json: what normalised the run's errors,
    e.g. bounds an environment measured)."""
    return {f"{kind}_spaces": {k: {"low": s.low.tolist(), "high": s.high.tolist(), "description": s.description}
                               for k, s in spaces.items()}
            for kind, spaces in (("outcome", env.outcome_spaces), ("context", env.context_spaces))}


def _run_locked(env, algo, out: Path, config: dict, run_table: dict, overrides, progress, resume, notify,
                eval_env, given, built=None) -> RunResult:
    started = _start(env, algo, out, config, run_table, overrides, resume, notify, eval_env, given, built)
    if isinstance(started, RunResult):
        return started
    learner, eval_env, state, digest, resumed_from, (goals, source) = started
    episodes, eval_every, checkpoint_every = run_table["episodes"], run_table["eval_every"], run_table["checkpoint_every"]
    checkpoints = Checkpoints(out / "checkpoints")
    meta = {"env": run_table["env"], "algorithm": algo, "seed": run_table["seed"], "config": digest}
    t0 = time.perf_counter()
    wall0 = state.wall_s
    while True:
        if learner.episode == eval_point(state.next_eval, episodes, eval_every):
            te = time.perf_counter()
            scores = evaluate(learner, goals, eval_env)
            if not hasattr(state, "goal_rows"):   # a checkpoint written before the per-goal distances
                state.goal_rows = []
            for space, s in scores.items():
                state.rows.append([learner.episode, space, s.error, s.error_std, s.error_raw, s.n_primitives,
                                   s.procedure_share])
                state.goal_rows.append([learner.episode, space, s.seeds.tolist(), s.distances.tolist(), s.raw.tolist()])
            state.pairs = {k: s.procedure_pairs for k, s in scores.items() if s.procedure_pairs}
            state.learned.append({"episode": learner.episode, "hierarchy": learner.hierarchy.table(learner.tasks)})
            state.next_eval += 1
            state.eval_s += time.perf_counter() - te
        done = learner.episode == episodes
        if learner.episode != resumed_from and (done or (learner.episode > 0 and learner.episode % checkpoint_every == 0)):
            tc = time.perf_counter()
            state.wall_s = wall0 + (tc - t0)
            checkpoints.write(learner.episode, {"learner": learner, "eval_env": eval_env, "run": state}, meta)
            state.checkpoint_s += time.perf_counter() - tc
        if done:
            break
        test = eval_point(state.next_eval, episodes, eval_every)
        stop = min(episodes, (learner.episode // checkpoint_every + 1) * checkpoint_every,
                   test if test is not None else episodes)
        tr = time.process_time()
        learner.run(min(stop - learner.episode, learner.batch))   # one episode, or up to a batch (learner.batch)
        state.train_cpu_s += time.process_time() - tr
        if progress is not None:
            progress(learner.episode, episodes)
    state.wall_s = wall0 + (time.perf_counter() - t0)
    result = _write_results(out, learner, state, run_table, goals)
    result.status = "resumed" if resumed_from is not None else "finished"
    result.resumed_from = resumed_from
    return result


def _write_results(out: Path, learner: Learner, state: RunState, run_table: dict, goals: dict) -> RunResult:
    """episodes.parquet, metrics.parquet, the run's figures, then summary.json (the end marker)."""
    metrics = metrics_table(state.rows)
    write_parquet(out / "episodes.parquet", episodes_table(learner))
    write_parquet(out / "metrics.parquet", metrics)
    write_parquet(out / "goal_distances.parquet", goal_distances_table(getattr(state, "goal_rows", [])))
    summary = _summary(learner, state, run_table, goals)
    run_figures(out, learner, summary, metrics, run_table)
    write_json(out / "summary.json", summary)
    return RunResult(out, summary, metrics)


def _summary(learner: Learner, state: RunState, run_table: dict, goals: dict) -> dict:
    """summary.json: the run, its timings, the final test (errors, sequence lengths, procedure shares), what the
    learner chose, the test goals' digest, and the hierarchy or the discovered models where there are."""
    episodes = run_table["episodes"]
    last = [r for r in state.rows if r[0] == episodes]
    train = state.wall_s - state.eval_s - state.checkpoint_s
    memory = learner.memory
    summary = {
        **{k: v for k, v in run_table.items() if k != "checkpoint_every"},
        "wall_time_s": round(state.wall_s, 3),
        "train_time_s": round(train, 3),
        "train_cpu_s": round(state.train_cpu_s, 3),
        "eval_time_s": round(state.eval_s, 3),
        "checkpoint_time_s": round(state.checkpoint_s, 3),
        "episodes_per_s": round(episodes / train, 1) if train > 0 else None,
        "final_error": {r[1]: r[2] for r in last},
        "final_error_raw": {r[1]: r[4] for r in last},
        "test_sequence_length": {r[1]: r[5] for r in last},
        "test_procedure_share": {r[1]: r[6] for r in last},
        "strategy_share": strategy_share(memory),
        "test_goals": {"digest": goal_sets.digest(goals), "goals": {k: len(v) for k, v in goals.items()},
                       **({"start_seeds": sorted(goals.seeds)} if getattr(goals, "seeds", None) else {})},
    }
    if memory.teacher_names:
        summary["teacher_share"] = teacher_share(memory)
        summary["demonstrations_requested"] = int((memory.teacher[: memory.n] >= 0).sum())
    if uses_procedures(learner.memory):
        summary["hierarchy"] = state.pairs                                     # test phase (sgim.hierarchy)
        summary["hierarchy_learned"] = learner.hierarchy.table(learner.tasks)   # learned while exploring
        summary["hierarchy_learned_during_run"] = state.learned
    if getattr(learner, "models", None) is not None:   # a dynamic task set (CHIME): every model event, the final models
        summary["discovered_models"] = learner.models.summary()
        summary["active_models"] = learner.models.active_models()
    if hasattr(learner.models, "merged_hierarchy"):   # sgim-saht: H of the models and the procedures in one
        summary["hierarchy_merged"] = learner.models.merged_hierarchy(learner, state.pairs)
    return summary
