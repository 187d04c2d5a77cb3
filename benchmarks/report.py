"""Tables and figures of a benchmark comparing algorithms over seeds (used by the benchmarks/ scripts).

The runs are read and aggregated by the library (:mod:`sgim.store.results`: ``find_runs``, ``aggregate``,
``records``, ``sem``; the curves by :func:`sgim.report.figures.curves`); this module adds the paper's tests and
the tables of what the learner did."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

COLOURS = {"random": "#7f7f7f", "sagg-riac": "#1f77b4", "sgim-acts": "#2ca02c", "im-pb": "#ff7f0e",
           "sgim-pb": "#d62728", "chime": "#9467bd"}


def run_folder(root: str | Path, algo: str, seed: int, marker: str) -> Path | None:
    """The folder of (algo, seed) under ``root``, emptied of an unfinished run; None when ``marker`` (the file a
    finished run writes last) is there, so the run is reused."""
    import shutil

    out = Path(root) / algo / f"seed-{seed}"
    if (out / marker).exists():
        return None
    if out.exists():
        shutil.rmtree(out)
    return out


FINDINGS = "\n## Findings"   # a hand-written section of a results file, from this heading to the end


def write_results(path: Path, text: str) -> Path:
    """Write a results file atomically, keeping its hand-written Findings section (from the ``## Findings``
    heading to the end) when the tables above it are written again."""
    path = Path(path)
    if path.exists():
        old = path.read_text()
        if FINDINGS in old:
            text = text.rstrip("\n") + "\n" + old[old.index(FINDINGS):]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


def host() -> str:
    """Cores, CPU model, Python and numpy versions."""
    import os
    import platform

    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, numpy {np.__version__}"


def machine() -> str:
    """:func:`host` and the load average now (the machine is shared)."""
    import os

    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",)
    return f"{host()}; load average at the end {load[0]:.2f}"


def _runs(root: Path, algos: list[str]) -> dict[str, list]:
    """The finished runs under ``root`` per algorithm, by seed (:func:`sgim.store.results.find_runs`)."""
    from sgim.store.results import find_runs

    found, _ = find_runs(root)
    return {a: sorted((r for r in found if r.algorithm == a and not r.variant), key=lambda r: r.seed) for a in algos}


def _ms(values) -> str:
    """mean +- sem (sem: :func:`sgim.store.results.sem`, "-" for one value)."""
    from sgim.store.results import sem

    x = np.asarray(values, dtype=float)
    s = sem(x)
    return f"{x.mean():.2f} +- " + ("-" if np.isnan(s) else f"{s:.2f}")


def _curves(root: Path, runs: dict[str, list], spaces: list[str], path: Path, title: str) -> None:
    from sgim.report.figures import curves
    from sgim.store.results import records, sem

    series: dict[str, dict[str, tuple]] = {s: {} for s in spaces}
    for algo, rs in runs.items():
        rec = records(rs, curves=True)
        for space in spaces:
            mine = [r for r in rec if r["space"] == space]
            episodes = sorted({r["episode"] for r in mine})
            per = [[r["error"] for r in mine if r["episode"] == e] for e in episodes]
            series[space][algo] = (np.array(episodes), np.array([np.mean(v) for v in per]),
                                   np.array([sem(v) for v in per]), len(rs))
    curves(series, {a: COLOURS.get(a, "#333333") for a in runs}, path, title)


def episode_share(run) -> dict[str, float]:
    """{task: share of all the run's episodes whose goal was in that task} (its episodes.parquet)."""
    import pyarrow.parquet as pq

    tasks = pq.read_table(run.path / "episodes.parquet", columns=["task"]).column("task").to_pylist()
    return {t: tasks.count(t) / len(tasks) for t in dict.fromkeys(t for t in tasks if t is not None)}


def _shares(summary: dict, key: str, space: str) -> dict[str, float]:
    return summary.get(key, {}).get(space, {}) or {}


def write_report(root: Path, algos: list[str], results: Path, name: str, command: str, machine: str,
                 complex_tasks: tuple[str, ...] = (), simple: str = "hand") -> Path:
    """The results file: errors of every algorithm, the tests of IM-PB and SGIM-PB (the focus algorithms present)
    against every other, and what each focus learner did: test sequence length, procedure shares, the share of
    procedure babbling per task (tested on ``complex_tasks`` against ``simple``), the episodes per task, the
    hierarchy learned while exploring and in the test phase, and who was asked for what."""
    from sgim.store.results import aggregate

    runs = _runs(root, algos)
    first = runs[algos[0]][0].summary
    spaces = list(first["final_error"])
    results.mkdir(parents=True, exist_ok=True)
    _curves(root, runs, spaces, results / f"{name}_curves.png", f"{name}: test error per outcome space")
    table = {(r["algorithm"], r["space"]): r for r in aggregate([r for rs in runs.values() for r in rs])}
    n_seeds = {a: len(r) for a, r in runs.items()}
    lines = [f"# {name}", "", f"Command: `{command}`", "", f"Machine: {machine}", "",
             f"Environment {first['env']}, {first['episodes']} episodes, seeds per algorithm: {n_seeds}.", "",
             "## Final test error per space (normalised distance, mean +- sem over seeds)", "",
             "| space | " + " | ".join(algos) + " |", "|---|" + "---|" * len(algos)]
    for space in spaces:
        lines.append(f"| {space} | " + " | ".join(f"{table[(a, space)]['mean']:.4f} +- {table[(a, space)]['sem']:.4f}"
                                                   for a in algos) + " |")
    for focus in [f for f in ("im-pb", "sgim-pb") if f in runs]:
        rs = [r.summary for r in runs[focus]]
        episodes = [episode_share(r) for r in runs[focus]]
        lines += ["", f"## One-sided Mann-Whitney U: is {focus}'s final error lower? (p-values)", "",
                  "| space | " + " | ".join(f"{focus} < {a}" for a in algos if a != focus) + " |",
                  "|---|" + "---|" * (len(algos) - 1)]
        for space in spaces:
            x = [r["final_error"][space] for r in rs]
            cells = [f"{mannwhitneyu(x, [r.summary['final_error'][space] for r in runs[a]], alternative='less').pvalue:.4f}"
                     for a in algos if a != focus]
            lines.append(f"| {space} | " + " | ".join(cells) + " |")
        n = len(rs)
        babble = {s: [_shares(r, "strategy_share", s).get("procedure_babbling", 0.0) for r in rs] for s in spaces}
        lines += ["", f"## {focus}: what the learner did", "",
                  "| space | share of all episodes | test sequence length | test goals solved via a procedure | "
                  "share of the task's episodes by procedure babbling (std over seeds) |", "|---|---|---|---|---|"]
        for space in spaces:
            share = [e.get(space, 0.0) for e in episodes]
            lines.append(f"| {space} | {_ms(share)} | {_ms([r['test_sequence_length'][space] for r in rs])} | "
                         f"{_ms([r['test_procedure_share'][space] for r in rs])} | {_ms(babble[space])} "
                         f"({np.std(babble[space], ddof=1) if n > 1 else float('nan'):.3f}) |")
        if complex_tasks and simple in spaces:
            lines += ["", f"Procedure babbling chosen more for the complex tasks than for `{simple}`: one-sided "
                      "Mann-Whitney U over seeds (share on the task > share on " + simple + ").", "",
                      "| task | p-value |", "|---|---|"]
            for task in complex_tasks:
                p = mannwhitneyu(babble[task], babble[simple], alternative="greater").pvalue
                lines.append(f"| {task} | {p:.4f} |")
        for key, what in (("hierarchy_learned", "learned while exploring: probability that the pair is the task's best "
                                                "decomposition (Thompson posterior)"),
                          ("hierarchy", "test phase: share of the task's test goals solved by a procedure of these "
                                        "spaces")):
            lines += ["", f"## {focus}: hierarchy {what}; mean over seeds, pairs above 0.05", ""]
            for space in spaces:
                pairs: dict[str, float] = {}
                for r in rs:
                    for pair, v in r.get(key, {}).get(space, {}).items():
                        pairs[pair] = pairs.get(pair, 0.0) + v / n
                top = ", ".join(f"{k} {v:.2f}" for k, v in sorted(pairs.items(), key=lambda kv: -kv[1]) if v >= 0.05)
                lines.append(f"- {space}: {top or '(none above 0.05)'}")
        if all("teacher_share" in r for r in rs):
            asked = [r["demonstrations_requested"] / r["episodes"] for r in rs]
            kinds = sorted({k for r in rs for per in r["teacher_share"].values() for k in per} - {"none"})
            lines += ["", f"## {focus}: who was asked for what (share of the task's episodes, mean over seeds)", "",
                      f"Demonstrations requested: {_ms(asked)} of all episodes.  Columns: teacher:kind "
                      "(mimic_action: a demonstrated action, emulate_procedure: a demonstrated procedure).", "",
                      "| space | " + " | ".join(kinds) + " | none | emulated / imitated |",
                      "|---|" + "---|" * (len(kinds) + 2)]
            for space in spaces:
                cells = [np.mean([_shares(r, "teacher_share", space).get(k, 0.0) for r in rs]) for k in kinds + ["none"]]
                emulate = sum(c for k, c in zip(kinds, cells) if k.endswith(":emulate_procedure"))
                imitated = sum(cells[:-1])
                ratio = f"{emulate / imitated:.2f}" if imitated > 0 else "-"
                lines.append(f"| {space} | " + " | ".join(f"{c:.3f}" for c in cells) + f" | {ratio} |")
    lines += ["", f"![learning curves]({name}_curves.png)", ""]
    return write_results(results / f"{name}.md", "\n".join(lines) + "\n")
