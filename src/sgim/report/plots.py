"""Figures of a run: learning curves (test error per outcome space against episodes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from .draw import save_figure
from .figures import margins, space_panels, style_space_panels


def learning_curves(metrics: pa.Table, path: Path, title: str = "") -> Path:
    """One panel per outcome space: mean normalised test error (line) +- its std over test goals (band)."""
    data = metrics.to_pydict()
    spaces = list(dict.fromkeys(data["space"]))
    fig, axes = space_panels(len(spaces), 4.0, 3.0)
    ep = np.asarray(data["episode"])
    err = np.asarray(data["error"])
    std = np.asarray(data["error_std"])
    sp = np.asarray(data["space"])
    for ax, space in zip(axes.flat, spaces):
        m = sp == space
        ax.plot(ep[m], err[m], "-o", ms=2.5, color="#1f77b4")
        ax.fill_between(ep[m], np.maximum(err[m] - std[m], 0), err[m] + std[m], alpha=0.2, color="#1f77b4")
    style_space_panels(axes, spaces)
    fig.suptitle(title + "\nline: mean over test goals, band: +- std", fontsize=10)
    margins(fig, 0.9, 0.1, 0.5, 0.75)   # fixed margins: tight_layout would cost a second per run
    return save_figure(fig, path)
