"""Full-run time: SGIM-PB on Setup1, 25,000 episodes, evaluation every 1,000 (issue 6, part 3).

    make bench-full-run        # = python benchmarks/full_run.py [--algo sgim-pb --episodes 25000]

Two runs of the same command in this process: one timed (wall clock and CPU time, no
profiler), one under cProfile, whose time is split into environment,
inference (nearest neighbours, procedures, strategies), interest map,
evaluation, checkpoints and the rest.  Writes benchmarks/results/full_run_profile.md
with the machine, load and command (full_run.md holds the sittings, written by hand).  Target: under 60 s on one core.

    python benchmarks/full_run.py --algo im-pb,sgim-pb --before <src of another checkout> --repeats 3

compares two checkouts in one sitting: each repeat runs every algorithm timed (no profiler) once with
``--before``'s code and once with this checkout's, taking turns, each in its own process; the least CPU
time of the repeats is compared (as ``timeit`` does).  Writes benchmarks/results/full_run_sitting.md.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from report import host  # noqa: E402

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


def commit_of(src: str) -> str:
    """The short commit of the checkout holding ``src`` ("not a git checkout" otherwise)."""
    done = subprocess.run(["git", "-C", src, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else "not a git checkout"


def sitting(a) -> None:
    """--before: the two checkouts' timed runs taking turns, the least CPU time of the repeats compared."""
    checkouts = {"before": str(Path(a.before).resolve()), "after": str(HERE.parent / "src")}
    algos = a.algo.split(",")
    cpu: dict[tuple[str, str], list[float]] = {(al, c): [] for al in algos for c in checkouts}
    loads = [os.getloadavg()[0]]
    for r in range(a.repeats):
        for al in algos:
            for label, src in checkouts.items():
                done = subprocess.run([sys.executable, __file__, "--timed-only", "--algo", al, "--episodes",
                                       str(a.episodes), "--eval-every", str(a.eval_every)], check=True,
                                      capture_output=True, text=True, env={**os.environ, "PYTHONPATH": src})
                cpu[al, label].append(json.loads(done.stdout.strip().splitlines()[-1])["cpu"])
                loads.append(os.getloadavg()[0])
                print(f"repeat {r + 1}: {al} {label} {cpu[al, label][-1]:.1f} s CPU", flush=True)
    lines = ["# Full-run time: two checkouts in one sitting", "",
             f"Command: `python benchmarks/full_run.py {' '.join(sys.argv[1:])}`", "",
             f"Machine: {host()}; load average {min(loads):.2f} to {max(loads):.2f} during the sitting "
             "(each run uses one core).", "",
             f"Before: `{checkouts['before']}` ({commit_of(checkouts['before'])}); after: `{checkouts['after']}` "
             f"({commit_of(checkouts['after'])}).  {a.episodes} episodes of Setup1, "
             f"evaluation every {a.eval_every} (600 test goals), checkpoints every 1,000 episodes, seed 0; "
             f"{a.repeats} repeats, the checkouts taking turns; CPU time of each run's process.", "",
             "| algorithm | before: least CPU s | after: least CPU s | episodes/s, after / before | every repeat (before; after) |",
             "|---|---|---|---|---|"]
    for al in algos:
        b, f = min(cpu[al, "before"]), min(cpu[al, "after"])
        every = ", ".join(f"{x:.1f}" for x in cpu[al, "before"]) + "; " + ", ".join(f"{x:.1f}" for x in cpu[al, "after"])
        lines.append(f"| {al} | {b:.1f} | {f:.1f} | **{b / f:.3f}** | {every} |")
    out = Path(a.output or HERE / "results" / "full_run_sitting.md")
    tmp = out.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(out)
    print(out.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="sgim-pb")
    parser.add_argument("--episodes", type=int, default=25000)
    parser.add_argument("--eval-every", type=int, default=1000)
    parser.add_argument("--output",
                        help="results file (default: full_run_profile.md; with --before, full_run_sitting.md)")
    parser.add_argument("--before", help="src folder of another checkout: compare it with this one in one sitting")
    parser.add_argument("--repeats", type=int, default=3, help="with --before: timed runs per checkout and algorithm")
    parser.add_argument("--timed-only", action="store_true", help=argparse.SUPPRESS)
    a = parser.parse_args()
    if a.timed_only:
        wall, cpu_s = run_once(a.algo, a.episodes, a.eval_every)
        print(json.dumps({"wall": wall, "cpu": cpu_s}))
        return
    if a.before:
        if not (Path(a.before) / "sgim").is_dir():
            parser.error(f"--before: {a.before} holds no sgim package (give a checkout's src folder)")
        sitting(a)
        return
    load_before = os.getloadavg()
    wall, cpu_s = run_once(a.algo, a.episodes, a.eval_every)
    profiler = cProfile.Profile()
    profiler.enable()
    profiled, _ = run_once(a.algo, a.episodes, a.eval_every)
    profiler.disable()
    parts, total = split(pstats.Stats(profiler))
    parts["the rest (loop, competence, logging)"] = max(0.0, total - sum(parts.values()))
    lines = [
        "# Full-run time", "",
        f"Command: `python benchmarks/full_run.py {' '.join(sys.argv[1:])}`".replace("  ", " "), "",
        f"Machine: {host()}; "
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
    out = Path(a.output or HERE / "results" / "full_run_profile.md")
    out.write_text("\n".join(lines) + "\n")
    print(out.read_text())


if __name__ == "__main__":
    main()
