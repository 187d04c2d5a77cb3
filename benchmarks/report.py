"""Tables and figures of a benchmark comparing algorithms over seeds (used by the benchmarks/ scripts)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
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


def machine() -> str:
    """Cores, CPU model, Python and numpy versions, and the load average now (the machine is shared)."""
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
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",)
    return (f"{os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, numpy {np.__version__}; "
            f"load average at the end {load[0]:.2f}")


def load(root: Path, algos: list[str]) -> dict[str, list[dict]]:
    runs: dict[str, list[dict]] = {}
    for algo in algos:
        for folder in sorted((root / algo).glob("seed-*")):
            summary = json.loads((folder / "summary.json").read_text())
            summary["metrics"] = pq.read_table(folder / "metrics.parquet").to_pydict()
            summary["folder"] = folder
            runs.setdefault(algo, []).append(summary)
    return runs


def mean_sem(x) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def curves(runs, spaces, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 3
    rows = int(np.ceil(len(spaces) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.1 * rows), squeeze=False, sharex=True)
    for ax, space in zip(axes.flat, spaces):
        for algo, rs in runs.items():
            per_seed = []
            for r in rs:
                m = r["metrics"]
                sel = [i for i, s in enumerate(m["space"]) if s == space]
                ep = np.array(m["episode"])[sel]
                per_seed.append(np.array(m["error"])[sel])
            e = np.array(per_seed)
            mu = e.mean(axis=0)
            sem = e.std(axis=0, ddof=1) / np.sqrt(len(e)) if len(e) > 1 else 0 * mu
            c = COLOURS.get(algo)
            ax.plot(ep, mu, color=c, label=algo)
            ax.fill_between(ep, mu - sem, mu + sem, color=c, alpha=0.25)
        ax.set_title(space)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(spaces):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("episode")
    for ax in axes[:, 0]:
        ax.set_ylabel("test error (normalised)")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title + "\nmean over seeds (line) +- sem (band)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(root: Path, algos: list[str], results: Path, name: str, command: str, machine: str,
                 focus: str) -> Path:
    """The results file: errors of every algorithm, then, for IM-PB and SGIM-PB (else ``focus``), the tests
    against every other algorithm and what the learner did."""
    runs = load(root, algos)
    spaces = list(runs[algos[0]][0]["final_error"])
    results.mkdir(parents=True, exist_ok=True)
    curves(runs, spaces, results / f"{name}_curves.png", f"{name}: test error per outcome space")
    n_seeds = {a: len(r) for a, r in runs.items()}
    episodes = runs[algos[0]][0]["episodes"]
    lines = [f"# {name}", "", f"Command: `{command}`", "", f"Machine: {machine}", "",
             f"Environment {runs[algos[0]][0]['env']}, {episodes} episodes, seeds per algorithm: {n_seeds}.", "",
             "## Final test error per space (normalised distance, mean +- sem over seeds)", "",
             "| space | " + " | ".join(algos) + " |", "|---|" + "---|" * len(algos)]
    for space in spaces:
        cells = []
        for a in algos:
            mu, se = mean_sem([r["final_error"][space] for r in runs[a]])
            cells.append(f"{mu:.4f} +- {se:.4f}")
        lines.append(f"| {space} | " + " | ".join(cells) + " |")
    focuses = [f for f in ("im-pb", "sgim-pb") if f in runs] or [focus]
    for focus in focuses:
        lines += ["", f"## One-sided Mann-Whitney U: is {focus}'s final error lower? (p-values)", "",
                  "| space | " + " | ".join(f"{focus} < {a}" for a in algos if a != focus) + " |",
                  "|---|" + "---|" * (len(algos) - 1)]
        for space in spaces:
            x = [r["final_error"][space] for r in runs[focus]]
            cells = []
            for a in algos:
                if a == focus:
                    continue
                y = [r["final_error"][space] for r in runs[a]]
                cells.append(f"{mannwhitneyu(x, y, alternative='less').pvalue:.4f}")
            lines.append(f"| {space} | " + " | ".join(cells) + " |")
        lines += ["", f"## {focus}: what the learner did", "",
                  "| space | test sequence length | test goals solved via a procedure | "
                  "share of the task's episodes by procedure babbling |", "|---|---|---|---|"]
        for space in spaces:
            length = mean_sem([r["test_sequence_length"][space] for r in runs[focus]])
            proc = mean_sem([r["test_procedure_share"][space] for r in runs[focus]])
            babble = mean_sem([r["strategy_share"].get(space, {}).get("procedure_babbling", 0.0) for r in runs[focus]])
            lines.append(f"| {space} | {length[0]:.2f} +- {length[1]:.2f} | {proc[0]:.2f} +- {proc[1]:.2f} | "
                         f"{babble[0]:.2f} +- {babble[1]:.2f} |")
        lines += ["", f"## {focus}: learned hierarchy (share of the task's test goals solved by a procedure of these "
                  "spaces, mean over seeds; pairs above 0.05)", ""]
        for space in spaces:
            pairs: dict[str, float] = {}
            for r in runs[focus]:
                for p, v in r.get("hierarchy", {}).get(space, {}).items():
                    pairs[p] = pairs.get(p, 0.0) + v / len(runs[focus])
            top = ", ".join(f"{p} {v:.2f}" for p, v in sorted(pairs.items(), key=lambda kv: -kv[1]) if v >= 0.05)
            lines.append(f"- {space}: {top or '(solved by actions)'}")
        if all("teacher_share" in r for r in runs[focus]):
            teachers = sorted({t for r in runs[focus] for sh in r["teacher_share"].values() for t in sh} - {"none"})
            asked = mean_sem([r["demonstrations_requested"] / r["episodes"] for r in runs[focus]])
            lines += ["", f"## {focus}: who was asked (share of the task's episodes, mean over seeds)", "",
                      f"Demonstrations requested: {asked[0]:.3f} +- {asked[1]:.3f} of all episodes.", "",
                      "| space | " + " | ".join(teachers) + " | none |", "|---|" + "---|" * (len(teachers) + 1)]
            for space in spaces:
                cells = [np.mean([r["teacher_share"].get(space, {}).get(t, 0.0) for r in runs[focus]])
                         for t in teachers + ["none"]]
                lines.append(f"| {space} | " + " | ".join(f"{c:.3f}" for c in cells) + " |")
    lines += ["", f"![learning curves]({name}_curves.png)", ""]
    return write_results(results / f"{name}.md", "\n".join(lines) + "\n")
