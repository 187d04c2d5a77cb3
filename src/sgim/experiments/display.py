"""How a sweep shows its progress: one line per event, or rich progress bars on a terminal."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:
    from .workers import SweepOutcome

class PlainDisplay:
    """One line per event (when stdout is not a terminal)."""

    def __init__(self, echo: Callable[[str], None]) -> None:
        self.echo = echo
        self.total = 0
        self.done = 0

    def begin(self, total: int, skipped: list[str], todo: dict[str, str]) -> None:
        self.total, self.done = total, len(skipped)
        resume = sum(1 for s in todo.values() if s == "resume")
        self.echo(f"sweep: {total} runs: {len(skipped)} finished already, {resume} to resume, "
                  f"{len(todo) - resume} to start")

    def event(self, label: str, kind: str, done: int, total: int, text: str) -> None:
        if kind == "start":
            self.echo(f"start    {label}")
        elif kind == "note":
            self.echo(f"note     {label}: {text}")

    def finished(self, label: str, info: dict) -> None:
        self.done += 1
        how = f"resumed from episode {info['resumed_from']}, " if info.get("resumed_from") is not None else ""
        self.echo(f"done     {label} ({how}{info['seconds']:.1f} s) [{self.done}/{self.total}]")

    def failed(self, label: str, error: str) -> None:
        self.done += 1
        self.echo(f"FAILED   {label}: {error} [{self.done}/{self.total}]")

    def end(self, outcome: SweepOutcome) -> None:
        pass


class RichDisplay(PlainDisplay):
    """A rich progress display: one bar for the whole sweep and one per running run."""

    def __init__(self, console) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        super().__init__(console.print)
        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeRemainingColumn(), console=console)
        self.bars: dict[str, Any] = {}
        self.overall = None

    def begin(self, total, skipped, todo) -> None:
        super().begin(total, skipped, todo)
        self.progress.start()
        self.overall = self.progress.add_task("[bold]sweep (runs)", total=total, completed=len(skipped))

    def event(self, label, kind, done, total, text) -> None:
        if kind == "note":
            self.progress.console.print(f"note {label}: {text}")
            return
        if label not in self.bars:
            self.bars[label] = self.progress.add_task(label, total=total)
        self.progress.update(self.bars[label], completed=done, total=total)

    def _close(self, label: str) -> None:
        if label in self.bars:
            self.progress.remove_task(self.bars.pop(label))
        self.progress.advance(self.overall)

    def finished(self, label, info) -> None:
        self._close(label)
        how = f"resumed from {info['resumed_from']}, " if info.get("resumed_from") is not None else ""
        self.progress.console.print(f"done {label} ({how}{info['seconds']:.1f} s)")

    def failed(self, label, error) -> None:
        self._close(label)
        self.progress.console.print(f"[red]FAILED[/red] {label}: {error}")

    def end(self, outcome) -> None:
        self.progress.stop()
