"""Algorithms side by side on one environment over seeds: the paper's comparisons.

    python benchmarks/compare.py --env arm-pen-joysticks --algorithms random,sagg-riac,im-pb \
        --name impb_setup1 [--episodes 25000 --seeds 5 --jobs 2]

(``impb_setup1.py``, ``sgimpb_setup1.py`` and ``setup2.py`` are presets of it.)
Runs every (algorithm, seed) as a run folder under benchmarks/runs/<env>/
(kept between invocations and shared by the presets of one environment:
finished runs are reused, delete the folder to start over), in parallel
processes, then writes benchmarks/results/<name>.md and its figures: final
test error per space (mean +- sem over seeds), one-sided Mann-Whitney U tests
(the last algorithm lower than each other one), its test sequence length,
procedure and strategy shares, teacher shares and the learned hierarchy.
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


def one_run(args: tuple[str, str, int, int, int, str]) -> str:
    env, algo, seed, episodes, eval_every, root = args
    from sgim import run_experiment

    from report import run_folder

    out = run_folder(root, algo, seed, "summary.json")
    if out is None:
        return str(Path(root) / algo / f"seed-{seed}")
    run_experiment(env, algo, episodes, out, seed=seed, eval_every=eval_every)
    return str(out)


def main(env: str = "arm-pen-joysticks", algorithms: str = "random,sagg-riac,im-pb", name: str = "impb_setup1",
         script: str = "benchmarks/compare.py") -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default=env)
    parser.add_argument("--algorithms", default=algorithms)
    parser.add_argument("--name", default=name)
    parser.add_argument("--episodes", type=int, default=25000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--eval-every", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    a = parser.parse_args()
    algos = a.algorithms.split(",")
    root = HERE / "runs" / a.env
    jobs = [(a.env, algo, s, a.episodes, a.eval_every, str(root)) for s in range(a.seeds) for algo in algos]
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for out in pool.map(one_run, jobs):
            print("done", out, flush=True)
    sys.path.insert(0, str(HERE))
    from report import machine, write_report

    command = f"python {script} " + " ".join(sys.argv[1:])
    write_report(root, algos, HERE / "results", a.name, command.strip(), machine(), focus=algos[-1])


if __name__ == "__main__":
    main()
