"""Figures comparing runs: one colour per algorithm (with its variant) in every figure.

* :func:`curves`: test error per outcome space against episodes, mean over
  seeds (line) +- standard error of the mean (band), per algorithm;
* :func:`choice_over_time`: the share of each choice (strategy, teacher or
  task) among the episodes of each task in successive windows of episodes,
  seeds pooled;
* :func:`bars`: a value per task and algorithm, mean +- sem over seeds
  (the test sequence length);
* :func:`hierarchy`: the learned hierarchy, task -> the spaces its
  procedures use, edge width and label = share of its procedures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .draw import figure, save_figure

PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
           "#7f7f7f"]
"""Algorithm colours, in the order of the labels (sorted names) of a report."""

NEUTRAL = "#c7c7c7"
CHOICE_PALETTE = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c",
                  "#ccb974", "#64b5cd"]


def colours(labels: list[str]) -> dict[str, str]:
    """A fixed colour per label, by its rank among ``labels``."""
    return {label: PALETTE[i % len(PALETTE)] for i, label in enumerate(labels)}


def _ncol(names: list[str], width: int = 150) -> int:
    """Legend columns so that a row of entries fits in about ``width`` characters."""
    return max(1, min(len(names), 4, width // max(1, max(len(n) + 6 for n in names))))


def _wrap(label: str, width: int = 16) -> str:
    """A label broken into lines at '[' and ',' (algorithm [key=value,key=value])."""
    import textwrap

    parts = label.replace(" [", "\n[").replace(",", ",\n").split("\n")
    return "\n".join(line for p in parts for line in textwrap.wrap(p, width) or [""])


def _bottom_labels(axes, n: int) -> None:
    """Hide the unused panels of a grid; the lowest panel of each column shows the episode axis."""
    cols = axes.shape[1]
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for i, ax in enumerate(axes.flat[:n]):
        if i + cols >= n:
            ax.tick_params(labelbottom=True)
            ax.set_xlabel("episode")


def margins(fig, left: float, right: float, bottom: float, top: float, wspace: float = 0.25,
             hspace: float = 0.3) -> None:
    """Fixed margins in inches (tight_layout costs about a second per figure)."""
    w, h = fig.get_figwidth(), fig.get_figheight()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        wspace=wspace, hspace=hspace)


def _grid(n: int, cols: int = 3):
    cols = max(1, min(cols, n))
    return int(np.ceil(n / cols)), cols


def space_panels(n: int, width: float = 4.3, height: float = 3.2, extra: float = 0.0):
    """A figure with one panel per outcome space (3 columns), episodes shared on x: (fig, axes)."""
    rows, cols = _grid(n)
    fig = figure(figsize=(width * cols, height * rows + extra))
    return fig, fig.subplots(rows, cols, squeeze=False, sharex=True)


def style_space_panels(axes, spaces: list[str]) -> None:
    """Titles, error axis from 0, grid, episode and test error labels on the outer panels."""
    for ax, space in zip(axes.flat, spaces):
        ax.set_title(space)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    _bottom_labels(axes, len(spaces))
    for ax in axes[:, 0]:
        ax.set_ylabel("test error\n(normalised distance)")


def curves(series: dict[str, dict[str, tuple]], colour: dict[str, str], path: Path, title: str) -> Path:
    """``series[space][label] = (episodes, mean, sem, n_seeds)``: one panel per space."""
    spaces = list(series)
    fig, axes = space_panels(len(spaces), extra=0.6)
    for ax, space in zip(axes.flat, spaces):
        for label, (ep, mean, sem, n) in series[space].items():
            c = colour[label]
            ax.plot(ep, mean, "-", color=c, lw=1.8, label=f"{label} ({n} seed{'s' if n > 1 else ''})")
            band = np.nan_to_num(sem)
            ax.fill_between(ep, np.maximum(mean - band, 0), mean + band, color=c, alpha=0.2, lw=0)
    style_space_panels(axes, spaces)
    handles, names = axes.flat[0].get_legend_handles_labels()
    ncol = _ncol(names)
    nrows = int(np.ceil(len(names) / ncol))
    fig.legend(handles, names, loc="upper center", ncol=ncol, fontsize=9, frameon=False, bbox_to_anchor=(0.5, 1.0))
    fig.suptitle(f"{title}\nline: mean over seeds, band: +- standard error of the mean", fontsize=10, y=0.0,
                 va="bottom")
    margins(fig, 0.95, 0.15, 1.0, 0.45 + 0.2 * nrows, wspace=0.22, hspace=0.35)
    return save_figure(fig, path)


def _stack(ax, x: np.ndarray, by: dict[str, np.ndarray], choices: list[str], cc: dict[str, str]) -> None:
    """Stacked bars, one per window of episodes: the share of each choice."""
    width = (x[1] - x[0]) if len(x) > 1 else 1.0
    bottom = np.zeros(len(x))
    for k in choices:
        ax.bar(x, by[k], width, bottom=bottom, color=cc[k], lw=0)
        bottom = bottom + by[k]
    ax.set_ylim(0, 1)


def _choice_legend(fig, choices: list[str], cc: dict[str, str], what: str) -> int:
    """The legend above the panels, in as many columns as the figure's width holds (about 13 characters of
    9-point text per inch); returns its number of lines."""
    from matplotlib.patches import Patch

    ncol = _ncol(choices, min(110, int(fig.get_figwidth() * 13)))
    fig.legend([Patch(color=cc[k]) for k in choices], choices, loc="upper center", ncol=ncol, fontsize=9,
               frameon=False, title=what, title_fontsize=9)
    return int(np.ceil(len(choices) / ncol))


def choice_over_time(shares: dict[str, dict[str, tuple]], choices: list[str], colour: dict[str, str],
                     path: Path, title: str, what: str) -> Path:
    """``shares[label][task] = (window centres, {choice: share array})``: rows = algorithms, columns = tasks
    (a grid of one panel per algorithm when there is a single column)."""
    labels = list(shares)
    tasks = list(dict.fromkeys(t for per in shares.values() for t in per))
    cc = {c: CHOICE_PALETTE[i % len(CHOICE_PALETTE)] for i, c in enumerate(choices)}
    cc.update({c: NEUTRAL for c in choices if c.startswith("(")})      # "(no teacher)", "(no task)": grey
    if len(tasks) == 1:
        rows, cols = _grid(len(labels), 3)
        fig = figure(figsize=(max(4.4 * cols, 8.0 if len(choices) > 4 else 0.0), 2.6 * rows + 1.6))  # room for the legend
        axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
        for ax, label in zip(axes.flat, labels):
            _stack(ax, *shares[label][tasks[0]], choices, cc)
            ax.set_title(label, color=colour[label], fontsize=10)
        _bottom_labels(axes, len(labels))
        for ax in axes[:, 0]:
            ax.set_ylabel(f"share of {tasks[0]}")
        lines = _choice_legend(fig, choices, cc, what)
        fig.suptitle(title, fontsize=10, y=0.0, va="bottom")
        margins(fig, 0.8, 0.15, 0.9, 0.75 + 0.22 * lines, wspace=0.08, hspace=0.35)
        return save_figure(fig, path)
    margin, cols = 1.5, min(len(tasks), 5)
    blocks = int(np.ceil(len(tasks) / cols))          # rows of panels per algorithm (5 tasks to a row)
    fig = figure(figsize=(2.5 * cols + margin, (2.0 + 0.25 * (blocks > 1)) * len(labels) * blocks + 1.3))
    axes = fig.subplots(len(labels) * blocks, cols, squeeze=False, sharex=True, sharey=True)
    for r in range(len(labels)):
        for j in range(len(tasks), blocks * cols):     # the unused panels of each algorithm's last row
            axes[r * blocks + j // cols, j % cols].set_visible(False)
    for r, label in enumerate(labels):
        for i, task in enumerate(tasks):
            ax = axes[r * blocks + i // cols, i % cols]
            if task in shares[label]:
                _stack(ax, *shares[label][task], choices, cc)
            else:
                ax.text(0.5, 0.5, "not a task of\nthis algorithm", ha="center", va="center", fontsize=8,
                        color="#777777", transform=ax.transAxes)
                ax.set_ylim(0, 1)
            if r == 0 or blocks > 1:
                ax.set_title(task, fontsize=10)
            if i % cols == 0:
                ax.set_ylabel("share of episodes", fontsize=8)
    for c in range(cols):                              # the lowest panel of each column shows the episodes
        ax = [a for a in axes[:, c] if a.get_visible()][-1]
        ax.tick_params(labelbottom=True)
        ax.set_xlabel("episode")
    lines = _choice_legend(fig, choices, cc, what)
    fig.suptitle(title, fontsize=10, y=0.0, va="bottom")
    margins(fig, margin + 0.55, 0.15, 0.85, 0.75 + 0.22 * lines, wspace=0.08, hspace=0.12 + 0.25 * (blocks > 1))
    for r, label in enumerate(labels):
        top, bottom = axes[r * blocks, 0].get_position(), axes[r * blocks + blocks - 1, 0].get_position()
        fig.text(0.008, (bottom.y0 + top.y1) / 2, _wrap(label), ha="left", va="center", fontsize=9,
                 color=colour[label], fontweight="bold")
    return save_figure(fig, path)


def bars(values: dict[str, dict[str, list[float]]], colour: dict[str, str], path: Path, title: str,
         ylabel: str) -> Path:
    """``values[label][task] = per-seed values``: grouped bars, mean +- sem."""
    labels = list(values)
    tasks = list(dict.fromkeys(t for per in values.values() for t in per))
    fig = figure(figsize=(min(13.0, max(6.0, 0.45 * len(tasks) * max(1, len(labels)) + 2.5)), 4.4))
    ax = fig.subplots()
    width = 0.8 / max(1, len(labels))
    x = np.arange(len(tasks))
    for i, label in enumerate(labels):
        per = [values[label].get(t, []) for t in tasks]
        m = [np.mean(v) if v else np.nan for v in per]
        s = [np.std(v, ddof=1) / np.sqrt(len(v)) if len(v) > 1 else 0.0 for v in per]
        ax.bar(x + (i - (len(labels) - 1) / 2) * width, m, width, yerr=s, color=colour[label], label=label,
               capsize=3)
    slanted = sum(len(t) + 2 for t in tasks) > 11 * fig.get_figwidth()   # the names would overlap side by side
    ax.set_xticks(x, tasks, rotation=30 if slanted else 0, ha="right" if slanted else "center")
    ax.set_xlabel("task (outcome space)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0)
    ax.grid(axis="y", alpha=0.3)
    ncol = _ncol(labels, 120)
    lines = int(np.ceil(len(labels) / ncol))
    fig.legend(fontsize=9, frameon=False, loc="upper center", ncol=ncol)
    fig.suptitle(title, fontsize=10, y=0.0, va="bottom")
    margins(fig, 0.75, 0.15, 0.95 + slanted * 0.035 * max(map(len, tasks)), 0.2 + 0.22 * lines)
    return save_figure(fig, path)


def hierarchy_edges(hierarchy: dict[str, dict[str, float]], min_share: float = 0.0) -> dict[str, dict[str, float]]:
    """{task: {space: summed share of the task's procedure pairs ("spaceA,spaceB") that use space}}, from
    summary.json's ``hierarchy``; pairs below ``min_share`` are left out, and so are self-loops."""
    edges: dict[str, dict[str, float]] = {}
    for task, pairs in hierarchy.items():
        used = edges.setdefault(task, {})
        for pair, share in (pairs or {}).items():
            if float(share) < min_share:
                continue
            for space in dict.fromkeys(p.strip() for p in str(pair).split(",") if p.strip()):
                if space != task:
                    used[space] = used.get(space, 0.0) + float(share)
    return edges


def levels(edges: dict[str, dict[str, float]], nodes: list[str] = ()) -> dict[str, int]:
    """Level of each node: 0 when it uses nothing, else 1 + the highest level it uses; a cycle is broken at
    its weakest edge first."""
    import networkx as nx

    dag = nx.DiGraph()
    dag.add_nodes_from(dict.fromkeys([*nodes, *edges, *(s for used in edges.values() for s in used)]))
    dag.add_weighted_edges_from((t, s, w) for t, used in edges.items() for s, w in used.items() if s != t)
    while not nx.is_directed_acyclic_graph(dag):
        dag.remove_edge(*min(nx.find_cycle(dag), key=lambda e: dag.edges[e]["weight"]))
    level: dict[str, int] = {}
    for node in reversed(list(nx.topological_sort(dag))):
        level[node] = 1 + max((level[s] for s in dag.successors(node)), default=-1)
    return level


def layout(edges: dict[str, dict[str, float]], lv: dict[str, int]) -> dict[str, tuple[float, int]]:
    """(x, level) of each node: the top level sorted by name, each lower level by the mean x of the
    nodes that use it (fewer crossings)."""
    pos: dict[str, tuple[float, int]] = {}
    for level in sorted(set(lv.values()), reverse=True):
        names = sorted(n for n, l in lv.items() if l == level)

        def parents_x(n: str) -> float:
            xs = [pos[t][0] for t, used in edges.items() if n in used and t in pos]
            return sum(xs) / len(xs) if xs else 2.0

        names.sort(key=lambda n: (parents_x(n), n))
        for i, n in enumerate(names):
            pos[n] = ((i + 1) / (len(names) + 1), level)
    return pos


def hierarchy(graphs: dict[str, dict[str, dict[str, float]]], colour: dict[str, str], path: Path, title: str,
              empty: str = "no edge to draw") -> Path:
    """``graphs[label][task][space] = share``: one panel per algorithm, nodes by level, arrows task -> space;
    a panel without an edge says ``empty``."""
    from matplotlib.patches import FancyArrowPatch

    import textwrap

    labels = list(graphs)
    fig = figure(figsize=(max(7.0, 5.2 * len(labels)), 4.8))
    axes = fig.subplots(1, len(labels), squeeze=False)[0]
    drawn = []
    for ax, label in zip(axes, labels):
        lv = levels(graphs[label])
        top = max(lv.values()) if lv else 0
        ax.set_xlim(0, 1)
        ax.set_ylim(-0.5, top + 0.5)
        ax.set_yticks(range(top + 1), [f"level {i}" for i in range(top + 1)])
        ax.set_xticks([])
        ax.set_title("\n".join(textwrap.wrap(label, int(12 * fig.get_figwidth() / len(labels)))), color=colour[label],
                     fontsize=10)
        for side in ("top", "right", "bottom"):
            ax.spines[side].set_visible(False)
        drawn.append((ax, label, lv))
    fig.suptitle("\n".join(textwrap.wrap(title, int(14 * fig.get_figwidth()))), fontsize=10, y=0.0, va="bottom")
    fig.tight_layout(rect=(0, 0.5 / fig.get_figheight(), 1, 1))
    for ax, label, lv in drawn:        # after the layout: labels sit on the drawn arcs (display coordinates)
        edges = graphs[label]
        pos = layout(edges, lv)
        for task, used in edges.items():
            for space, share in used.items():
                if share <= 0 or space == task:
                    continue
                rad = 0.08 if lv[task] - lv[space] <= 1 else 0.3     # long edges bend away from short ones
                ax.add_patch(FancyArrowPatch(pos[task], pos[space], arrowstyle="-|>", mutation_scale=12,
                                             lw=0.5 + 4 * share, color=colour[label], alpha=0.75, shrinkA=16,
                                             shrinkB=16, connectionstyle=f"arc3,rad={rad}"))
                (x0, y0), (x1, y1) = ax.transData.transform([pos[task], pos[space]])
                # midpoint of matplotlib's arc3 Bezier: chord midpoint + rad / 2 * (dy, -dx)
                mid = ((x0 + x1) / 2 + rad / 2 * (y1 - y0), (y0 + y1) / 2 - rad / 2 * (x1 - x0))
                mx, my = ax.transData.inverted().transform(mid)
                ax.text(mx, my, f"{share:.0%}", fontsize=7, ha="center", va="center",
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        for n, (x, y) in pos.items():
            ax.text(x, y, n, ha="center", va="center", fontsize=9,
                    bbox=dict(boxstyle="round,pad=0.3", fc="#f2f2f2", ec="#555555"))
        if not any(share > 0 and space != task for task, used in edges.items() for space, share in used.items()):
            ax.text(0.5, top + 0.35, empty, ha="center", va="center", fontsize=9, color="#555555")
    return save_figure(fig, path)
