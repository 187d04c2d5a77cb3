"""``sgim render``: one episode drawn to a PNG (and its sounds to a WAV)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .app import _warn, app, die


MAGIC = {".png": (b"\x89PNG\r\n\x1a\n",), ".wav": (b"RIFF",)}


def _replaceable(path: Path, kind: str, force: bool) -> None:
    """Refuse to replace an existing file at ``path`` unless it is a ``kind`` file (a PNG or WAV as render
    writes) or ``force``; check that it can be written."""
    from ..files import check_file_target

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

    from ..envs import make_env

    given = [name for name, value in (("--run", run is not None), ("--demo", bool(demo)), ("--actions", bool(actions)))
             if value]
    if len(given) > 1:
        die(f"{' and '.join(given)} both say what to draw: give one of --run, --demo, --actions")
    if run is not None and env:
        die("--env is taken from the run folder with --run: leave it out")
    if run is None and (goal_space or goal):
        die("--goal-space and --goal go with --run")
    if seed < 0:
        die(f"--seed must be >= 0, got {seed}")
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
    from ..report.episodes import render as draw, write_sound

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

    from ..store.checkpoint import Checkpoints, holds_a_run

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
