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
    for ax in axes.flat[len(spaces):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("episode")
    for ax in axes[:, 0]:
        ax.set_ylabel("test error (normalised distance)")
    fig.suptitle(title + "\nline: mean over test goals, band: +- std", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
