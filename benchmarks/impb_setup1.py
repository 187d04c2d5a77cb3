"""IM-PB against SAGG-RIAC and Random on Setup1: the paper's findings on procedures.

    make bench-impb            # = python benchmarks/impb_setup1.py
    python benchmarks/impb_setup1.py --episodes 25000 --seeds 5 --jobs 2

Runs every (algorithm, seed) as a run folder under benchmarks/runs/impb_setup1/
(kept between invocations: finished runs are reused, delete the folder to
start over), in parallel processes, then writes
benchmarks/results/impb_setup1.md and its figures: final test error per space
(mean +- sem over seeds), one-sided Mann-Whitney U tests (IM-PB lower than
each baseline), the share of procedure babbling per task, the test sequence
length per space and the learned hierarchy.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ENV = "arm-pen-joysticks"


def one_run(args: tuple[str, int, int, int, str]) -> str:
    algo, seed, episodes, eval_every, root = args
    from sgim import run_experiment

    from report import run_folder

    out = run_folder(root, algo, seed, "summary.json")
    if out is None:
        return str(Path(root) / algo / f"seed-{seed}")
    run_experiment(ENV, algo, episodes, out, seed=seed, eval_every=eval_every)
    return str(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=25000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--eval-every", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--algorithms", default="random,sagg-riac,im-pb")
    parser.add_argument("--name", default="impb_setup1")
    a = parser.parse_args()
    algos = a.algorithms.split(",")
    root = HERE / "runs" / a.name
    jobs = [(algo, s, a.episodes, a.eval_every, str(root)) for s in range(a.seeds) for algo in algos]
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for out in pool.map(one_run, jobs):
            print("done", out, flush=True)
    from report import machine, write_report

    command = "python benchmarks/impb_setup1.py " + " ".join(sys.argv[1:])
    write_report(root, algos, HERE / "results", a.name, command.strip(), machine(), focus=algos[-1])


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    main()
