"""Scaling with memory size: episodes/s per stretch of episodes and peak memory, evaluation off (issue 6, part 2).

    make bench-scaling         # = python benchmarks/scaling.py --algorithms sagg-riac,im-pb,sgim-pb --max 1000000
    python benchmarks/scaling.py --algorithms sagg-riac --max 1000000

Each algorithm runs in its own process (so peak RSS is its own) on
arm-pen-joysticks with seed 0, timing every stretch of episodes between 10, 20, 50, 100, 200, ...
Targets: episodes/s at 10^6 within 2x of that at 10^4 (per-episode cost grows at
most logarithmically with memory size); a 10^6-episode SAGG-RIAC run under 2 GB
RSS.  Writes benchmarks/results/scaling.md with the machine, load and command.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(algo: str, maximum: int) -> None:
    from sgim import make_learner

    learner = make_learner(algo, "arm-pen-joysticks", seed=0)
    edges = [m * 10 ** k for k in range(1, 7) for m in (1, 2, 5)]
    edges = [e for e in edges if e < maximum] + [maximum]
    rows, done = [], 0
    t0 = time.perf_counter()
    for nxt in edges:
        t, c = time.perf_counter(), time.process_time()
        learner.run(nxt - done)
        dt, dc = time.perf_counter() - t, time.process_time() - c
        rows.append({"from": done, "to": nxt, "episodes_per_s": (nxt - done) / dt,
                     "cpu_episodes_per_s": (nxt - done) / dc,
                     "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                     "elapsed_s": time.perf_counter() - t0})
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
        done = nxt
    commit = subprocess.run(["git", "-C", str(HERE), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    print(json.dumps({"commit": commit, "load_end": os.getloadavg()[0], "rows": rows}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algorithms", default="sagg-riac,im-pb,sgim-pb")
    parser.add_argument("--max", type=int, default=1_000_000)
    parser.add_argument("--rerun", action="store_true", help="do not reuse finished runs")
    parser.add_argument("--child", default="")
    a = parser.parse_args()
    if a.child:
        child(a.child, a.max)
        return
    import numpy

    load = os.getloadavg()[0]
    results, meta = {}, {}
    cache = HERE / "runs" / "scaling"
    cache.mkdir(parents=True, exist_ok=True)
    for algo in a.algorithms.split(","):
        done = cache / f"{algo}-{a.max}.json"   # finished runs are reused: delete to rerun
        if a.rerun or not done.exists():
            out = subprocess.run([sys.executable, __file__, "--child", algo, "--max", str(a.max)],
                                 stdout=subprocess.PIPE, text=True, check=True)   # its progress goes to stderr
            tmp = done.with_suffix(".tmp")
            tmp.write_text(out.stdout)
            tmp.replace(done)
        record = json.loads(done.read_text())
        results[algo], meta[algo] = record["rows"], record
    cpu = next((l.split(":", 1)[1].strip() for l in Path("/proc/cpuinfo").read_text().splitlines()
                if l.startswith("model name")), "unknown")
    lines = ["# Scaling with memory size", "",
             f"Command: `python benchmarks/scaling.py {' '.join(sys.argv[1:])}`", "",
             f"Machine: {os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, numpy {numpy.__version__}; "
             f"load average {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the end.", "",
             "arm-pen-joysticks, seed 0, evaluation off; episodes/s within each stretch of episodes (10 to 20, 20 to 50, 50 to 100, ...), by the wall "
             "clock and by the process's own CPU time (the machine is shared: CPU time is the one compared), "
             "peak RSS at the stretch's end.",
             ""]
    for algo, rows in results.items():
        lines += [f"## {algo}", "", f"Code: commit {meta[algo]['commit']}; load average {meta[algo]['load_end']:.2f} "
                  "when it ended.", "",
                  "| episodes | episodes/s (wall) | episodes/s (CPU) | peak RSS (MB) |", "|---|---:|---:|---:|"]
        for r in rows:
            lines.append(f"| {r['from']:,} to {r['to']:,} | {r['episodes_per_s']:,.0f} | "
                         f"{r['cpu_episodes_per_s']:,.0f} | {r['rss_mb']:,.0f} |")
        by_end = {r["to"]: r for r in rows}
        if 10_000 in by_end and a.max in by_end and a.max >= 100_000:
            ratio = by_end[10_000]["cpu_episodes_per_s"] / by_end[a.max]["cpu_episodes_per_s"]
            lines += ["", f"Slowdown from the stretch ending at 10^4 to the one ending at {a.max:,}: {ratio:.2f}x "
                      f"(target <= 2x at 10^6); peak RSS {rows[-1]['rss_mb']:,.0f} MB (target < 2,048 MB for "
                      "SAGG-RIAC at 10^6)."]
        lines.append("")
    sys.path.insert(0, str(HERE))
    from report import write_results

    out = write_results(HERE / "results" / "scaling.md", "\n".join(lines) + "\n")   # keeps a hand-written Findings
    print(out.read_text())


if __name__ == "__main__":
    main()
