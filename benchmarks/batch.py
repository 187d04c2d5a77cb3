"""What batching (``learner.batch``) costs and gains on the paper's setups: speed and final test error.

    .venv/bin/python benchmarks/batch.py [--env arm-pen-joysticks] [--algorithms sagg-riac,im-pb]
                                         [--batches 1,16,64] [--episodes 5000] [--seeds 3]

Each (algorithm, batch, seed) is one learner run in this process for ``--episodes`` episodes,
timed by CPU time (training only), then evaluated once on the env's shipped test goals.  Writes
``benchmarks/results/batch_<env>.md`` (a rerun keeps its hand-written Findings).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from report import machine, write_results  # beside this file

HERE = Path(__file__).resolve().parent


def one(algo: str, env: str, batch: int, seed: int, episodes: int) -> dict:
    from sgim import evaluate, load_test_goals, make_learner
    from sgim.envs import make_env

    learner = make_learner(algo, env, seed=seed, overrides={"learner.batch": batch})
    t = time.process_time()
    learner.run(episodes)
    cpu = time.process_time() - t
    scores = evaluate(learner, load_test_goals(env), make_env(env))
    return {"it_s": episodes / cpu, "error": {k: s.error for k, s in scores.items()}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="arm-pen-joysticks")
    p.add_argument("--algorithms", default="sagg-riac,im-pb")
    p.add_argument("--batches", default="1,16,64")
    p.add_argument("--episodes", type=int, default=5000)
    p.add_argument("--seeds", type=int, default=3)
    args = p.parse_args()
    algos = args.algorithms.split(",")
    batches = [int(b) for b in args.batches.split(",")]
    if min(batches) < 1 or args.episodes < 1 or args.seeds < 1:
        p.error("--batches, --episodes and --seeds must be >= 1")
    results: dict[tuple[str, int], list[dict]] = {}
    for algo in algos:
        for seed in range(args.seeds):
            for b in batches:
                r = one(algo, args.env, b, seed, args.episodes)
                results.setdefault((algo, b), []).append(r)
                print(f"{algo} batch {b} seed {seed}: {r['it_s']:,.0f} it/s (CPU)", file=sys.stderr, flush=True)
    spaces = list(next(iter(results.values()))[0]["error"])
    lines = [f"# Batching on `{args.env}`: speed and final test error", "",
             "Made by `benchmarks/batch.py` (the tables: rerun it; a rerun keeps the Findings).", "",
             f"- machine: {machine()}",
             f"- command: `.venv/bin/python benchmarks/batch.py --env {args.env} --algorithms {args.algorithms} "
             f"--batches {args.batches} --episodes {args.episodes} --seeds {args.seeds}`",
             f"- {args.episodes:,} episodes, seeds 0 to {args.seeds - 1}; iterations per second by CPU time (median), "
             "training only; normalised test error at the end (mean +- sem over seeds).", "",
             "| algorithm | batch | it/s (CPU) | speed-up | " + " | ".join(spaces) + " |",
             "|---|---:|---:|---:|" + "---:|" * len(spaces)]
    for algo in algos:
        base = statistics.median(r["it_s"] for r in results[(algo, batches[0])])
        for b in batches:
            rows = results[(algo, b)]
            speed = statistics.median(r["it_s"] for r in rows)
            errs = []
            for k in spaces:
                from sgim.store.results import sem

                values = [r["error"][k] for r in rows]
                errs.append(f"{statistics.fmean(values):.4f} +- {sem(values):.4f}")
            lines.append(f"| {algo} | {b} | {speed:,.0f} | {speed / base:.2f} | " + " | ".join(errs) + " |")
    lines.append("")
    out = write_results(HERE / "results" / f"batch_{args.env}.md", "\n".join(lines))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
