"""IM-PB, SAGG-RIAC and Random on Gymnasium's MuJoCo Pusher (``gym-pusher``): a user's robot (issue 17).

    python benchmarks/gym_pusher.py [--jobs 2]

Runs ``sweeps/gym_pusher.toml`` with the library's sweep (finished runs are reused; delete
benchmarks/runs/gym-pusher to start over), aggregates with ``sgim.store.results`` and writes
benchmarks/results/gym_pusher.md: final test error per space (mean +- sem over seeds), one-sided
Mann-Whitney U tests (IM-PB lower than each other algorithm), IM-PB's test sequence length and learned
hierarchy, and the training speed (episodes/s of CPU and of wall time) per algorithm.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from scipy.stats import mannwhitneyu

from sgim.experiments.sweep import PlainDisplay, load_sweep, run_sweep
from sgim.store.results import aggregate, find_runs

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from report import machine, write_results  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    a = parser.parse_args()
    sweep = load_sweep(HERE.parent / "sweeps" / "gym_pusher.toml")
    outcome = run_sweep(sweep, jobs=a.jobs, display=PlainDisplay(print))
    if outcome.failed:
        raise SystemExit(f"failed runs: {outcome.failed}")
    runs, _ = find_runs(sweep.out)
    rows = aggregate(runs)
    algos = list(dict.fromkeys(r["algorithm"] for r in rows))
    spaces = list(dict.fromkeys(r["space"] for r in rows))
    cell = {(r["algorithm"], r["space"]): r for r in rows}
    finals = {(run.algorithm, space): [] for run in runs for space in spaces}
    for run in runs:
        for space in spaces:
            finals[(run.algorithm, space)].append(run.summary["final_error"][space])
    episodes = runs[0].episodes
    lines = ["# gym_pusher", "", f"Command: `python benchmarks/gym_pusher.py --jobs {a.jobs}`", "",
             f"Machine: {machine()}", "",
             f"Environment gym-pusher (Gymnasium Pusher-v5, MuJoCo; posture primitives of 3 joints), {episodes} "
             f"episodes, seeds per algorithm: {len(sweep.runs) // len(algos)}; test goals: the shipped set "
             "(100 per space, from random exploration).", "",
             "## Final test error per space (normalised distance, mean +- sem over seeds)", "",
             "| space | " + " | ".join(algos) + " |", "|---|" + "---|" * len(algos)]
    for space in spaces:
        lines.append(f"| {space} | " + " | ".join(
            f"{cell[(al, space)]['mean']:.4f} +- " + ("-" if math.isnan(cell[(al, space)]['sem']) else f"{cell[(al, space)]['sem']:.4f}")
            for al in algos) + " |")
    lines += ["", "## One-sided Mann-Whitney U: is im-pb's final error lower? (p-values)", "",
              "| space | " + " | ".join(f"im-pb < {al}" for al in algos if al != "im-pb") + " |",
              "|---|" + "---|" * (len(algos) - 1)]
    for space in spaces:
        lines.append(f"| {space} | " + " | ".join(
            f"{mannwhitneyu(finals[('im-pb', space)], finals[(al, space)], alternative='less').pvalue:.4f}"
            for al in algos if al != "im-pb") + " |")
    lines += ["", "## Per seed: final object error, and training speed", "",
              "| algorithm | seed | object error | fingertip error | episodes/s (training) | wall time (s) |",
              "|---|---|---|---|---|---|"]
    for run in sorted(runs, key=lambda r: (algos.index(r.algorithm), r.seed)):
        s = run.summary
        lines.append(f"| {run.algorithm} | {run.seed} | {s['final_error']['object']:.4f} | "
                     f"{s['final_error']['fingertip']:.4f} | {s['episodes_per_s']} | {s['wall_time_s']} |")
    impb = [r for r in runs if r.algorithm == "im-pb"]
    lines += ["", "## im-pb: what the learner did", ""]
    for space in spaces:
        length = sum(r.summary["test_sequence_length"][space] for r in impb) / len(impb)
        pairs: dict[str, float] = {}
        for r in impb:
            for p, v in r.summary.get("hierarchy", {}).get(space, {}).items():
                pairs[p] = pairs.get(p, 0.0) + v / len(impb)
        top = ", ".join(f"{p} {v:.2f}" for p, v in sorted(pairs.items(), key=lambda kv: -kv[1]) if v >= 0.05)
        lines.append(f"- {space}: test sequence length {length:.2f}; hierarchy: {top or '(solved by actions)'}")
    lines.append("")
    path = write_results(HERE / "results" / "gym_pusher.md", "\n".join(lines))
    print(path.read_text())
    json.dumps(rows)   # the rows are plain (a check that aggregate's output stays JSON-able)


if __name__ == "__main__":
    main()
