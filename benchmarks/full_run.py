"""Full-run time: SGIM-PB on Setup1, 25,000 episodes, evaluation every 1,000 (issue 6, part 3).

    make bench-full-run        # = python benchmarks/full_run.py [--algo sgim-pb --episodes 25000]

Two runs of the same command in this process: one timed (wall clock and CPU time, no
profiler), one under cProfile, whose time is split into environment,
inference (nearest neighbours, procedures, strategies), interest map,
evaluation, checkpoints and the rest.  Writes benchmarks/results/full_run.md
with the machine, load and command.  Target: under 60 s on one core.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

# parts of the run, as (name, file fragment, function name, caller file fragment or None): the cumulative
# time of that function (when called from that caller) is the part's time
PARTS = [
    ("training: environment (reset + execute)", "sgim/envs/", ("execute", "reset"), "learner.py"),
    ("training: strategies (inverse models, procedures, teachers)", "sgim/strategies/", ("attempt",), "learner.py"),
    ("training: memory (columns, NN indexes)", "memory/episodes.py", ("add",), "learner.py"),
    ("training: interest map (select, update, split)", "interest/interest_map.py", ("select", "update"), "learner.py"),
    ("evaluation (600 test goals, 26 times)", "evaluation/evaluate.py", ("evaluate",), None),
    ("checkpoints", "store/checkpoint.py", ("write",), "experiments/run.py"),
    ("results files and figures", "experiments/run.py", ("_write_results",), None),
]


def run_once(algo: str, episodes: int, eval_every: int) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process) of one run."""
    from sgim import run_experiment

    out = Path(tempfile.mkdtemp()) / "run"
    t, c = time.perf_counter(), time.process_time()
    run_experiment("arm-pen-joysticks", algo, episodes, out, seed=0, eval_every=eval_every)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    shutil.rmtree(out.parent)
    return wall, cpu


def split(stats: pstats.Stats) -> tuple[dict[str, float], float]:
    """Cumulative seconds per part (see PARTS) and of the whole run_experiment call."""
    parts = {name: 0.0 for name, *_ in PARTS}
    total = 0.0
    for (file, _, func), (_, _, _, ct, callers) in stats.stats.items():
        if func == "run_experiment" and file.endswith("experiments/run.py"):
            total += ct
        for name, frag, funcs, caller in PARTS:
            if frag in file and func in funcs:
                if caller is None:
                    parts[name] += ct
                else:
                    parts[name] += sum(c[3] for (cf, _, _), c in callers.items() if caller in cf)
    return parts, total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="sgim-pb")
    parser.add_argument("--episodes", type=int, default=25000)
    parser.add_argument("--eval-every", type=int, default=1000)
    parser.add_argument("--output", default=str(HERE / "results" / "full_run.md"),
                        help="results file (to compare two checkouts in one sitting, one file each)")
    a = parser.parse_args()
    load_before = os.getloadavg()
    wall, cpu_s = run_once(a.algo, a.episodes, a.eval_every)
    profiler = cProfile.Profile()
    profiler.enable()
    profiled, _ = run_once(a.algo, a.episodes, a.eval_every)
    profiler.disable()
    parts, total = split(pstats.Stats(profiler))
    parts["the rest (loop, competence, logging)"] = max(0.0, total - sum(parts.values()))
    import numpy

    cpu = next((l.split(":", 1)[1].strip() for l in Path("/proc/cpuinfo").read_text().splitlines()
                if l.startswith("model name")), "unknown") if Path("/proc/cpuinfo").exists() else "unknown"
    lines = [
        "# Full-run time", "",
        f"Command: `python benchmarks/full_run.py {' '.join(sys.argv[1:])}`".replace("  ", " "), "",
        f"Machine: {os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, numpy {numpy.__version__}; "
        f"load average before {load_before[0]:.2f}, after {os.getloadavg()[0]:.2f} (the run uses one core).", "",
        f"{a.algo} on arm-pen-joysticks, {a.episodes} episodes, evaluation every {a.eval_every} "
        f"(600 test goals each), checkpoints every 1,000 episodes:", "",
        f"- wall time: **{wall:.1f} s** (target: under 60 s); CPU time of the process {cpu_s:.1f} s (less "
        f"sensitive to the other jobs on a shared machine); under cProfile {profiled:.1f} s (wall)",
        "", "Where the time goes (share of the profiled run, cumulative time of each part):", "",
        "| part | share |", "|---|---|",
    ]
    for name, t in sorted(parts.items(), key=lambda kv: -kv[1]):
        lines.append(f"| {name} | {100 * t / total:.1f} % |")
    import sgim

    lines.insert(3, f"sgim: `{Path(sgim.__file__).parent}`")
    lines.insert(4, "")
    out = Path(a.output)
    out.write_text("\n".join(lines) + "\n")
    print(out.read_text())


if __name__ == "__main__":
    main()
