"""``sgim results``, ``report``, ``envs``, ``algos``, ``params``: what was run and what can be."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ..config import ConfigError
from .app import _one_line, _warn, app, check_success_spaces, die, parse_success


@app.command()
def results(
    root: Path = typer.Argument(..., help="folder holding run folders (a sweep's output root, or any folder)"),
    format_: str = typer.Option("table", "--format", help="table (mean +- sem over seeds), json or csv (records)"),
    curves: bool = typer.Option(False, help="json / csv: every evaluation, not only the final one"),
    success: List[str] = typer.Option([], help="SPACE=THRESHOLD (raw units, repeatable): the share of test goals "
                                               "reached within it"),
) -> None:
    """Final test error per space per (env, algorithm) over seeds, and episodes/s, of every finished run under ROOT
    (a run folder with a damaged file is left out with a warning naming the file)."""
    import csv
    import json

    from ..store.results import aggregate, find_runs, format_table, records

    if format_ not in ("table", "json", "csv"):
        die(f"--format must be table, json or csv, got {format_!r}")
    if not root.is_dir():
        die(f"no such folder: {root}" if not root.exists() else f"{root} is not a folder")
    thresholds = parse_success(success)
    runs, unfinished = find_runs(root, notify=_warn)
    if not runs:
        die(f"no finished run folder under {root}" + (f" ({len(unfinished)} unfinished)" if unfinished else ""))
    if unfinished:
        typer.echo(f"note: {len(unfinished)} unfinished run folder(s) left out", err=True)
    check_success_spaces(thresholds, dict.fromkeys(k for r in runs for k in r.summary.get("final_error", {})),
                         f"the spaces of the runs under {root}")
    if format_ == "table":
        typer.echo(format_table(aggregate(runs, success=thresholds)))
        return
    recs = records(runs, curves=curves, success=thresholds)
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
    from ..report.page import build_report

    if goals < 1:
        die(f"--goals must be >= 1, got {goals}")
    if not root.is_dir():
        die(f"no such folder: {root}" if not root.exists() else f"{root} is not a folder")
    try:
        rep = build_report(root, out, goals, notify=lambda m: typer.echo(f"note: {_one_line(m)}", err=True))
    except FileNotFoundError as e:
        die(str(e))
    typer.echo(f"wrote {rep.index} ({len(rep.figures)} figures"
               + (f"; skipped: {', '.join(rep.skipped)}" if rep.skipped else "") + ")")


@app.command()
def envs() -> None:
    """List the environments: built in, registered, and declared by installed packages (entry points)."""
    from ..envs import ENVIRONMENTS, UnknownNameError, entry_points, env_class

    for name, cls in ENVIRONMENTS.items():
        typer.echo(f"{name:20s} {cls.description}")
    for name, path in entry_points().items():
        if name not in ENVIRONMENTS:
            try:
                about = f"{env_class(name).description} (installed: {path})"
            except UnknownNameError as e:
                about = f"(installed, but not usable: {e})"
            typer.echo(f"{name:20s} {about}")


@app.command()
def algos() -> None:
    """List the algorithms."""
    from ..algorithms import ALGORITHMS

    for name, a in ALGORITHMS.items():
        typer.echo(f"{name:12s} {a.description}")


_TEACHER_KEYS = {"spaces": "outcome spaces this teacher demonstrates", "kinds": "what it can answer with: [action] or [action, procedure]",
                 "demos": "demonstrations it holds per space (>= 1)", "cost": "cost of asking it (autonomous exploration: 1; > 0)"}


@app.command()
def params(
    algo: str = typer.Option("sagg-riac", help="algorithm whose preset to show"),
    env: str = typer.Option("arm-pen-joysticks", help="environment whose parameters to show"),
) -> None:
    """List every parameter (key, value for ENV and ALGO, meaning): what `--set key=value` accepts."""
    from ..algorithms import resolve_config
    from ..config import PARAMETERS, describe
    from ..envs import UnknownNameError, env_class

    try:
        config = resolve_config(env, algo)
        table = {f"env.{k}": p for k, p in env_class(env).parameter_table().items()}
    except (ConfigError, UnknownNameError) as e:
        die(str(e))
    for key, value in config.items():
        p = PARAMETERS.get(key) or table.get(key)
        doc = describe(p) if p else _TEACHER_KEYS.get(key.rsplit(".", 1)[-1], "") if key.startswith("teacher.") else ""
        typer.echo(f"{key:28s} {str(value):22s} {doc}")
