"""``sgim run`` and ``sgim sweep``: a run folder, and many."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ..config import parse_overrides
from .app import INTERRUPTS, app, check_success_spaces, die, parse_success


@app.command()
def run(
    env: str = typer.Option(..., help="environment name (see `sgim envs`) or package.module:Class"),
    algo: str = typer.Option(..., help="algorithm name (see `sgim algos`)"),
    episodes: int = typer.Option(25000, help="number of learning episodes"),
    seed: int = typer.Option(0, help="the run's seed: every random draw flows from it"),
    out: Path = typer.Option(..., help="run folder to create (must not exist or be empty, unless --resume)"),
    eval_every: int = typer.Option(1000, help="evaluate on the test goals every N episodes (and at 0 and the end)"),
    checkpoint_every: int = typer.Option(1000, help="save the whole state every N episodes (and at the end)"),
    resume: bool = typer.Option(False, "--resume", help="continue the run folder --out from its last good checkpoint"),
    set_: List[str] = typer.Option([], "--set", help="override a parameter: key=value (see `sgim params`)"),
    goals: Optional[Path] = typer.Option(None, help="test goals to score the run on: a .npz of one (n, dim) array "
                                                    "per outcome space (default: the environment's)"),
    quiet: bool = typer.Option(False, help="no progress bar"),
    success: List[str] = typer.Option([], help="SPACE=THRESHOLD (raw units, repeatable): print the share of test "
                                               "goals reached within it at the end"),
) -> None:
    """Run one experiment and write its folder (config, test goals, checkpoints, episodes, metrics, summary, plots)."""
    from ..experiments.run import run_experiment, validate

    overrides = parse_overrides(set_)
    thresholds = parse_success(success)
    validate(env, algo, episodes, seed, eval_every, checkpoint_every)
    if thresholds:
        from ..algorithms import make_env_from, resolve_config

        check_success_spaces(thresholds, make_env_from(env, resolve_config(env, algo, overrides)).outcome_spaces,
                             f"the spaces of {env}")
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    show = not quiet and sys.stderr.isatty()
    bar = Progress("[bold]{task.description}", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                   disable=not show, transient=True)
    INTERRUPTS.defer = True         # a Ctrl-C stops the run after its current episode (see progress)
    with bar:
        job = bar.add_task(f"{algo} on {env}", total=episodes)
        tick = max(1, episodes // 200)

        def progress(done: int, total: int) -> None:
            if INTERRUPTS.requested:
                raise KeyboardInterrupt
            if done % tick == 0 or done == total:
                bar.update(job, completed=done)

        result = run_experiment(env, algo, episodes, out, seed=seed, eval_every=eval_every,
                                overrides=overrides, progress=progress, checkpoint_every=checkpoint_every,
                                resume=resume, notify=lambda m: typer.echo(f"warning: {m}", err=True),
                                test_goals=goals)
    if INTERRUPTS.requested:        # interrupted during the last evaluation or the final writes, which are done
        _say_result(result, f"{algo} on {env}, seed {seed}", episodes, thresholds)
        typer.echo(f"interrupted after the run finished: its files in {result.out} are complete", err=True)
        raise typer.Exit(130)
    _say_result(result, f"{algo} on {env}, seed {seed}", episodes, thresholds)


def _say_result(result, what: str, episodes: int, thresholds: dict[str, float]) -> None:
    """What a finished ``sgim run`` prints: its time, final test errors, success shares and where its files are."""
    s = result.summary
    if result.status == "already finished":
        typer.echo(f"{result.out} is already finished ({s['episodes']} episodes); nothing to do")
        return
    if result.resumed_from is not None:
        typer.echo(f"resumed from the checkpoint of episode {result.resumed_from}")
    typer.echo(f"{what}: {episodes} episodes in {s['wall_time_s']:.1f} s ({s['episodes_per_s']} episodes/s in training)")
    typer.echo("final test error: " + ", ".join(f"{k} {v:.3f}" if v is not None else f"{k} -"
                                                for k, v in s["final_error"].items()))
    if thresholds:
        from ..store.results import read_parquet
        from ..store.tables import success_share

        for k, share in success_share(read_parquet(result.out / "goal_distances.parquet"), thresholds).items():
            typer.echo(f"success within {thresholds[k]:g} of {k}: " + ("-" if share != share else f"{share:.2f}"))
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

    from ..experiments.display import PlainDisplay, RichDisplay
    from ..experiments.sweep import check_cluster, load_sweep, run_state, run_sweep

    if jobs is not None and jobs < 1:
        die(f"--jobs must be >= 1, got {jobs}")
    if cluster is not None and jobs is not None:
        die("--jobs is for local runs; a cluster's workers decide how many runs go at once")
    if cluster is not None:
        check_cluster(cluster, cluster_timeout)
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
    try:
        outcome = run_sweep(sw, jobs=jobs, cluster=cluster, display=display, cluster_timeout=cluster_timeout)
    except KeyboardInterrupt:
        typer.echo("interrupted: run the same command again to resume the unfinished runs", err=True)
        raise typer.Exit(130) from None
    typer.echo(f"sweep finished: {len(outcome.finished)} run now, {len(outcome.skipped)} already finished, "
               f"{len(outcome.failed)} failed; results: sgim results {sw.out}")
    if outcome.failed:
        for label, error in outcome.failed.items():
            typer.echo(f"error: {label}: {error}", err=True)
        raise typer.Exit(1)
