"""``sgim report ROOT``: one self-contained HTML page comparing every finished run under ROOT.

ROOT/report/index.html embeds each figure as base64 PNG; each figure is also
saved beside it as a PNG.  Per environment:

* learning curves per outcome space, mean +- sem over seeds per algorithm;
* strategy choice per task over time, and task choice over time (episodes.parquet);
* teacher choice per task over time (skipped when no episode asked a teacher);
* test sequence length per task (summary.json ``test_sequence_length``, skipped when absent);
* the learned hierarchy (summary.json ``hierarchy`` = {task: {"spaceA,spaceB": share}}, skipped when absent);
* CHIME's discovered models and their timeline, and sgim-saht's merged H (the first seed's figures, when a
  run has them);
* the learner's test solutions: for a few test goals per space, the learner
  restored from its final checkpoint gives its compound action
  (``learner.exploit``) and :mod:`sgim.report.episodes` draws the episode.

An algorithm keeps one colour in every figure.  The folder ROOT/report is
the report's own: it is rewritten each time.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow.parquet as pq

from ..files import atomic_path, check_folder, make_folder, write_text
from ..store.results import RunInfo, aggregate, find_runs, format_table
from . import episodes, figures

WINDOWS = 20
NO_TASK = "(no task)"
OWN = "(no teacher)"


@dataclass
class Report:
    """What was written: the page, the figure ids (in page order) and the sections skipped (id -> reason)."""

    index: Path
    figures: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()


def _mean_curves(runs: list[RunInfo]) -> dict[str, dict[str, tuple]]:
    """series[space][label] = (episodes, mean, sem, n) over the seeds of each label (common episodes only)."""
    per: dict[str, dict[str, list[dict[int, float]]]] = {}
    for run in runs:
        t = pq.read_table(run.path / "metrics.parquet", columns=["episode", "space", "error"]).to_pydict()
        by_space: dict[str, dict[int, float]] = {}
        for e, s, err in zip(t["episode"], t["space"], t["error"]):
            by_space.setdefault(s, {})[e] = err
        for s, curve in by_space.items():
            per.setdefault(s, {}).setdefault(run.label, []).append(curve)
    series: dict[str, dict[str, tuple]] = {}
    for space, by_label in per.items():
        for label, curves in sorted(by_label.items()):
            common = sorted(set.intersection(*(set(c) for c in curves)))
            y = np.array([[c[e] for e in common] for c in curves])
            sem = y.std(axis=0, ddof=1) / np.sqrt(len(y)) if len(y) > 1 else np.full(len(common), np.nan)
            series.setdefault(space, {})[label] = (np.array(common), y.mean(axis=0), sem, len(y))
    return series


def _choices(runs: list[RunInfo], column: str, fill: str, by_task: bool = True,
             order: list[str] | None = None) -> tuple[dict, list[str]]:
    """shares[label][task] = (window centres, {choice: share}) of ``column`` among each task's episodes
    (among all episodes, under "all episodes", when not ``by_task``); null values count as ``fill``."""
    counts: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    choices: dict[str, None] = {}
    edges = np.linspace(0, max(r.episodes for r in runs), WINDOWS + 1)
    for run in runs:
        t = pq.read_table(run.path / "episodes.parquet", columns=["episode", "task", column]).to_pydict()
        window = np.clip(np.searchsorted(edges, np.asarray(t["episode"]), side="right") - 1, 0, WINDOWS - 1)
        tasks = np.array([x if x is not None else NO_TASK for x in t["task"]] if by_task
                         else ["all episodes"] * len(window), dtype=object)
        values = np.array([x if x is not None else fill for x in t[column]], dtype=object)
        for task in dict.fromkeys(tasks):
            rows = tasks == task
            for choice in dict.fromkeys(values[rows]):
                choices[choice] = None
                slot = counts.setdefault(run.label, {}).setdefault(task, {}).setdefault(choice, np.zeros(WINDOWS))
                slot += np.bincount(window[rows & (values == choice)], minlength=WINDOWS)
    rank = {c: i for i, c in enumerate(order or [])}
    names = sorted(choices, key=lambda c: (c == fill, rank.get(c, len(rank)), c))
    centres = (edges[:-1] + edges[1:]) / 2
    shares: dict = {}
    for label in sorted(counts):
        for task in sorted(counts[label], key=lambda k: (k == NO_TASK, rank.get(k, len(rank)), k)):
            by = counts[label][task]
            total = sum(by.values())
            shares.setdefault(label, {})[task] = (centres, {c: by.get(c, np.zeros(WINDOWS)) / np.maximum(total, 1)
                                                             for c in names})
    return shares, names


def _space_order(runs: list[RunInfo]) -> list[str]:
    return list(dict.fromkeys(s for r in runs for s in r.summary.get("final_error", {})))


def _sequence_lengths(runs: list[RunInfo]) -> dict[str, dict[str, list[float]]]:
    values: dict[str, dict[str, list[float]]] = {}
    for run in runs:
        tsl = run.summary.get("test_sequence_length")
        if isinstance(tsl, dict):
            for task, v in tsl.items():
                if isinstance(v, (int, float)):
                    values.setdefault(run.label, {}).setdefault(task, []).append(float(v))
    return {k: values[k] for k in sorted(values)}


HIERARCHY_MIN_SHARE = 0.1
"""A procedure pair drawn in the report's hierarchy solves at least this share of its task's test goals."""


def _hierarchies(runs: list[RunInfo], min_share: float = HIERARCHY_MIN_SHARE) -> dict[str, dict[str, dict[str, float]]]:
    """graphs[label][task][space] = mean over seeds of the share of the task's procedures that use space
    (procedure pairs below ``min_share`` left out, as in each run's hierarchy.png)."""
    sums: dict[str, dict[str, dict[str, float]]] = {}
    seeds: dict[str, int] = {}
    for run in runs:
        h = run.summary.get("hierarchy")
        if not isinstance(h, dict) or not h:
            continue
        seeds[run.label] = seeds.get(run.label, 0) + 1
        for task, used in figures.hierarchy_edges(h, min_share).items():
            g = sums.setdefault(run.label, {}).setdefault(task, {})
            for space, share in used.items():
                g[space] = g.get(space, 0.0) + share
    return {label: {t: {s: v / seeds[label] for s, v in used.items()} for t, used in sums[label].items()}
            for label in sorted(sums)}


def _snapshots(runs: list[RunInfo], out: Path, per_space: int, notify: Callable[[str], None]) -> list[tuple]:
    """(label, seed, space, png path, caption) for each rendered test solution."""
    from ..competence import normalised_distance
    from ..config import ConfigError
    from ..evaluation import test_goals
    from ..store.checkpoint import CheckpointError, Checkpoints, holds_a_run

    shots = []
    first: dict[str, RunInfo] = {}
    for run in sorted(runs, key=lambda r: r.seed):
        first.setdefault(run.label, run)
    for label in sorted(first):
        run = first[label]
        try:
            found = Checkpoints(run.path / "checkpoints").latest(notify, holds_a_run)
        except CheckpointError as e:
            notify(f"{run.rel}: {e}")
            continue
        if found is None:
            notify(f"{run.rel}: no checkpoint to restore the learner from; no test solutions shown")
            continue
        learner = found[0]["learner"]
        env = learner.env
        state = env.get_state()      # every shot starts from the learner's world (it persists in mobile-push)
        try:                         # the goals the run was scored on (its folder's; older folders: the env's)
            saved = run.path / test_goals.FILE
            goals = test_goals.read(saved, env) if saved.exists() else test_goals.goals_for(env)
        except ConfigError as e:
            notify(f"{run.rel}: {e}; no test solutions shown")
            continue
        for space, g in goals.items():
            picks = np.unique(np.linspace(0, len(g) - 1, per_space).round().astype(int))
            for j, goal in zip(picks, learner.exploit(space, g[picks])):
                name = f"solution-{_slug(run.env)}-{_slug(label)}-{space}-{j}.png"
                if goal is None:
                    shots.append((label, run.seed, space, None, f"{space}: no known means for test goal {j}"))
                    continue
                env.set_state(state)
                env.reset()
                reached = env.execute(goal).outcomes[space]
                env.set_state(state)     # render resets and executes the same episode again
                d = float(normalised_distance(env.outcome_spaces[space], g[j], reached))
                caption = (f"{space}, test goal {j} = ({', '.join(f'{v:.2f}' for v in g[j])}): "
                           f"{len(goal)} primitive(s), error {d:.3f}")
                title = (f"{label}, seed {run.seed}, after {learner.episode} episodes\n"
                         f"test goal {j} of {space}: error {d:.3f} with {len(goal)} primitive(s)")
                episodes.render(env, goal, out / name, title=title, goal=(space, g[j]))
                shots.append((label, run.seed, space, out / name, caption))
    return shots


# --------------------------------------------------------------------- page
_CSS = """body{font-family:system-ui,sans-serif;max-width:1400px;margin:1em auto;padding:0 1em;color:#222}
figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#444}
pre{background:#f6f6f6;padding:.6em;overflow-x:auto;font-size:.85em}.skip{color:#777;font-style:italic}
.shots{display:flex;flex-wrap:wrap;gap:8px}.shots figure{width:32%;margin:0}h2{border-bottom:1px solid #ccc}"""


def _img(path: Path, fid: str, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return (f'<figure id="{fid}"><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)} <a href=\"{path.name}\">{path.name}</a></figcaption></figure>")


class _Page:
    """The report being written: its parts (HTML), figures and skipped sections, its folder and colours."""

    def __init__(self, report: Report, out: Path, colour: dict) -> None:
        self.report, self.out, self.colour, self.parts = report, out, colour, []

    def html(self, text: str) -> None:
        self.parts.append(text)

    def add(self, fid: str, path: Path, caption: str) -> None:
        self.report.figures.append(fid)
        self.parts.append(_img(path, fid, caption))

    def skip(self, fid: str, reason: str) -> None:
        self.report.skipped[fid] = reason
        self.parts.append(f'<p class="skip" id="{fid}">{html.escape(reason)}</p>')


def _refuse_foreign(out: Path) -> None:
    """OutputError when writing the report into ``out`` would replace what is not an earlier report: an
    index.html of someone else's, or a run folder's files."""
    from ..files import OutputError

    if (out / "config.toml").exists():
        raise OutputError(f"output folder {out} is a run folder (it holds config.toml): give the report a folder "
                          "of its own")
    index = out / "index.html"
    if index.exists() or index.is_symlink():
        head = b""
        if index.is_file():
            with open(index, "rb") as f:
                head = f.read(512)
        if b"<title>sgim report</title>" not in head:
            raise OutputError(f"{index} exists and is not an sgim report: not overwritten (give another --out)")


def build_report(root: str | Path, out: str | Path | None = None, goals_per_space: int = 2,
                 notify: Callable[[str], None] = print) -> Report:
    """Write ``out`` (default ROOT/report)/index.html and its PNGs; see the module docstring."""
    root = Path(root)
    out = check_folder(Path(out) if out is not None else root / "report")
    _refuse_foreign(out)
    runs, unfinished = find_runs(root, notify)
    if not runs:
        raise FileNotFoundError(f"no finished run folder under {root}")
    make_folder(out)
    labels = sorted({r.label for r in runs})
    page = _Page(Report(out / "index.html"), out, figures.colours(labels))
    page.html(f"<h1>sgim report</h1><p>{len(runs)} finished runs under <code>{html.escape(str(root))}</code>"
              + (f", {len(unfinished)} unfinished left out" if unfinished else "") + ". Algorithms: "
              + ", ".join(f'<b style="color:{page.colour[l]}">{html.escape(l)}</b>' for l in labels) + ".</p>")
    page.html("<h2>Final test error</h2><pre>" + html.escape(format_table(aggregate(runs))) + "</pre>")
    for env in dict.fromkeys(r.env for r in runs):
        mine = [r for r in runs if r.env == env]
        page.html(f"<h2>{html.escape(env)}</h2>")
        _curves_and_choices(page, env, mine)
        _lengths_and_hierarchy(page, env, mine)
        _discovered_models(page, env, mine)
        _solutions(page, env, mine, goals_per_space, notify)
    text = ("<!doctype html><html><head><meta charset=\"utf-8\"><title>sgim report</title>"
            f"<style>{_CSS}</style></head><body>" + "\n".join(page.parts) + "</body></html>\n")
    write_text(page.report.index, text)
    return page.report


def _curves_and_choices(page: _Page, env: str, mine: list[RunInfo]) -> None:
    """Learning curves; strategy, task and teacher choice over time."""
    e, out, colour = _slug(env), page.out, page.colour
    page.html("<h3>Learning curves</h3>")
    p = figures.curves(_mean_curves(mine), colour, out / f"learning-curves-{e}.png", f"test error per outcome space on {env}")
    page.add(f"fig-curves-{e}", p, "Test error per outcome space against episodes: mean over seeds +- sem.")
    page.html("<h3>Strategy choice per task over time</h3>")
    order = _space_order(mine)
    shares, names = _choices(mine, "strategy", "?", order=order)
    p = figures.choice_over_time(shares, names, colour, out / f"strategy-choice-{e}.png",
                                 f"share of each strategy among the episodes of each task, {WINDOWS} windows, "
                                 "seeds pooled", "strategy")
    page.add(f"fig-strategy-{e}", p, "Strategy chosen per task over time (rows: algorithms, columns: tasks).")
    page.html("<h3>Task choice over time</h3>")
    shares, names = _choices(mine, "task", NO_TASK, by_task=False, order=order)
    p = figures.choice_over_time(shares, names, colour, out / f"task-choice-{e}.png",
                                 f"share of the episodes spent on each task, {WINDOWS} windows, seeds pooled", "task")
    page.add(f"fig-task-{e}", p, "Task chosen over time: the learner's curriculum.")
    page.html("<h3>Teacher choice per task over time</h3>")
    shares, names = _choices(mine, "teacher", OWN, order=order)
    asked = {label: by for label, by in shares.items()
             if any(np.any(part[c] > 0) for _, part in by.values() for c in part if c != OWN)}
    if not asked:
        page.skip(f"fig-teacher-{e}", "No episode asked a teacher in these runs (the teacher column is empty).")
    else:
        p = figures.choice_over_time(asked, names, colour, out / f"teacher-choice-{e}.png",
                                     "share of each teacher among the episodes of each task", "teacher")
        never = [label for label in shares if label not in asked]
        page.add(f"fig-teacher-{e}", p, "Teacher asked per task over time."
                 + (f" Left out, never asking a teacher: {', '.join(never)}." if never else ""))


def _lengths_and_hierarchy(page: _Page, env: str, mine: list[RunInfo]) -> None:
    """Test sequence length per task; the learned hierarchy."""
    e, out, colour = _slug(env), page.out, page.colour
    page.html("<h3>Test sequence length per task</h3>")
    lengths = _sequence_lengths(mine)
    if lengths:
        p = figures.bars(lengths, colour, out / f"sequence-length-{e}.png",
                         "length of the compound actions used on the test goals at the end (mean +- sem)",
                         "primitives per test solution")
        page.add(f"fig-seqlen-{e}", p, "Number of primitives the learner uses per task at the final test.")
    else:
        page.skip(f"fig-seqlen-{e}", "No run records test_sequence_length in summary.json.")
    page.html("<h3>Learned hierarchy</h3>")
    graphs = _hierarchies(mine, HIERARCHY_MIN_SHARE)
    if graphs:
        p = figures.hierarchy(graphs, colour, out / f"hierarchy-{e}.png",
                              "task -> spaces its procedures use; label and width: share of its procedures "
                              "(mean over seeds)", empty=f"no procedure pair solves {HIERARCHY_MIN_SHARE:.0%} "
                              "of a task's test goals:\nits test solutions are recorded actions or plans")
        page.add(f"fig-hierarchy-{e}", p, "The hierarchy learned: which spaces each task's procedures use.")
    else:
        page.skip(f"fig-hierarchy-{e}", "No run records a hierarchy in summary.json (no procedures in these algorithms).")


def _discovered_models(page: _Page, env: str, mine: list[RunInfo]) -> None:
    """CHIME's discovered models and their timeline (the first seed of each algorithm that has them)."""
    e = _slug(env)
    discovered = {}
    for run in sorted(mine, key=lambda r: r.seed):
        if (run.path / "chime_hierarchy.png").exists():
            discovered.setdefault(run.label, run)
    if not discovered:
        return
    page.html("<h3>Discovered models (CHIME, SGIM-SAHT)</h3>")
    for label, run in discovered.items():
        for fig, what in (("chime_hierarchy", "the models it discovered (output <- input | context)"),
                          ("chime_timeline", "when each model was discovered (its task emerged), refined, became "
                                             "controllable or was dropped"),
                          ("hierarchy_merged", "one H of the model edges and the procedure pairs (sgim-saht)")):
            if not (run.path / f"{fig}.png").exists():
                continue
            name = fig.replace("chime_", "").replace("_", "-")
            target = page.out / f"chime-{name}-{e}-{_slug(label)}.png"
            with atomic_path(target) as tmp:
                Path(tmp).write_bytes((run.path / f"{fig}.png").read_bytes())
            page.add(f"fig-chime-{name}-{e}-{_slug(label)}", target, f"{label}, seed {run.seed}: {what}.")


def _solutions(page: _Page, env: str, mine: list[RunInfo], goals_per_space: int, notify) -> None:
    """The learner's test solutions, drawn (the first seed of each algorithm)."""
    e = _slug(env)
    page.html("<h3>The learner's test solutions</h3>")
    shots = _snapshots(mine, page.out, goals_per_space, notify)
    if not shots:
        page.skip(f"fig-solutions-{e}", "No final checkpoint to restore a learner from.")
    for label in dict.fromkeys(s[0] for s in shots):
        these = [s for s in shots if s[0] == label]
        page.html(f'<h4 style="color:{page.colour[label]}">{html.escape(label)}, seed {these[0][1]}</h4>'
                  '<div class="shots">')
        for _, _, space, path, caption in these:
            if path is None:
                page.html(f'<p class="skip">{html.escape(caption)}</p>')
            else:
                page.add(f"fig-solution-{e}-{_slug(label)}-{_slug(path.stem)}", path, caption)
        page.html("</div>")
