"""Algorithms side by side on one environment over seeds: the paper's comparisons.

    python benchmarks/compare.py --env arm-pen-joysticks --algorithms random,sagg-riac,im-pb \
        --name impb_setup1 [--episodes 25000 --seeds 5 --jobs 2]

(``impb_setup1.py``, ``sgimpb_setup1.py`` and ``setup2.py`` are presets of it.)
The runs are a sweep (:mod:`sgim.experiments.sweep`, file benchmarks/runs/<name>.toml) whose run
folders are benchmarks/runs/<env>/<algorithm>/seed-<n>: kept between invocations and shared by the
presets of one environment (finished runs are reused, unfinished ones resumed; delete a folder to
start it over).  Then it writes benchmarks/results/<name>.md and its figures from the finished runs
(:mod:`sgim.store.results`): final test error per space (mean +- sem over seeds), one-sided
Mann-Whitney U tests, and for IM-PB and SGIM-PB what the learner did (see ``report.py``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(env: str = "arm-pen-joysticks", algorithms: str = "random,sagg-riac,im-pb", name: str = "impb_setup1",
         script: str = "benchmarks/compare.py", complex_tasks: tuple[str, ...] = (), simple: str = "hand") -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default=env)
    parser.add_argument("--algorithms", default=algorithms)
    parser.add_argument("--name", default=name)
    parser.add_argument("--episodes", type=int, default=25000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--eval-every", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--report-only", action="store_true", help="write the results file from finished runs")
    a = parser.parse_args()
    from sgim.config import to_toml
    from sgim.experiments.sweep import load_sweep, run_sweep

    algos = a.algorithms.split(",")
    runs = HERE / "runs"
    runs.mkdir(exist_ok=True)
    sweep_file = runs / f"{a.name}.toml"
    sweep_file.write_text(to_toml({"sweep": {"envs": [a.env], "algorithms": algos, "seeds": list(range(a.seeds)),
                                             "episodes": a.episodes, "eval_every": a.eval_every, "out": "."}}))
    if not a.report_only:
        outcome = run_sweep(load_sweep(sweep_file), jobs=a.jobs)
        if outcome.failed:
            sys.exit(f"{len(outcome.failed)} runs failed: {', '.join(outcome.failed)}")
    sys.path.insert(0, str(HERE))
    from report import machine, write_report

    command = f"python {script} " + " ".join(sys.argv[1:])
    write_report(runs / a.env, algos, HERE / "results", a.name, command.strip(), machine(),
                 complex_tasks=complex_tasks, simple=simple)


if __name__ == "__main__":
    main()
