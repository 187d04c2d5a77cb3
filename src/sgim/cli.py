"""The ``sgim`` command line: run and resume experiments, sweeps (local or on a Dask cluster), results and
reports; list environments, algorithms and parameters.

One place (:class:`_Commands`) turns the library's expected errors (configuration, run folder, damaged
file, output location, cluster: ``_expected()``) and every usage error into one line on stderr naming the
problem and exit code 2; an unexpected error keeps its traceback (it is a bug).  SIGINT and SIGTERM end a
command with exit code 130; a run stops at its next episode, its last checkpoint intact.
"""

from __future__ import annotations

import re
import signal
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import List, Optional

import typer
from typer.core import TyperGroup

try:
    from typer import TyperException as _UsageError      # typer >= 0.2x has its own click
except ImportError:                                       # older typer: click's
    from click import ClickException as _UsageError

from .config import ConfigError, parse_overrides
from .envs import UnknownNameError
from .files import DamagedFileError, OutputError


def _expected() -> tuple[type[BaseException], ...]:
    from .experiments.folder import RunFolderError
    from .store.checkpoint import CheckpointError

    return (ConfigError, UnknownNameError, RunFolderError, CheckpointError, OutputError, DamagedFileError)


class _Interrupts:
    """SIGINT and SIGTERM.  The first one sets ``requested``; KeyboardInterrupt is raised at once unless
    ``defer`` is set (a run polls ``requested`` after each episode), and at once at the second one."""

    def __init__(self) -> None:
        self.requested = False
        self.defer = False

    def __call__(self, signum, frame) -> None:
        first = not self.requested
        self.requested = True
        if not (self.defer and first):
            raise KeyboardInterrupt


INTERRUPTS = _Interrupts()


@contextmanager
def _signals():
    """INTERRUPTS handles SIGINT and SIGTERM for the body (in the main thread); the previous handlers after."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    INTERRUPTS.requested, INTERRUPTS.defer = False, False
    before = {s: signal.signal(s, INTERRUPTS) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def _one_line(message: str) -> str:
    """``message`` on one line, long quoted values cut (a 5000-digit number)."""
    message = " ".join(str(message).split())
    return re.sub(r"'([^']{40})[^']{20,}'", r"'\1...'", message)


def _usage(e) -> str:
    """A usage error (a bad or missing option, an unknown command) as one line naming the option."""
    ctx, param = getattr(e, "ctx", None), getattr(e, "param", None)
    opts = list(getattr(param, "opts", None) or [])
    message = e.format_message()
    if type(e).__name__ == "MissingParameter" and opts:
        message = f"missing option {'/'.join(opts)}"
    elif opts and not any(o in message for o in opts):
        message = f"{'/'.join(opts)}: {message}"
    return f"{ctx.command_path if ctx is not None else 'sgim'}: {_one_line(message)}"


class _Commands(TyperGroup):
    """The ``sgim`` group: expected errors and usage errors as one line and exit 2, interrupts as exit 130."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except _expected() as e:
            typer.echo(f"error: {_one_line(e)}", err=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            typer.echo("interrupted" + (": run the same command with --resume to continue from the last "
                                        "checkpoint" if ctx.invoked_subcommand == "run" else ""), err=True)
            raise typer.Exit(130) from None

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        with _signals():
            try:
                code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            except _UsageError as e:
                if e.format_message():              # (no arguments: the help was printed)
                    typer.echo(f"error: {_usage(e)}", err=True)
                code = getattr(e, "exit_code", 2)
            except typer.Abort:
                typer.echo("interrupted", err=True)
                code = 130
        code = code if isinstance(code, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code


app = typer.Typer(cls=_Commands, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="sgim: robots that learn many control tasks of increasing complexity by intrinsic motivation.")


def die(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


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
) -> None:
    """Run one experiment and write its folder (config, test goals, checkpoints, episodes, metrics, summary, plots)."""
    from .experiments.run import run_experiment, validate

    overrides = parse_overrides(set_)
    validate(env, algo, episodes, seed, eval_every, checkpoint_every)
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
    if INTERRUPTS.requested:        # interrupted during the last evaluation or the final writes
        raise KeyboardInterrupt
    s = result.summary
    if result.status == "already finished":
        typer.echo(f"{result.out} is already finished ({s['episodes']} episodes); nothing to do")
        return
    if result.resumed_from is not None:
        typer.echo(f"resumed from the checkpoint of episode {result.resumed_from}")
    typer.echo(f"{algo} on {env}, seed {seed}: {episodes} episodes in {s['wall_time_s']:.1f} s "
               f"({s['episodes_per_s']} episodes/s in training)")
    typer.echo("final test error: " + ", ".join(f"{k} {v:.3f}" if v is not None else f"{k} -"
                                                for k, v in s["final_error"].items()))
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

    from .experiments.display import PlainDisplay, RichDisplay
    from .experiments.sweep import check_cluster, load_sweep, run_state, run_sweep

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


def _warn(message: str) -> None:
    typer.echo(f"warning: {_one_line(message)}", err=True)


@app.command()
def results(
    root: Path = typer.Argument(..., help="folder holding run folders (a sweep's output root, or any folder)"),
    format_: str = typer.Option("table", "--format", help="table (mean +- sem over seeds), json or csv (records)"),
    curves: bool = typer.Option(False, help="json / csv: every evaluation, not only the final one"),
) -> None:
    """Final test error per space per (env, algorithm) over seeds, and episodes/s, of every finished run under ROOT
    (a run folder with a damaged file is left out with a warning naming the file)."""
    import csv
    import json

    from .store.results import aggregate, find_runs, format_table, records

    if format_ not in ("table", "json", "csv"):
        die(f"--format must be table, json or csv, got {format_!r}")
    if not root.is_dir():
        die(f"no such folder: {root}")
    runs, unfinished = find_runs(root, notify=_warn)
    if not runs:
        die(f"no finished run folder under {root}" + (f" ({len(unfinished)} unfinished)" if unfinished else ""))
    if unfinished:
        typer.echo(f"note: {len(unfinished)} unfinished run folder(s) left out", err=True)
    if format_ == "table":
        typer.echo(format_table(aggregate(runs)))
        return
    recs = records(runs, curves=curves)
    if format_ == "json":
        typer.echo(json.dumps(recs, indent=1, allow_nan=False))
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
    from .report.page import build_report

    if goals < 1:
        die(f"--goals must be >= 1, got {goals}")
    if not root.is_dir():
        die(f"no such folder: {root}")
    try:
        rep = build_report(root, out, goals, notify=lambda m: typer.echo(f"note: {_one_line(m)}", err=True))
    except FileNotFoundError as e:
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


MAGIC = {".png": (b"\x89PNG\r\n\x1a\n",), ".wav": (b"RIFF",)}


def _replaceable(path: Path, kind: str, force: bool) -> None:
    """Refuse to replace an existing file at ``path`` unless it is a ``kind`` file (a PNG or WAV as render
    writes) or ``force``; check that it can be written."""
    from .files import check_file_target

    check_file_target(path)
    if path.exists() and not force:
        if not path.is_file():
            die(f"{path} exists and is not a regular file; choose another file")
        with open(path, "rb") as f:
            head = f.read(8)
        if not any(head.startswith(m) for m in MAGIC[kind]):
            die(f"{path} exists and is not a {kind[1:].upper()} file; choose another file or give --force to replace it")


def _numbers(text: str, option: str, count: int | None = None) -> list[float]:
    import math

    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        die(f"{option}: expected {count or ''} numbers separated by ',', got {text!r}".replace("  ", " "))
    if not all(math.isfinite(v) for v in values):
        die(f"{option}: the numbers must be finite, got {text!r}")
    return values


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
    force: bool = typer.Option(False, "--force", help="replace --out (or --wav) even when it is not a PNG (WAV) file"),
) -> None:
    """Draw one episode to a PNG (and, with --wav, write its sounds): given actions, a scripted demo, or
    what a trained learner (--run, from its last checkpoint) does for a goal."""
    import numpy as np

    from .envs import make_env

    _replaceable(out, ".png", force)
    if wav is not None:
        _replaceable(wav, ".wav", force)
    title, marked = "", None
    if run is not None:
        e, a, title, marked = _learner_means(run, goal_space, goal)
    else:
        if not env:
            die("--env is needed (or --run)")
        e = make_env(env)
        if demo:
            if demo not in e.outcome_spaces:
                die(f"--demo: unknown outcome space {demo!r}; spaces: {', '.join(e.outcome_spaces)}")
            try:
                a = e.demonstrate(demo, np.random.default_rng(seed))
            except ValueError as err:
                die(f"--demo: {err}")
        else:
            rows = [_numbers(p, "--actions") for p in actions.split(";") if p.strip()]
            if not rows or len({len(r) for r in rows}) != 1:
                die(f"--actions: expected primitives of {e.action_space.dim} numbers each, separated by ';', "
                    f"got {actions!r}")
            try:
                a = e.action_space.check_compound(np.array(rows))
            except ValueError as err:
                die(f"--actions: {err}")
    from .report.episodes import render as draw, write_sound

    if wav is not None:
        try:
            write_sound(e, a, wav)
        except NotImplementedError:
            die(f"environment {e.name!r} makes no sound: --wav needs one that does (arm-sounds)")
        except ValueError as err:       # the episode made no sound
            die(str(err))
    draw(e, a, out, title=title, goal=marked)
    typer.echo(f"wrote {out}" + (f" and {wav}" if wav is not None else ""))


def _learner_means(run: Path, space: str, goal: str):
    """(environment, compound action, title, (space, goal)): the run's learner, restored from its last good
    checkpoint, exploiting its best means for ``goal`` in ``space``."""
    import numpy as np

    from .store.checkpoint import Checkpoints, holds_a_run

    found = Checkpoints(run / "checkpoints").latest(_warn, holds_a_run)
    if found is None:
        die(f"{run}: no checkpoint to restore a learner from (is it a run folder?)")
    learner = found[0]["learner"]
    spaces = learner.env.outcome_spaces
    if space not in spaces:
        die(f"--goal-space: unknown outcome space {space!r}; spaces: {', '.join(spaces)}")
    box = spaces[space]
    g = np.array(_numbers(goal, "--goal", box.dim))
    if g.shape != (box.dim,):
        die(f"--goal: {space!r} has {box.dim} coordinates, got {g.size}")
    if np.any(g < box.low) or np.any(g > box.high):
        die(f"--goal: {space!r} spans [{', '.join(f'{v:g}' for v in box.low)}] to "
            f"[{', '.join(f'{v:g}' for v in box.high)}], got {goal}")
    means = learner.exploit_means(space, g[None])[0]
    if means is None:
        die(f"the learner of {run} knows no means for {space!r} yet")
    actions = means.actions
    if means.run is not None:                  # a closed-loop plan (CHIME): the actions it takes from the run's world
        actions = learner.exploit(space, g[None])[0]
        if actions is None:
            die(f"the learner of {run} plans nothing for {space!r} = {goal}")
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
