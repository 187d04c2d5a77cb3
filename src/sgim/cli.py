"""The ``sgim`` command line: run and resume experiments, sweeps (local or on a Dask cluster), results and
reports; list environments, algorithms and parameters.

Bad input gets one line on stderr naming the problem and exit code 2.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from .config import ConfigError, parse_overrides

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="sgim: robots that learn many control tasks of increasing complexity by intrinsic motivation.")


def die(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


@app.command()
def run(
    env: str = typer.Option(..., help="environment name (see `sgim envs`)"),
    algo: str = typer.Option(..., help="algorithm name (see `sgim algos`)"),
    episodes: int = typer.Option(25000, help="number of learning episodes"),
    seed: int = typer.Option(0, help="the run's seed: every random draw flows from it"),
    out: Path = typer.Option(..., help="run folder to create (must not exist or be empty, unless --resume)"),
    eval_every: int = typer.Option(1000, help="evaluate on the test goals every N episodes (and at 0 and the end)"),
    checkpoint_every: int = typer.Option(1000, help="save the whole state every N episodes (and at the end)"),
    resume: bool = typer.Option(False, "--resume", help="continue the run folder --out from its last good checkpoint"),
    set_: List[str] = typer.Option([], "--set", help="override a parameter: key=value (see `sgim params`)"),
    quiet: bool = typer.Option(False, help="no progress bar"),
) -> None:
    """Run one experiment and write its folder (config, checkpoints, episodes, metrics, summary, plot)."""
    from .envs import UnknownNameError
    from .store.checkpoint import CheckpointError
    from .experiments.run import RunFolderError, run_experiment, validate

    try:
        overrides = parse_overrides(set_)
        validate(env, algo, episodes, seed, eval_every, checkpoint_every)
    except (ConfigError, UnknownNameError) as e:
        die(str(e))
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    show = not quiet and sys.stderr.isatty()
    bar = Progress("[bold]{task.description}", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                   disable=not show, transient=True)
    with bar:
        job = bar.add_task(f"{algo} on {env}", total=episodes)
        tick = max(1, episodes // 200)

        def progress(done: int, total: int) -> None:
            if done % tick == 0 or done == total:
                bar.update(job, completed=done)

        try:
            result = run_experiment(env, algo, episodes, out, seed=seed, eval_every=eval_every,
                                    overrides=overrides, progress=progress, checkpoint_every=checkpoint_every,
                                    resume=resume, notify=lambda m: typer.echo(f"warning: {m}", err=True))
        except (ConfigError, UnknownNameError, RunFolderError, CheckpointError, FileNotFoundError) as e:
            die(str(e))
    s = result.summary
    if result.status == "already finished":
        typer.echo(f"{result.out} is already finished ({s['episodes']} episodes); nothing to do")
        return
    if result.resumed_from is not None:
        typer.echo(f"resumed from the checkpoint of episode {result.resumed_from}")
    typer.echo(f"{algo} on {env}, seed {seed}: {episodes} episodes in {s['wall_time_s']:.1f} s "
               f"({s['episodes_per_s']} episodes/s in training)")
    typer.echo("final test error: " + ", ".join(f"{k} {v:.3f}" for k, v in s["final_error"].items()))
    typer.echo(f"results: {result.out}/  plot: {result.out / 'learning_curves.png'}")


@app.command()
def sweep(
    file: Path = typer.Argument(..., help="sweep file (TOML, see sgim/experiments/sweep.py or the README)"),
    jobs: Optional[int] = typer.Option(None, help="local processes running at once (default: the number of cores)"),
    cluster: Optional[str] = typer.Option(None, help="address of a running Dask scheduler, e.g. tcp://host:8786"),
    cluster_timeout: float = typer.Option(5.0, help="seconds to wait for the Dask scheduler to answer"),
    out: Optional[Path] = typer.Option(None, help="output root instead of the file's sweep.out"),
    list_: bool = typer.Option(False, "--list", help="print every run folder and its state; run nothing"),
) -> None:
    """Run every combination of a sweep file, each as its own run folder; finished runs are skipped, unfinished resumed."""
    import os

    from .experiments.sweep import PlainDisplay, RichDisplay, SweepError, load_sweep, run_state, run_sweep

    if jobs is not None and jobs < 1:
        die(f"--jobs must be >= 1, got {jobs}")
    if cluster is not None and jobs is not None:
        die("--jobs is for local runs; a cluster's workers decide how many runs go at once")
    try:
        sw = load_sweep(file, out)
        if list_:
            for spec in sw.runs:
                typer.echo(f"{run_state(spec):7s}{spec.out}")
            return
        from rich.console import Console

        console = Console()
        display = RichDisplay(console) if sys.stdout.isatty() else PlainDisplay(typer.echo)
        typer.echo(f"sweep {file}: {len(sw.runs)} runs under {sw.out}/ on "
                   + (f"the Dask cluster {cluster}" if cluster else f"{jobs or os.cpu_count()} local processes"))
        outcome = run_sweep(sw, jobs=jobs, cluster=cluster, display=display, cluster_timeout=cluster_timeout)
    except SweepError as e:
        die(str(e))
    except KeyboardInterrupt:
        typer.echo("interrupted: run the same command again to resume the unfinished runs", err=True)
        raise typer.Exit(130)
    typer.echo(f"sweep finished: {len(outcome.finished)} run now, {len(outcome.skipped)} already finished, "
               f"{len(outcome.failed)} failed; results: sgim results {sw.out}")
    if outcome.failed:
        for label, error in outcome.failed.items():
            typer.echo(f"error: {label}: {error}", err=True)
        raise typer.Exit(1)


@app.command()
def results(
    root: Path = typer.Argument(..., help="folder holding run folders (a sweep's output root, or any folder)"),
    format_: str = typer.Option("table", "--format", help="table (mean +- sem over seeds), json or csv (records)"),
    curves: bool = typer.Option(False, help="json / csv: every evaluation, not only the final one"),
) -> None:
    """Final test error per space per (env, algorithm) over seeds, and episodes/s, of every finished run under ROOT."""
    import csv
    import json

    from .store.results import aggregate, find_runs, format_table, records

    if format_ not in ("table", "json", "csv"):
        die(f"--format must be table, json or csv, got {format_!r}")
    if not root.is_dir():
        die(f"no such folder: {root}")
    runs, unfinished = find_runs(root)
    if not runs:
        die(f"no finished run folder under {root}" + (f" ({len(unfinished)} unfinished)" if unfinished else ""))
    if unfinished:
        typer.echo(f"note: {len(unfinished)} unfinished run folder(s) left out", err=True)
    if format_ == "table":
        typer.echo(format_table(aggregate(runs)))
        return
    recs = records(runs, curves=curves)
    if format_ == "json":
        typer.echo(json.dumps(recs, indent=1))
    else:
        writer = csv.DictWriter(sys.stdout, fieldnames=list(recs[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(recs)


@app.command()
def report(
    root: Path = typer.Argument(..., help="folder holding finished run folders (e.g. a sweep's output root)"),
    goals: int = typer.Option(2, help="test goals per outcome space whose solutions are rendered"),
    out: Optional[Path] = typer.Option(None, help="report folder (default ROOT/report, rewritten each time)"),
) -> None:
    """Write ROOT/report/index.html: learning curves, strategy/task/teacher choice, sequence lengths,
    hierarchy, and renderings of the learner's test solutions (one PNG beside the page per figure)."""
    from .store.checkpoint import CheckpointError
    from .report.page import build_report

    if goals < 1:
        die(f"--goals must be >= 1, got {goals}")
    if not root.is_dir():
        die(f"no such folder: {root}")
    try:
        rep = build_report(root, out, goals, notify=lambda m: typer.echo(f"note: {m}", err=True))
    except (FileNotFoundError, CheckpointError) as e:
        die(str(e))
    typer.echo(f"wrote {rep.index} ({len(rep.figures)} figures"
               + (f"; skipped: {', '.join(rep.skipped)}" if rep.skipped else "") + ")")


@app.command()
def envs() -> None:
    """List the environments."""
    from .envs import ENVIRONMENTS

    for name, cls in ENVIRONMENTS.items():
        typer.echo(f"{name:20s} {cls.description}")


@app.command()
def algos() -> None:
    """List the algorithms."""
    from .algorithms import ALGORITHMS

    for name, a in ALGORITHMS.items():
        typer.echo(f"{name:12s} {a.description}")


_TEACHER_KEYS = {"spaces": "outcome spaces this teacher demonstrates", "kind": "action or procedure: what it demonstrates",
                 "demos": "demonstrations it holds per space (>= 1)", "cost": "cost of asking it (autonomous exploration: 1; > 0)"}


@app.command()
def params(
    algo: str = typer.Option("sagg-riac", help="algorithm whose preset to show"),
    env: str = typer.Option("arm-pen-joysticks", help="environment whose parameters to show"),
) -> None:
    """List every parameter (key, value for ENV and ALGO, meaning): what `--set key=value` accepts."""
    from .algorithms import resolve_config
    from .config import PARAMETERS, describe
    from .envs import UnknownNameError, env_class

    try:
        config = resolve_config(env, algo)
        table = {f"env.{k}": p for k, p in env_class(env).parameter_table().items()}
    except (ConfigError, UnknownNameError) as e:
        die(str(e))
    for key, value in config.items():
        p = PARAMETERS.get(key) or table.get(key)
        doc = describe(p) if p else _TEACHER_KEYS.get(key.rsplit(".", 1)[-1], "") if key.startswith("teacher.") else ""
        typer.echo(f"{key:28s} {str(value):22s} {doc}")


@app.command()
def render(
    out: Path = typer.Option(..., help="PNG file to write"),
    env: str = typer.Option("", help="environment name (not needed with --run)"),
    actions: str = typer.Option("", help="compound action: primitives separated by ';', parameters by ','"),
    demo: str = typer.Option("", help="instead of --actions: the scripted solver's action for this outcome space"),
    seed: int = typer.Option(0, help="seed of the demo target"),
    run: Optional[Path] = typer.Option(None, help="a run folder: render its learner's best means for --goal"),
    goal_space: str = typer.Option("", help="with --run: the outcome space of the goal"),
    goal: str = typer.Option("", help="with --run: the goal, coordinates separated by ','"),
    wav: Optional[Path] = typer.Option(None, help="also write the sounds the episode made to this WAV file"),
) -> None:
    """Draw one episode to a PNG (and, with --wav, write its sounds): given actions, a scripted demo, or
    what a trained learner (--run, from its last checkpoint) does for a goal."""
    import numpy as np

    from .envs import UnknownNameError, make_env

    title, marked = "", None
    try:
        if run is not None:
            e, a, title, marked = _learner_means(run, goal_space, goal)
        else:
            if not env:
                die("--env is needed (or --run)")
            e = make_env(env)
            if demo:
                a = e.demonstrate(demo, np.random.default_rng(seed))
            else:
                a = np.array([[float(x) for x in p.split(",")] for p in actions.split(";") if p.strip()])
                a = e.action_space.check_compound(a)
    except (UnknownNameError, ValueError) as err:
        die(str(err))
    from .report.episodes import render as draw, write_sound

    if wav is not None:
        try:
            write_sound(e, a, wav)
        except NotImplementedError:
            die(f"environment {e.name!r} makes no sound: --wav needs one that does (arm-sounds)")
        except ValueError as err:
            die(str(err))
    draw(e, a, out, title=title, goal=marked)
    typer.echo(f"wrote {out}" + (f" and {wav}" if wav is not None else ""))


def _learner_means(run: Path, space: str, goal: str):
    """(environment, compound action, title, (space, goal)): the run's learner, restored from its last good
    checkpoint, exploiting its best means for ``goal`` in ``space``."""
    import numpy as np

    from .store.checkpoint import CheckpointError, Checkpoints

    try:
        found = Checkpoints(run / "checkpoints").latest(lambda m: typer.echo(m, err=True))
    except CheckpointError as e:
        raise ValueError(str(e)) from None
    if found is None:
        raise ValueError(f"{run}: no checkpoint to restore a learner from (is it a run folder?)")
    learner = found[0]["learner"]
    spaces = learner.env.outcome_spaces
    if space not in spaces:
        raise ValueError(f"--goal-space: unknown outcome space {space!r}; spaces: {', '.join(spaces)}")
    try:
        g = np.array([float(x) for x in goal.split(",")])
    except ValueError:
        raise ValueError(f"--goal: expected {spaces[space].dim} numbers separated by ',', got {goal!r}") from None
    if g.shape != (spaces[space].dim,):
        raise ValueError(f"--goal: {space!r} has {spaces[space].dim} coordinates, got {g.size}")
    means = learner.exploit_means(space, g[None])[0]
    if means is None:
        raise ValueError(f"the learner of {run} knows no means for {space!r} yet")
    actions = means.actions
    if means.run is not None:                  # a closed-loop plan (CHIME): the actions it takes from the run's world
        actions = learner.exploit(space, g[None])[0]
        if actions is None:
            raise ValueError(f"the learner of {run} plans nothing for {space!r} = {goal}")
        how = "a closed-loop plan"
    else:
        how = f"a procedure ({means.procedure.label()})" if means.procedure is not None else "an action"
    title = (f"after {learner.memory.n} episodes, best means for {space} = ({', '.join(f'{v:.2f}' for v in g)}):\n"
             f"{len(actions)} primitive(s) from {how}")
    return learner.env, actions, title, (space, g)


def main() -> None:
    import os

    if os.getcwd() not in sys.path:   # --env module:Class finds a module in the current folder, as `python -m` does
        sys.path.append(os.getcwd())
    app()


if __name__ == "__main__":
    main()
