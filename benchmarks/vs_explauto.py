"""sgim side by side with explauto 1.4.0 on explauto's simple arm: one command.

    .venv/bin/python benchmarks/vs_explauto.py          (or: make bench-explauto)

1. Installs explauto 1.4.0 in its own venv under ``--cache``
   (default ``~/.cache/sgim-bench/explauto-venv``), once: it needs
   ``setuptools<58`` (its setup.py uses ``use_2to3``, built without build
   isolation), ``numpy<1.24`` (it uses ``np.float`` and ``np.int``) and
   matplotlib (imported by its ``tree`` interest model); pip brings scipy and
   scikit-learn.  explauto is GPL: it runs only as a separate process
   (``benchmarks/explauto_runner.py`` under that venv's python); sgim never
   imports it.
2. Runs both libraries alternately, each run a fresh process, on the same
   100 test goals (sgim's shipped ``simple-arm`` goals, handed to explauto
   as a text file): goal babbling with a 1-nearest-neighbour inverse model
   and Gaussian exploration noise of std 0.1 of each joint's range, with
   explauto's ``tree`` vs sgim's ``sagg-riac`` interest, and random goals in
   both; ``--seeds`` seeds, tested at ``--checkpoints`` iterations.  sgim runs twice: as Alg. 1
   (one episode at a time, like explauto) and with ``learner.batch = --batch`` (B goals chosen
   from the interest map as it stands, then run and learned from: ``sgim.batch``).
   Errors are Euclidean distances in the hand's own units (sgim's
   ``error_raw``); iterations per second exclude the evaluations.
3. Writes the raw results (``--json``) and the report (``--report``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from checkpoints import timed_checkpoints  # beside this file
from report import write_results

HERE = Path(__file__).resolve().parent
EXPLAUTO = "explauto==1.4.0"
CONSTRAINTS = "setuptools<58\nnumpy<1.24\n"
CHECKPOINTS = (100, 500, 1000, 2000, 10000)
INTEREST = ("tree", "random")

# sgim's equivalent of explauto's nearest_neighbor 'default' (sigma_explo_ratio 0.1 = std 0.1 of each motor range,
# always the perturbed 1-NN, never a random action once a point is known)
SGIM_COMMON = {"explore.noise": 0.1, "explore.random_rate": 0.0, "explore.neighbours": 1}
SGIM_INTEREST = {
    "tree": {},                                                           # sagg-riac's interest map, defaults
    "random": {"interest.p_interest": 0.0, "interest.p_random": 1.0, "interest.p_poor": 0.0},
}


# ---------------------------------------------------------------------- explauto venv
def explauto_python(cache: Path) -> Path:
    """The explauto venv's python, made on first use (see the module docstring)."""
    venv = cache / "explauto-venv"
    python = venv / "bin" / "python"
    ready = venv / ".sgim-ready"
    if ready.is_file() and ready.read_text() == EXPLAUTO:
        return python
    print(f"installing {EXPLAUTO} in {venv} (once)", flush=True)
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
    constraints = venv / "constraints.txt"
    constraints.write_text(CONSTRAINTS)
    pip = [str(python), "-m", "pip", "install", "--quiet", "-c", str(constraints)]
    subprocess.run(pip + ["setuptools<58", "wheel"], check=True)
    subprocess.run(pip + ["--no-build-isolation", EXPLAUTO, "matplotlib"], check=True)
    ready.write_text(EXPLAUTO)
    return python


# ---------------------------------------------------------------------- sgim worker
def sgim_worker(interest: str, seed: int, goals_file: Path, checkpoints: list[int], batch: int = 1) -> dict:
    """One sgim run (in its own process): errors and cumulative training time at each checkpoint."""
    import scipy

    import sgim
    from sgim.algorithms import make_learner
    from sgim.envs import make_env
    from sgim.evaluation import evaluate

    goals = {"hand": np.loadtxt(goals_file, ndmin=2)}
    learner = make_learner("sagg-riac", "simple-arm", seed=seed, overrides={**SGIM_COMMON, **SGIM_INTEREST[interest], "learner.batch": batch})
    eval_env = make_env("simple-arm")
    out = timed_checkpoints(learner.run, lambda: evaluate(learner, goals, eval_env)["hand"].error_raw, checkpoints)
    return {"library": label(batch), "version": sgim.__version__, "interest": interest, "seed": seed, "batch": batch,
            "checkpoints": out, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__}


# ---------------------------------------------------------------------- orchestration
def run_one(cmd: list[str]) -> dict:
    load = os.getloadavg()[0]
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["load_1min_at_start"] = load
    return result


def machine() -> dict:
    cpu = "unknown"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    return {"cores": os.cpu_count(), "cpu": cpu, "platform": platform.platform()}


def _relative(path: str) -> str:
    """``path`` relative to the repository when inside it (the command as typed from the repository root)."""
    try:
        return str(Path(path).absolute().relative_to(HERE.parent))
    except ValueError:
        return str(path)


def sem(values: list[float]) -> float:
    return statistics.stdev(values) / len(values) ** 0.5 if len(values) > 1 else float("nan")


def label(batch: int) -> str:
    """The library name of an sgim run: ``sgim`` (Alg. 1, one episode at a time) or ``sgim batch B``."""
    return "sgim" if batch == 1 else f"sgim batch {batch}"


def libraries(runs: list[dict]) -> list[str]:
    """explauto first, then sgim by batch size."""
    return list(dict.fromkeys(r["library"] for r in sorted(runs, key=lambda r: (r["library"] != "explauto",
                                                                                 r.get("batch", 0)))))


def summarise(runs: list[dict], checkpoints: list[int]) -> dict:
    """{interest: {library: {checkpoint: {it_s_median, cpu_it_s_median, error_mean, error_sem}}}}."""
    out: dict = {}
    for interest in INTEREST:
        for lib in libraries(runs):
            rows = [r for r in runs if r["interest"] == interest and r["library"] == lib]
            if not rows:
                continue
            cell = {}
            for j, c in enumerate(checkpoints):
                its = [r["checkpoints"][j]["iterations"] / r["checkpoints"][j]["train_time_s"] for r in rows]
                cpu = [r["checkpoints"][j]["iterations"] / r["checkpoints"][j]["train_cpu_s"] for r in rows]
                errs = [r["checkpoints"][j]["error"] for r in rows]
                cell[c] = {"it_s_median": statistics.median(its), "it_s_all": its,
                           "cpu_it_s_median": statistics.median(cpu), "cpu_it_s_all": cpu,
                           "error_mean": statistics.fmean(errs), "error_sem": sem(errs)}
            out.setdefault(interest, {})[lib] = cell
    return out


def report(info: dict, summary: dict, checkpoints: list[int]) -> str:
    seeds = info["seeds"]
    lib = {r["library"]: r for r in info["runs"]}
    loads = [r["load_1min_at_start"] for r in info["runs"]]
    batch = max(r.get("batch", 1) for r in info["runs"])
    lines = [
        "# sgim vs explauto 1.4.0 on explauto's simple arm",
        "",
        "Made by `benchmarks/vs_explauto.py` (do not edit the tables by hand: rerun it; a rerun keeps the Findings).",
        "",
        "## Machine and command",
        "",
        f"- {info['machine']['cores']} cores, {info['machine']['cpu']}, {info['machine']['platform']}; "
        "shared with other developers' jobs, so timings are noisy: the libraries were run alternately "
        "(one fresh process per run, the order rotated from one seed to the next) so that load weighs on all alike.",
        f"- load (1-minute average): {info['uptime_before']} before, {info['uptime_after']} after; at the start of "
        f"the runs min {min(loads):.2f}, median {statistics.median(loads):.2f}, max {max(loads):.2f}.",
        f"- sgim {lib['sgim']['version']}: Python {lib['sgim']['python']}, numpy {lib['sgim']['numpy']}, "
        f"scipy {lib['sgim']['scipy']}.",
        f"- explauto {lib['explauto']['version']} (its own venv): Python {lib['explauto']['python']}, "
        f"numpy {lib['explauto']['numpy']}.",
        f"- command: `{info['command']}` ({info['wall_s']:.0f} s in all, {len(seeds)} seeds: {seeds}).",
        "",
        "## Configuration (what makes the runs the same experiment)",
        "",
        "| | explauto | sgim |",
        "|---|---|---|",
        "| environment | `simple_arm` 'low_dimensional': 3 joints in [-pi/3, pi/3], links (9, 3, 1)/13, "
        "hand + N(0, 0.02^2) | `simple-arm`: the same equations, noise from the env's own Generator |",
        "| babbling | goal babbling (`babbling_mode='goal'`) | `sagg-riac`, one primitive |",
        "| inverse model | `nearest_neighbor` 'default': 1-NN in the hand space, raw units | 1-NN "
        "(`explore.neighbours=1`) in the hand space normalised to the unit box |",
        "| exploration | NN's posture + N(0, (0.1 range)^2), clipped (`sigma_explo_ratio=0.1`) | "
        "`explore.noise=0.1` (std as a fraction of the range), clipped; `explore.random_rate=0` |",
        "| first iterations | random postures for the first 2 (until two different hands are known) | a random "
        "posture for the first (until one hand is known); with batches, for the whole first batch |",
        "| interest 'tree' | `tree` 'default': SAGG-RIAC tree, 100 points per region, progress window 50, "
        "softmax over leaves (progress x volume, temperature 0.2), competence exp(-d) | `sagg-riac` defaults: "
        "split above 50 goals, window 20, 70 % interest-proportional / 20 % random / 10 % near poor goals, "
        "competence exp(-d_normalised / 0.25) |",
        "| interest 'random' | `random`: goals uniform in the hand bounds | `interest.p_interest=0, "
        "interest.p_random=1, interest.p_poor=0`: goals uniform in the hand bounds |",
        "| episodes | one at a time | `sgim`: one at a time (Alg. 1, `learner.batch=1`); "
        f"`sgim batch {batch}`: `learner.batch={batch}`, {batch} goals chosen from the interest map as it stands, "
        "their means from the memory as it stands, then run and learned from in order (`sgim.batch`) |",
        "| percept | clipped to the hand bounds by the agent | clipped to the hand bounds by the env |",
        "| test | explauto `Evaluation` 'inverse': 1-NN without noise, hand observed with noise | "
        "`evaluate`: 1-NN without noise, hand observed with noise, `error_raw` |",
        "| timing | `Experiment.run` (its logging included) between checkpoints | `Learner.run` between checkpoints |",
        "",
        "All are tested on the same 100 goals (`src/sgim/data/test_goals/simple-arm.npz`), at "
        f"{', '.join(f'{c:,}' for c in checkpoints)} iterations; the noise of the test executions alone "
        "puts a floor of about 0.025 (the mean norm of a 2-D N(0, 0.02^2)) under every error.",
        "",
    ]
    for interest in INTEREST:
        if interest not in summary or "explauto" not in summary[interest] or len(summary[interest]) < 2:
            continue
        e = summary[interest]["explauto"]
        ours = [k for k in summary[interest] if k != "explauto"]
        title = "explauto `tree` vs sgim `sagg-riac`" if interest == "tree" else "random goals in both"
        lines += [
            f"## {title}",
            "",
            "Iterations per second up to each checkpoint, training only (median over seeds), by the process's own "
            "CPU time (less sensitive to the other jobs on the machine) and by the wall clock, with each sgim "
            "variant's ratio to explauto.",
            "",
            "| iterations | explauto it/s (CPU) | " + " | ".join(f"{k} it/s (CPU) | x" for k in ours)
            + " | explauto it/s (wall) | " + " | ".join(f"{k} it/s (wall) | x" for k in ours) + " |",
            "|---:" * (2 + 4 * len(ours) + 1) + "|",
        ]
        for c in checkpoints:
            cpu = [f"{summary[interest][k][c]['cpu_it_s_median']:,.0f} | "
                   f"{summary[interest][k][c]['cpu_it_s_median'] / e[c]['cpu_it_s_median']:.2f}" for k in ours]
            wall = [f"{summary[interest][k][c]['it_s_median']:,.0f} | "
                    f"{summary[interest][k][c]['it_s_median'] / e[c]['it_s_median']:.2f}" for k in ours]
            lines.append(f"| {c:,} | {e[c]['cpu_it_s_median']:,.0f} | " + " | ".join(cpu)
                         + f" | {e[c]['it_s_median']:,.0f} | " + " | ".join(wall) + " |")
        lines += [
            "",
            "Mean test error (mean +- sem over seeds, hand units):",
            "",
            "| iterations | explauto | " + " | ".join(ours) + " |",
            "|---:" * (2 + len(ours)) + "|",
        ]
        for c in checkpoints:
            lines.append(f"| {c:,} | " + " | ".join(f"{summary[interest][k][c]['error_mean']:.4f} +- "
                                                     f"{summary[interest][k][c]['error_sem']:.4f}"
                                                     for k in ["explauto", *ours]) + " |")
        lines.append("")
    lines += ["## Against the target", "",
              "Target: sgim at >= 10x explauto's iterations per second (by CPU time and by the wall clock) at equal "
              "or lower mean error.", ""]
    for interest in INTEREST:
        if interest not in summary or "explauto" not in summary[interest]:
            continue
        for k in summary[interest]:
            if k == "explauto":
                continue
            for c in (2000, 10000):
                if c in summary[interest][k]:
                    a, b = summary[interest][k][c], summary[interest]["explauto"][c]
                    ratio = a["it_s_median"] / b["it_s_median"]
                    cpu_ratio = a["cpu_it_s_median"] / b["cpu_it_s_median"]
                    verdict = "met" if min(ratio, cpu_ratio) >= 10 and a["error_mean"] <= b["error_mean"] else "NOT met"
                    lines.append(f"- {interest}, {k}, {c:,} iterations: {cpu_ratio:.2f}x explauto's speed by CPU "
                                 f"time ({ratio:.2f}x by the wall clock), error {a['error_mean']:.4f} +- "
                                 f"{a['error_sem']:.4f} vs {b['error_mean']:.4f} +- {b['error_sem']:.4f}: the target "
                                 f"is {verdict}.")
    lines += ["", "## Notes", ""]
    if "tree" in summary and "explauto" in summary["tree"]:
        e = summary["tree"]["explauto"]
        first, last = checkpoints[0], checkpoints[-1]
        lines.append(f"- explauto's `tree` slows down as it learns ({e[first]['cpu_it_s_median']:,.0f} it/s of CPU over "
                     f"the first {first:,} iterations, {e[last]['cpu_it_s_median']:,.0f} over {last:,}): every iteration "
                     "appends to its whole data array (`np.append`) and recomputes the progress of the nodes on its path.")
    lines.append(f"- With batches, the first {batch} episodes are random postures (nothing is known when the first "
                 "batch is planned), and each batch's goals and means ignore the batch's own episodes.")
    lines.append("- Where sgim's time goes per episode, one at a time and in batches: "
                 "`benchmarks/results/profile_simple_arm.md`.")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (0 .. n-1)")
    p.add_argument("--checkpoints", default=",".join(map(str, CHECKPOINTS)), help="iteration counts, increasing")
    p.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "sgim-bench")
    p.add_argument("--json", type=Path, default=HERE / "results" / "vs_explauto.json")
    p.add_argument("--report", type=Path, default=HERE / "results" / "vs_explauto.md")
    p.add_argument("--batch", type=int, default=64, help="learner.batch of the batched sgim runs (1: none)")
    p.add_argument("--worker", choices=INTEREST, help=argparse.SUPPRESS)
    p.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--goals", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args()
    checkpoints = [int(c) for c in args.checkpoints.split(",")]
    if any(b <= a for a, b in zip(checkpoints, checkpoints[1:])) or checkpoints[0] < 1:
        p.error(f"--checkpoints must be increasing positive integers, got {args.checkpoints}")
    if args.seeds < 1:
        p.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.batch < 1:
        p.error(f"--batch must be >= 1, got {args.batch}")
    if args.worker:
        json.dump(sgim_worker(args.worker, args.seed, args.goals, checkpoints, args.batch), sys.stdout)
        print()
        return

    from sgim.evaluation import load

    t0 = time.perf_counter()
    python = explauto_python(args.cache)
    args.cache.mkdir(parents=True, exist_ok=True)
    goals_file = args.cache / "simple-arm-test-goals.txt"
    np.savetxt(goals_file, load("simple-arm")["hand"], fmt="%.17g")
    cp = ",".join(map(str, checkpoints))
    uptime_before = " ".join(f"{x:.2f}" for x in os.getloadavg())
    runs, turn = [], 0
    batches = sorted({1, args.batch})
    for seed in range(args.seeds):
        for interest in INTEREST:
            cmds = {label(b): [sys.executable, str(Path(__file__).resolve()), "--worker", interest, "--seed", str(seed),
                               "--goals", str(goals_file), "--checkpoints", cp, "--batch", str(b)] for b in batches}
            cmds["explauto"] = [str(python), str(HERE / "explauto_runner.py"), "--interest", interest, "--seed",
                                str(seed), "--goals", str(goals_file), "--checkpoints", cp]
            order = list(cmds)
            order = order[turn % len(order):] + order[: turn % len(order)]   # rotated: load weighs on all alike
            turn += 1
            for lib in order:
                r = run_one(cmds[lib])
                last = r["checkpoints"][-1]
                print(f"{lib:14s} {interest:6s} seed {seed}: {last['iterations'] / last['train_cpu_s']:8.0f} it/s (CPU), "
                      f"error {last['error']:.4f}  (load {r['load_1min_at_start']:.2f})", flush=True)
                runs.append(r)
    info = {
        "command": " ".join([_relative(sys.executable), _relative(__file__), *sys.argv[1:]]),
        "machine": machine(), "seeds": list(range(args.seeds)), "checkpoints": checkpoints,
        "uptime_before": uptime_before, "uptime_after": " ".join(f"{x:.2f}" for x in os.getloadavg()),
        "wall_s": time.perf_counter() - t0, "runs": runs,
    }
    summary = summarise(runs, checkpoints)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({**info, "summary": {k: {lib: {str(c): v for c, v in cells.items()}
                                                                 for lib, cells in d.items()}
                                                             for k, d in summary.items()}}, indent=1))
    write_results(args.report, report(info, summary, checkpoints))
    print(f"wrote {args.report} and {args.json}")


if __name__ == "__main__":
    main()
