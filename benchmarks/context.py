"""Learning in context (issue 18): the static algorithms on worlds that do not start the same way twice.

    python benchmarks/context.py --parts mobile,ablation,pusher --jobs 1      # this checkout ("after")
    PYTHONPATH=<before>/src python benchmarks/context.py --tag before --parts mobile,speed --jobs 1
    PYTHONPATH=<main>/src python benchmarks/context.py --tag main --parts speed --jobs 1   # optional
    python benchmarks/context.py --report                     # benchmarks/results/context.md from both

``<before>`` is a checkout of the code before issue 18 (138401f, the first parent of its merge).  Four parts,
every run in its own process with a fixed seed, results cached as
benchmarks/runs/context/<tag>/<part>/<name>/seed-<s>.json (delete to start over):

* ``mobile`` (Setup3, its world persisting over 10 resets): SAGG-RIAC, IM-PB and Random, 5 seeds x 3,000
  episodes, tested on the shipped goals (goal i from ``reset(seed=i)``, a fresh world); also with
  ``env.reset_every=1`` (every episode from the centre: the reference).  Training CPU time per episode.
  (SGIM-PB and SGIM-ACTS need teachers, and mobile-push declares none.)
* ``ablation`` (after only): the same runs with the contextual inverse model's forward check off
  (``context.forward_points=0``: the joint lookup alone) and without its correction step
  (``context.forward_step=false``).
* ``pusher``: IM-PB, 3 seeds x 5,000 episodes, on the pinned world (the preset), on a randomised one
  (``env.world_seed=none``, ``env.bounds="auto"``: the bounds of a randomised world) and on the randomised one
  with the lookup alone, each on its own test goals (random exploration; the randomised world's from each
  goal's own start seed); raw object error (m), the share within 5 cm and within 1 cm, and the error of doing
  nothing (each goal from its start).
* ``speed``: training CPU time per episode on Setup1 (arm-pen-joysticks) and mobile-push, SAGG-RIAC and IM-PB,
  5 repeats of 2,000 episodes, seed 0 (run "before", "main" (the branch this one merges into) and "after"
  side by side, so that all see the same load).

The report compares "after" with "before" (one-sided Mann-Whitney U: after lower) where both exist, and the
default with the lookup alone.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE / "runs" / "context"
MOBILE = [("sagg-riac", {}), ("im-pb", {}), ("random", {}), ("sagg-riac", {"env.reset_every": 1}),
          ("im-pb", {"env.reset_every": 1})]
ABLATION = [(a, o) for a in ("sagg-riac", "im-pb", "random")            # the forward check off, then its step off
            for o in ({"context.forward_points": 0}, {"context.forward_step": False})]
RANDOMISED = {"env.world_seed": None, "env.bounds": "auto"}
PUSHER = [("pinned", {}), ("randomised", RANDOMISED), ("randomised-lookup", {**RANDOMISED, "context.forward_points": 0})]
SUCCESS = (0.05, 0.01)


def label(algo: str, over: dict) -> str:
    return algo + "".join(f",{k}={v}" for k, v in over.items())


def job_mobile(args) -> dict:
    algo, over, seed, episodes = args
    from sgim import evaluate, load_test_goals, make_env, make_learner

    learner = make_learner(algo, "mobile-push", seed=seed, overrides=dict(over))
    load = os.getloadavg()[0]
    c0 = time.process_time()
    learner.run(episodes)
    cpu = time.process_time() - c0
    goals = load_test_goals("mobile-push")
    scores = evaluate(learner, goals, make_env("mobile-push"))
    return {"algorithm": algo, "over": over, "seed": seed, "episodes": episodes,
            "cpu_ms_per_episode": 1000 * cpu / episodes, "load": [round(load, 2), round(os.getloadavg()[0], 2)],
            "error": {k: s.error for k, s in scores.items()}, "n_primitives": {k: s.n_primitives for k, s in scores.items()}}


def job_pusher(args) -> dict:
    name, over, seed, episodes = args
    from sgim.algorithms import build_learner, make_env_from, resolve_config
    from sgim.evaluation import evaluate, goals_for
    from sgim.evaluation.test_goals import start_seeds

    config = resolve_config("gym-pusher", "im-pb", dict(over))
    eval_env = make_env_from("gym-pusher", config)
    goals = goals_for(eval_env)
    learner = build_learner("im-pb", make_env_from("gym-pusher", config), config, seed)
    load = os.getloadavg()[0]
    c0 = time.process_time()
    learner.run(episodes)
    cpu = time.process_time() - c0
    scores = evaluate(learner, goals, eval_env)
    out = {"name": name, "over": {k: v for k, v in over.items()}, "seed": seed, "episodes": episodes,
           "cpu_ms_per_episode": 1000 * cpu / episodes, "load": [round(load, 2), round(os.getloadavg()[0], 2)],
           "error": {k: s.error for k, s in scores.items()}, "error_raw": {k: s.error_raw for k, s in scores.items()}}
    raw = {k: s.raw for k, s in scores.items()}
    out["success"] = {f"{k}@{t}": float((raw[k] <= t).mean()) for k in raw for t in SUCCESS}
    stay = {}
    for k, g in goals.items():            # doing nothing: each goal against where its space starts
        starts = []
        for s in start_seeds(goals, k):
            eval_env.reset(seed=int(s))
            starts.append(eval_env.observe().outcomes[k])
        stay[k] = float(np.linalg.norm(g - np.asarray(starts), axis=1).mean())
    out["stay_raw"] = stay
    out["test_primitives"] = {k: s.n_primitives for k, s in scores.items()}
    return out


def job_speed(args) -> dict:
    algo, repeat, episodes, env = args
    from sgim import make_learner

    learner = make_learner(algo, env, seed=0)
    load = os.getloadavg()[0]
    c0 = time.process_time()
    learner.run(episodes)
    return {"algorithm": algo, "repeat": repeat, "episodes": episodes,
            "cpu_ms_per_episode": 1000 * (time.process_time() - c0) / episodes,
            "load": [round(load, 2), round(os.getloadavg()[0], 2)]}


def run(tag: str, jobs: int, parts: list[str]) -> None:
    import sgim

    todo = []
    if "mobile" in parts:
        todo += [(job_mobile, (a, o, s, 3000), f"mobile/{label(a, o)}/seed-{s}") for a, o in MOBILE for s in range(5)]
    if "ablation" in parts:
        todo += [(job_mobile, (a, o, s, 3000), f"mobile/{label(a, o)}/seed-{s}") for a, o in ABLATION for s in range(5)]
    if "pusher" in parts:
        todo += [(job_pusher, (n, dict(o), s, 5000), f"pusher/{n}/seed-{s}") for n, o in PUSHER for s in range(3)]
    if "speed" in parts:
        todo += [(job_speed, (a, r, 2000, "arm-pen-joysticks"), f"speed/{a}/repeat-{r}") for r in range(5)
                 for a in ("sagg-riac", "im-pb")]
        todo += [(job_speed, (a, r, 2000, "mobile-push"), f"speed-mobile/{a}/repeat-{r}") for r in range(5)
                 for a in ("sagg-riac", "im-pb")]
    todo = [(f, a, ROOT / tag / f"{p}.json") for f, a, p in todo if not (ROOT / tag / f"{p}.json").exists()]
    print(f"{len(todo)} runs to do with sgim from {sgim.__file__}", flush=True)
    with ProcessPoolExecutor(jobs) as pool:
        futures = [(pool.submit(f, a), path) for f, a, path in todo]
        for future, path in futures:
            result = future.result()
            result["sgim"] = sgim.__file__
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(result))
            print("done", path.relative_to(ROOT), flush=True)


def load(tag: str, part: str) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    base = ROOT / tag / part
    if base.is_dir():
        for path in sorted(base.glob("*/*.json")):
            out.setdefault(path.parent.name, []).append(json.loads(path.read_text()))
    return out


def ms(x) -> str:
    x = np.asarray(x, float)
    return f"{x.mean():.4f} +- {x.std(ddof=1) / np.sqrt(len(x)):.4f}" if len(x) > 1 else f"{x.mean():.4f}"


def _speed_rows(part: str, env: str) -> list[str]:
    sa, sb, sm = load("after", part), load("before", part), load("main", part)
    lines = []
    for name in sa:
        ca = [r["cpu_ms_per_episode"] for r in sa[name]]
        cb = [r["cpu_ms_per_episode"] for r in sb.get(name, [])]
        cm = [r["cpu_ms_per_episode"] for r in sm.get(name, [])]
        loads = [x for r in sa[name] for x in r["load"]]
        main = f"{np.mean(cm):.3f} (min {min(cm):.3f}) | {np.mean(ca) / np.mean(cm):.2f}" if cm else "- | -"
        lines.append(f"| {env} | {name} | {np.mean(cb):.3f} (min {min(cb):.3f}) | {np.mean(ca):.3f} (min {min(ca):.3f}) | "
                     f"{np.mean(ca) / np.mean(cb):.2f} | {min(ca) / min(cb):.2f} | {main} | {min(loads):.1f}-{max(loads):.1f} |"
                     if cb else f"| {env} | {name} | - | {np.mean(ca):.3f} | - | - | {main} | |")
    return lines


def _ablation_rows(after: dict) -> list[str]:
    """The forward check's share: the default against the check without its step and the lookup alone."""
    from scipy.stats import mannwhitneyu

    lines = ["## mobile-push: what the forward check does (robot and cylinder1_rel error, 5 seeds, 3,000 episodes)", "",
             "| algorithm | forward check + step (default) | check, no step | lookup alone (context.forward_points=0) | "
             "default < lookup (p) | cylinder1_rel: default | no step | lookup |", "|---|---|---|---|---|---|---|---|"]
    for algo in dict.fromkeys(a for a, _ in ABLATION):
        runs = [after.get(n, []) for n in (algo, label(algo, ABLATION[1][1]), label(algo, ABLATION[0][1]))]
        if not all(runs):
            continue
        robot = [[r["error"]["robot"] for r in rs] for rs in runs]
        rel = [[r["error"]["cylinder1_rel"] for r in rs] for rs in runs]
        p = mannwhitneyu(robot[0], robot[2], alternative="less").pvalue
        lines.append(f"| {algo} | {ms(robot[0])} | {ms(robot[1])} | {ms(robot[2])} | {p:.4f} | "
                     + " | ".join(ms(x) for x in rel) + " |")
    return lines + [""]


def report(command: str) -> None:
    from scipy.stats import mannwhitneyu

    sys.path.insert(0, str(HERE))
    from report import machine, write_results

    lines = ["# Learning in context (issue 18)", "", f"Command: `{command}` (see the script's docstring; `before` ran "
             "the same script on the code before issue 18, 138401f, through PYTHONPATH)", "", f"Machine: {machine()}", ""]
    after, before = load("after", "mobile"), load("before", "mobile")
    lines += ["## mobile-push, persistent world: final test error (normalised, mean +- sem over 5 seeds, 3,000 episodes)", "",
              "| algorithm | variant | robot before | robot after | after < before (p) | cylinder1_rel before | cylinder1_rel after | cylinder1 after | robot: seeds below 0.06 |",
              "|---|---|---|---|---|---|---|---|---|"]
    for name in [label(a, o) for a, o in MOBILE if label(a, o) in after]:
        a = after[name]
        b = before.get(name, [])
        robot_a = [r["error"]["robot"] for r in a]
        robot_b = [r["error"]["robot"] for r in b]
        p = mannwhitneyu(robot_a, robot_b, alternative="less").pvalue if len(robot_b) >= 2 else float("nan")
        algo, _, variant = name.partition(",")
        lines.append(f"| {algo} | {variant or 'reset_every=10 (default)'} | {ms(robot_b) if b else '-'} | {ms(robot_a)} | "
                     f"{p:.4f} | {ms([r['error']['cylinder1_rel'] for r in b]) if b else '-'} | "
                     f"{ms([r['error']['cylinder1_rel'] for r in a])} | {ms([r['error']['cylinder1'] for r in a])} | "
                     f"{sum(x < 0.06 for x in robot_a)} of {len(robot_a)} |")
    lines += ["", "Per seed, robot error after: " + "; ".join(
        f"{n}: " + ", ".join(f"{r['error']['robot']:.4f}" for r in sorted(v, key=lambda r: r["seed"])) for n, v in after.items()), ""]
    lines += _ablation_rows(after)
    lines += ["## Training CPU time per episode (ms; process time of each worker, 1-minute load at its start and end)", "",
              "The speed rows repeat the same episodes 5 times: the least of the repeats is the cost without the "
              "machine's other work (timeit's rule), so their ratio of the least is the one to read.", "",
              "| setup | algorithm | before | after | ratio of means | ratio of the least | main | after / main | "
              "load (after runs) |", "|---|---|---|---|---|---|---|---|---|"]
    for name in [label(a, o) for a, o in MOBILE if not o and label(a, o) in after]:
        ca = [r["cpu_ms_per_episode"] for r in after[name]]
        cb = [r["cpu_ms_per_episode"] for r in before.get(name, [])]
        loads = [x for r in after[name] for x in r["load"]]
        lines.append(f"| mobile-push (3,000-episode runs above) | {name} | {np.mean(cb):.3f} | {np.mean(ca):.3f} | {np.mean(ca) / np.mean(cb):.2f} | "
                     f"- | - | - | {min(loads):.1f}-{max(loads):.1f} |" if cb else f"| mobile-push | {name} | - | {np.mean(ca):.3f} | - | - | - | - | |")
    for part, env in (("speed", "arm-pen-joysticks"), ("speed-mobile", "mobile-push (side by side)")):
        lines += _speed_rows(part, env)
    pa = load("after", "pusher")
    if pa:
        lines += ["", "## gym-pusher, IM-PB: pinned against randomised object start (3 seeds, 5,000 episodes)", "",
                  "| world | object error (m) | object error (normalised) | within 5 cm | within 1 cm | doing nothing (m) | "
                  "fingertip error (m) | test primitives (object) | CPU ms / episode |", "|---|---|---|---|---|---|---|---|---|"]
        for name, rs in pa.items():
            lines.append(f"| {name} | {ms([r['error_raw']['object'] for r in rs])} | {ms([r['error']['object'] for r in rs])} | "
                         f"{ms([r['success']['object@0.05'] for r in rs])} | {ms([r['success']['object@0.01'] for r in rs])} | "
                         f"{np.mean([r['stay_raw']['object'] for r in rs]):.4f} | {ms([r['error_raw']['fingertip'] for r in rs])} | "
                         f"{np.mean([r['test_primitives']['object'] for r in rs]):.2f} | {np.mean([r['cpu_ms_per_episode'] for r in rs]):.2f} |")
        if "pinned" in pa and "randomised" in pa:
            pinned = np.mean([r["error_raw"]["object"] for r in pa["pinned"]])
            ratios = ", ".join(f"{n} {np.mean([r['error_raw']['object'] for r in rs]) / pinned:.2f}"
                               for n, rs in pa.items() if n != "pinned")
            lines += ["", f"Randomised / pinned object error (raw): {ratios}; the two worlds have their own test goals "
                      "and bounds, so the raw errors (m) are what compares."]
    write_results(HERE / "results" / "context.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--tag", default="after")
    parser.add_argument("--parts", default="mobile,pusher,speed")
    parser.add_argument("--report", action="store_true")
    a = parser.parse_args()
    if a.report:
        report("python benchmarks/context.py --parts speed --jobs 1 and, at the same time, PYTHONPATH=<before>/src "
               "python benchmarks/context.py --tag before --parts speed --jobs 1; then PYTHONPATH=<before>/src python "
               "benchmarks/context.py --tag before --parts mobile --jobs 1 and, at the same time, python "
               "benchmarks/context.py --parts mobile,ablation,pusher --jobs 1; python benchmarks/context.py --report")
    else:
        run(a.tag, a.jobs, a.parts.split(","))


if __name__ == "__main__":
    main()
