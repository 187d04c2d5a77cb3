"""Figures of a run: learning curves (test error per outcome space against episodes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from .draw import _pyplot, save_figure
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


def _shares_over_time(memory, codes: np.ndarray, labels: list[str], path: Path, title: str, what: str,
                      window: int | None) -> Path:
    """One panel per task: the share of each label (code) among the task's episodes, per window of episodes."""
    plt = _pyplot()
    n = memory.n
    names = memory.names
    tasks = [t for t in range(len(names)) if (memory.task[:n] == t).any()]
    window = window or max(100, n // 25)
    edges = np.arange(0, n + window, window)
    centres = 0.5 * (edges[:-1] + edges[1:])
    cols = max(1, min(3, len(tasks)))
    rows = max(1, int(np.ceil(len(tasks) / cols)))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False, sharex=True, sharey=True)
    colours = plt.get_cmap("tab10")
    for ax, t in zip(axes.flat, tasks):
        sel = memory.task[:n] == t
        episodes = np.flatnonzero(sel)
        totals = np.histogram(episodes, edges)[0]
        for c, label in enumerate(labels):
            counts = np.histogram(episodes[codes[:n][sel] == c], edges)[0]
            if counts.sum() == 0:
                continue
            share = np.where(totals > 0, counts / np.maximum(totals, 1), np.nan)
            ax.plot(centres, share, "-", color=colours(c % 10), label=label)
        ax.set_title(names[t])
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper right")
    for ax in axes.flat[len(tasks):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("episode")
    for ax in axes[:, 0]:
        ax.set_ylabel("share of the task's episodes")
    fig.suptitle((title + "\n" if title else "") + f"{what} chosen per task (windows of {window} episodes)",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def strategy_shares(memory, path: Path, title: str = "", window: int | None = None) -> Path:
    """One panel per task: the share of each strategy among the task's episodes over time."""
    return _shares_over_time(memory, memory.strategy, memory.strategy_names, path, title, "strategy", window)


def teacher_shares(memory, path: Path, title: str = "", window: int | None = None) -> Path:
    """One panel per task: the share of each (teacher, kind of imitation) -- or none: autonomous -- among the
    task's episodes over time."""
    n = memory.n
    teacher, strategy = memory.teacher[:n].astype(np.int64), memory.strategy[:n].astype(np.int64)
    pairs = sorted({(int(t), int(k)) for t, k in zip(teacher.tolist(), strategy.tolist()) if t >= 0})
    labels = [f"{memory.teacher_names[t]}:{memory.strategy_names[k]}" for t, k in pairs] + ["none (autonomous)"]
    code = {p: i for i, p in enumerate(pairs)}
    codes = np.array([code.get((t, k), len(pairs)) for t, k in zip(teacher.tolist(), strategy.tolist())],
                     dtype=np.int64)
    return _shares_over_time(memory, codes, labels, path, title, "teacher and kind", window)


def run_figures(out: Path, learner, summary: dict, metrics: pa.Table, run_table: dict) -> None:
    """The run's PNGs: learning curves, strategy (and teacher) shares, the hierarchy, CHIME's models."""
    from ..statistics import uses_procedures
    from .figures import hierarchy, hierarchy_edges

    algo, env, seed = run_table["algorithm"], run_table["env"], run_table["seed"]
    title = f"{algo} on {env}, seed {seed}"
    learning_curves(metrics, out / "learning_curves.png", title=title)
    strategy_shares(learner.memory, out / "strategies.png", title=title)
    if learner.memory.teacher_names:
        teacher_shares(learner.memory, out / "teachers.png", title=title)
    if uses_procedures(learner.memory):
        graphs = {"learned while exploring: P(best decomposition) >= 0.25": hierarchy_edges(summary["hierarchy_learned"], 0.25),
                  "test phase: share of the test goals >= 0.1": hierarchy_edges(summary["hierarchy"], 0.1)}
        hierarchy(graphs, {k: c for k, c in zip(graphs, ("#1f77b4", "#d62728"))}, out / "hierarchy.png",
                  f"{title}: hierarchy H, task -> the spaces of its procedures")
    if getattr(learner, "models", None) is not None:
        from .chime import hierarchy_figure, timeline_figure

        hierarchy_figure(learner.models, list(learner.env.outcome_spaces), out / "chime_hierarchy.png", title=title)
        timeline_figure(learner.models, run_table["episodes"], out / "chime_timeline.png", title=title)
    if "hierarchy_merged" in summary:
        from .chime import merged_hierarchy_figure

        merged_hierarchy_figure(summary["hierarchy_merged"], out / "hierarchy_merged.png", title=title)
