"""The ``sgim`` application: its command group, and the one place where errors become one line.

:class:`_Commands` turns the library's expected errors (configuration, run folder, damaged file, output
location, cluster: ``_expected()``) and every usage error into one line on stderr naming the problem and
exit code 2; an unexpected error keeps its traceback (it is a bug).  SIGINT and SIGTERM end a command with
exit code 130; a run stops at its next episode, its last checkpoint intact (:data:`INTERRUPTS`).
"""

from __future__ import annotations

import math
import re
import signal
import sys
from contextlib import contextmanager
import typer
from typer.core import TyperGroup

try:
    from typer import TyperException as _UsageError      # typer >= 0.2x has its own click
except ImportError:                                       # older typer: click's
    from click import ClickException as _UsageError

from ..config import ConfigError
from ..envs import UnknownNameError
from ..files import DamagedFileError, OutputError



def _expected() -> tuple[type[BaseException], ...]:
    from ..experiments.folder import RunFolderError
    from ..store.checkpoint import CheckpointError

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


def parse_success(items: list[str]) -> dict[str, float]:
    """``--success SPACE=THRESHOLD`` options as {space: raw threshold >= 0}; a malformed one exits 2."""
    out = {}
    for item in items:
        space, sep, value = item.partition("=")
        try:
            threshold = float(value)
        except ValueError:
            threshold = math.nan
        if not sep or not space or not threshold >= 0 or math.isinf(threshold):
            die(f"--success must be SPACE=THRESHOLD with a threshold >= 0 in the space's raw units, got {item!r}")
        if space in out:
            die(f"--success: {space!r} given more than once")
        out[space] = threshold
    return out


def check_success_spaces(thresholds: dict[str, float], spaces, where: str) -> None:
    """Exit 2 naming a ``--success`` space that is not among ``spaces`` (``where`` says whose they are)."""
    spaces = list(spaces)
    for space in thresholds:
        if space not in spaces:
            die(f"--success: unknown outcome space {space!r} ({where}: {', '.join(spaces)})")


def _warn(message: str) -> None:
    typer.echo(f"warning: {_one_line(message)}", err=True)
