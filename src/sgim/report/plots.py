"""Figures of a run: learning curves (test error per outcome space against episodes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from .draw import figure, save_figure


def learning_curves(metrics: pa.Table, path: Path, title: str = "") -> Path:
    """One panel per outcome space: mean normalised test error (line) +- its std over test goals (band)."""
    data = metrics.to_pydict()
    spaces = list(dict.fromkeys(data["space"]))
    cols = min(3, len(spaces))
    rows = int(np.ceil(len(spaces) / cols))
    fig = figure(figsize=(4 * cols, 3 * rows))
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
    ep = np.asarray(data["episode"])
    err = np.asarray(data["error"])
    std = np.asarray(data["error_std"])
    sp = np.asarray(data["space"])
    for ax, space in zip(axes.flat, spaces):
        m = sp == space
        ax.plot(ep[m], err[m], "-o", ms=2.5, color="#1f77b4")
        ax.fill_between(ep[m], np.maximum(err[m] - std[m], 0), err[m] + std[m], alpha=0.2, color="#1f77b4")
        ax.set_title(space)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    from .figures import _bottom_labels

    _bottom_labels(axes, len(spaces))
    for ax in axes[:, 0]:
        ax.set_ylabel("test error\n(normalised distance)")
    fig.suptitle(title + "\nline: mean over test goals, band: +- std", fontsize=10)
    # fixed margins instead of tight_layout: as readable here, and a second less per run
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.9 / fig.get_figwidth(), right=0.98, bottom=0.5 / h, top=1 - 0.75 / h,
                        wspace=0.25, hspace=0.3)
    return save_figure(fig, path)
