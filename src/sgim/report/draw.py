"""Shared drawing helpers: pyplot on the Agg backend, figures outside pyplot, goal marks, atomic PNG saves."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import atomic_path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def mark_goal(ax, points, label: str = "goal") -> None:
    """A red cross at each (x, y) of ``points``: where the goal asks the hand, an object or a sound to be."""
    for k, (x, y) in enumerate(points):
        ax.plot(x, y, "X", color="#e31a1c", ms=12, mec="white", mew=0.8, zorder=20, label=label if k == 0 else None)


def figure(**kwargs):
    """A matplotlib Figure outside pyplot (no global state: safe in threads, no pyplot import)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def save_figure(fig, path: Path) -> Path:
    """Save a matplotlib figure atomically as PNG and close it (when pyplot manages it)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    if getattr(fig.canvas, "manager", None) is not None:
        _pyplot().close(fig)
    return path


__all__ = ["figure", "mark_goal", "save_figure"]
