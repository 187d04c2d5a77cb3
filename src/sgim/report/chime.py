"""Figures of a CHIME run: the discovered hierarchy and the timeline of discoveries; sgim-saht's merged H (PNG, in the run folder)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .draw import _pyplot, save_figure
from .figures import levels
from ..chime.models import ACTIONS, started

_EVENTS = {"discovered": ("o", "#2ca02c"), "refined": ("D", "#1f77b4"), "controllable": ("*", "#ff7f0e"),
           "dropped": ("X", "#d62728")}


def _model_edges(active: list, spaces: list[str]) -> tuple[list, list, dict]:
    """Per active model its arrow output -> input (with the model), an arrow output -> each context observable
    it must reach first, and the other contexts noted under the output."""
    solid, dotted, notes = [], [], {}
    for m in active:
        spec = m.spec
        solid.append((spec.output, spec.input, m))
        for c in spec.context:
            k = started(c)
            if k in spaces and k != spec.output:
                dotted.append((spec.output, k))
            else:
                notes.setdefault(spec.output, []).append(c)
    return solid, dotted, notes


def hierarchy_figure(models, spaces: list[str], path: Path, title: str = "") -> Path:
    """The hierarchy H of the active models: an arrow output -> input per model (solid, labelled with its
    competence and discovery episode) and output -> context observable (dotted); other contexts listed
    under the output.  Primitives at the bottom, each space above what it uses; spaces without a model
    are grey."""
    import networkx as nx

    plt = _pyplot()
    active = [m for m in models.models if m.active]
    nodes = [ACTIONS] + list(spaces)
    solid, dotted, notes = _model_edges(active, spaces)
    edges: dict[str, dict[str, float]] = {}
    for a, b in [(a, b) for a, b, _ in solid if a != b] + dotted:
        edges.setdefault(a, {})[b] = 1.0
    level = levels(edges, nodes)   # primitives 0, a space one above the highest space it uses
    g = nx.DiGraph()
    for n in nodes:
        g.add_node(n, level=level[n])
    pos = nx.multipartite_layout(g, subset_key="level", align="horizontal", scale=1.0)
    widest = max(list(level.values()).count(v) for v in set(level.values()))
    fig, ax = plt.subplots(figsize=(max(9.0, 2.3 * widest), 7.5))
    modelled = {m.spec.output for m in active} | {ACTIONS}
    for n, (x, y) in pos.items():
        ok = n in modelled
        colour = "#fde0c5" if n == ACTIONS else ("#deebf7" if ok else "#f0f0f0")
        edge = "#e6550d" if n == ACTIONS else ("#3182bd" if ok else "#bdbdbd")
        ctl = "\n(controllable)" if n in models.controllable else ""
        ax.text(x, y, n + ctl, ha="center", va="center", fontsize=9, color="#222" if ok else "#999",
                bbox=dict(boxstyle="round,pad=0.5", fc=colour, ec=edge, lw=1.5), zorder=3)
        if n in notes:
            ax.text(x, y - 0.09, "context: " + ", ".join(notes[n]), ha="center", va="top", fontsize=7,
                    color="#555", zorder=3)
    for a, b, m in solid:
        (x0, y0), (x1, y1) = pos[a], pos[b]
        ax.annotate("", xy=(x1, y1 + 0.04), xytext=(x0, y0 - 0.04), zorder=2,
                    arrowprops=dict(arrowstyle="-|>", color="#444", lw=1.6, shrinkA=8, shrinkB=8,
                                    connectionstyle="arc3,rad=0.06"))
        form = "change" if m.spec.relative else "value"
        ax.text(0.65 * x0 + 0.35 * x1 + 0.01, 0.65 * y0 + 0.35 * y1, f"#{m.id} {form}\ncomp {m.competence:.2f}\nfrom ep {m.created}",
                fontsize=7, color="#333", ha="left", va="center", zorder=4,
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    for a, b in dotted:
        (x0, y0), (x1, y1) = pos[a], pos[b]
        ax.annotate("", xy=(x1, y1 + 0.04), xytext=(x0, y0 - 0.04), zorder=1,
                    arrowprops=dict(arrowstyle="-|>", color="#9e9ac8", lw=1.2, ls=":", shrinkA=8, shrinkB=8,
                                    connectionstyle="arc3,rad=-0.12"))
    ys = [y for _, y in pos.values()]
    xs = [x for x, _ in pos.values()]
    ax.set_xlim(min(xs) - 0.35, max(xs) + 0.35)
    ax.set_ylim(min(ys) - 0.25, max(ys) + 0.2)
    ax.set_axis_off()
    ax.set_title((title + "\n" if title else "") + "discovered hierarchy: output -> input (solid), "
                 "-> context it must reach first (dotted)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def timeline_figure(models, episodes: int, path: Path, title: str = "") -> Path:
    """Top: each model's competence at every analysis (one line per model, dashed once dropped), with the keep
    and controllable thresholds.  Bottom: the events (discovered, refined, controllable, dropped) per
    output space against episodes."""
    plt = _pyplot()
    p = models.params
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    outputs = list(dict.fromkeys([m.spec.output for m in models.models]))
    colours = plt.get_cmap("tab10")
    for m in models.models:
        ep, comp = np.array(m.history, dtype=float).T if m.history else (np.zeros(0), np.zeros(0))
        c = colours(outputs.index(m.spec.output) % 10)
        top.plot(ep, comp, "-" if m.active else "--", color=c, lw=1.4 if m.active else 0.9,
                 label=f"#{m.id} {m.spec.label()}" if m.active else None)
    top.axhline(p.keep_competence, color="#999", lw=0.8, ls=":")
    top.axhline(p.controllable_competence, color="#666", lw=0.8, ls="--")
    top.text(episodes, p.keep_competence, " keep", fontsize=7, va="center", color="#777")
    top.text(episodes, p.controllable_competence, " controllable", fontsize=7, va="center", color="#555")
    top.set_ylim(0, 1)
    top.set_ylabel("model competence")
    top.grid(alpha=0.3)
    if any(m.active for m in models.models):
        top.legend(fontsize=7, loc="lower right", title="active models (dashed: dropped)", title_fontsize=7)
    rows = {o: i for i, o in enumerate(outputs)}
    for e in models.events:
        marker, colour = _EVENTS[e["event"]]
        bottom.scatter([e["episode"]], [rows[e["output"]]], marker=marker, s=70, color=colour, zorder=3,
                       edgecolors="black", linewidths=0.4)
    for kind, (marker, colour) in _EVENTS.items():
        bottom.scatter([], [], marker=marker, color=colour, label=kind, edgecolors="black", linewidths=0.4)
    bottom.set_yticks(range(len(outputs)))
    bottom.set_yticklabels(outputs, fontsize=8)
    bottom.set_ylim(-0.7, max(len(outputs) - 0.3, 0.7))
    bottom.set_xlim(0, max(episodes, 1))
    bottom.set_xlabel("episode")
    bottom.grid(alpha=0.3)
    bottom.legend(fontsize=7, loc="lower right", ncol=4)
    fig.suptitle((title + "\n" if title else "") + "timeline of discoveries", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def merged_edges(merged: dict) -> dict[str, dict[str, float]]:
    """{task: {space: weight}} of summary.json's ``hierarchy_merged``: 1 for a model edge, else the larger of the
    procedures' summed P(best decomposition) and share of the test goals of the pairs that use the space."""
    return {task: {space: max(float(e.get(k, 0.0)) for k in ("models", "procedures", "test")) for space, e in used.items()}
            for task, used in merged.items()}


def merged_hierarchy_figure(merged: dict, path: Path, title: str = "") -> Path:
    """sgim-saht's one H: an arrow task -> space for each model edge (100 %) and each procedure edge (its
    P(best decomposition) of at least 0.5, or its share of the test goals of at least 0.1), nodes by level."""
    from .figures import hierarchy

    label = "model edges (100 %); procedure pairs: P(best) >= 0.5 or share of test goals >= 0.1"
    return hierarchy({label: merged_edges(merged)}, {label: "#2c7fb8"}, path,
                     (title + ": " if title else "") + "one hierarchy H of the models and of the procedures, task -> what it uses")
