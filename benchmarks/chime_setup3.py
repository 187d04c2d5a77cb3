"""CHIME against Random and SAGG-RIAC on Setup3 (mobile-push): tasks that emerge, and planning through them.

    make bench-chime            # = python benchmarks/chime_setup3.py
    python benchmarks/chime_setup3.py --episodes 3000 --seeds 5 --jobs 2

CHIME starts with no task and discovers its models among all the observables;
Random and SAGG-RIAC are given the ground-truth task set (the environment's
outcome spaces).  Every (algorithm, seed) runs in its own process and leaves
benchmarks/runs/chime_setup3/<algo>/seed-<s>/result.json (reused when
present: delete the folder to start over; CHIME runs also leave their
hierarchy and timeline figures there).  Every learner is tested on the
shipped test goals (goal i from ``env.reset(seed=i)``) at the end, and at
``--eval-at`` episodes.  Object goals are split into *near* (the object starts
at most ``--far`` units from the goal, about one push) and *far* ones.  The
report benchmarks/results/chime_setup3.md gives the discovered models and
the episode of each event per seed, what CHIME's training primitives did at each
evaluation (robot and cylinder moves, a cylinder pushed by the other, button presses), the
order of discovery and the third level (a cylinder moved by the other cylinder,
the button by a cylinder), how CHIME's plans for the cylinder test goals went
per seed (positioning error of each context step, the share of its push steps
that moved the object: the planner's trace, :mod:`sgim.chime.planning`), the final
test error per space (mean +- sem over seeds, one-sided Mann-Whitney U: CHIME
lower), the near/far object errors, the CPU time per training episode of each
algorithm (process time of its worker, with the 1-minute load at its start and
end), the machine and the command.  A hand-written section starting ``## Findings``
at its end is kept when the report is written again.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ENV = "mobile-push"
OBJECTS = ("cylinder1", "cylinder2")


def one_run(args: tuple) -> str:
    algo, seed, episodes, eval_at, root = args
    from sgim import evaluate, load_test_goals, make_env, make_learner

    from report import run_folder

    out = run_folder(root, algo, seed, "result.json")
    if out is None:
        return str(Path(root) / algo / f"seed-{seed}")
    out.mkdir(parents=True)
    learner = make_learner(algo, ENV, seed=seed)
    goals = load_test_goals(ENV)
    evals, data, plans, t_train, t_eval, cpu = {}, {}, {}, 0.0, 0.0, 0.0
    load_start = os.getloadavg()[0]
    for target in sorted(set(eval_at) | {episodes}):
        t0, c0 = time.perf_counter(), time.process_time()
        learner.run(target - learner.episode)
        t1, cpu = time.perf_counter(), cpu + time.process_time() - c0
        if learner.models is not None:
            data[str(target)] = data_counts(learner.models.store, learner.env)
        distances: dict = {}
        scores = {}
        for space, g in goals.items():            # space by space: the planner's trace of the cylinder goals
            if learner.models is not None and space in OBJECTS:
                learner.models.trace = []
            d: dict = {}
            scores.update(evaluate(learner, {space: g}, make_env(ENV), distances=d))
            distances.update(d)
            if learner.models is not None and space in OBJECTS:
                plans.setdefault(str(target), {})[space] = plan_counts(learner.models.trace, space)
                learner.models.trace = None
        t_train, t_eval = t_train + t1 - t0, t_eval + time.perf_counter() - t1
        evals[target] = {"error": {k: s.error for k, s in scores.items()},
                         "primitives": {k: s.n_primitives for k, s in scores.items()},
                         "distances": {k: v.tolist() for k, v in distances.items()}}
    result = {"algorithm": algo, "seed": seed, "episodes": episodes, "train_s": round(t_train, 1),
              "train_cpu_ms_per_episode": round(1000 * cpu / episodes, 3),
              "load": [round(load_start, 2), round(os.getloadavg()[0], 2)],
              "eval_s": round(t_eval, 1), "evals": evals, "plans": plans}
    if learner.models is not None:
        from sgim.report.chime import hierarchy_figure, timeline_figure

        result["events"] = learner.models.summary()
        result["active"] = learner.models.active_models()
        result["data"] = data
        title = f"chime on {ENV}, seed {seed}, {episodes} episodes"
        hierarchy_figure(learner.models, list(learner.env.outcome_spaces), out / "chime_hierarchy.png", title)
        timeline_figure(learner.models, episodes, out / "chime_timeline.png", title)
    (out / "result.json").write_text(json.dumps(result))
    return str(out)


def data_counts(store, env) -> dict:
    """What CHIME's training primitives did: how many moved the robot and each cylinder, both cylinders, a cylinder
    that the robot's path (a straight segment from its start to its end) never came within robot radius + largest
    cylinder radius + 2 u of (so it was pushed by the other cylinder: a proxy), and changed the button."""
    n = store.n
    before, after = store.before, store.after
    moved = {k: np.abs(after[k][:n] - before[k][:n]).max(axis=1) > env.change_tolerance for k in ("robot",) + OBJECTS}
    a, b = before["robot"][:n], after["robot"][:n]
    ab = b - a
    reach = env.physics.robot_radius + env.parameters()["cylinder_radius"][1] + 2.0
    away = {}
    for k in OBJECTS:
        c = before[k][:n]
        t = np.clip(((c - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-9), 0.0, 1.0)
        away[k] = moved[k] & (np.linalg.norm(a + t[:, None] * ab - c, axis=1) > reach)
    button = after["button"][:n, 0] - before["button"][:n, 0]
    return {"primitives": int(n), **{f"moved {k}": int(v.sum()) for k, v in moved.items()},
            "moved both cylinders": int((moved[OBJECTS[0]] & moved[OBJECTS[1]]).sum()),
            **{f"{k} moved away from the robot's path": int(v.sum()) for k, v in away.items()},
            "button pressed": int((button > 0).sum()), "button released": int((button < 0).sum())}


def plan_counts(trace: list, space: str) -> dict:
    """From the planner's trace of the test goals of ``space``: the raw distance of every context step to its
    target (after it), and how many steps of a model of ``space`` (pushes) moved it."""
    ctx = [float(e[2]) for e in trace if e[0] == "context"]
    push = [bool(e[2]) for e in trace if e[0] == "step" and e[1] == space]
    return {"context": ctx, "pushes": len(push), "moved": int(sum(push))}


def third_level(events: list) -> dict | None:
    """The first discovered third-level model (a cylinder with another cylinder as input, or the button with a
    cylinder): its episode and label, and the episode by which both cylinders had a push model (input robot or
    actions), or None."""
    pushes = [e["episode"] for e in events if e["event"] == "discovered" and e["output"] in OBJECTS
              and e["inputs"][0] in ("robot", "actions")]
    for e in events:
        if e["event"] in ("discovered", "refined") and (
                (e["output"] in OBJECTS and e["inputs"][0] in OBJECTS) or (e["output"] == "button" and e["inputs"][0] in OBJECTS)):
            return {"episode": e["episode"], "model": model_label(e), "after_pushes": bool(pushes) and max(pushes) <= e["episode"]}
    return None


def start_distances() -> dict[str, np.ndarray]:
    """For each object space, the distance (units) from the object's start in test world i to test goal i."""
    from sgim import load_test_goals, make_env

    goals, env, out = load_test_goals(ENV), make_env(ENV), {}
    for space in OBJECTS:
        d = []
        for i, g in enumerate(goals[space]):
            env.reset(seed=i)
            d.append(float(np.linalg.norm(env.observe().outcomes[space] - g)))
        out[space] = np.array(d)
    return out


def mean_sem(x) -> str:
    x = np.asarray(x, dtype=float)
    sem = x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else 0.0
    return f"{x.mean():.3f} +- {sem:.3f}"


def model_label(e: dict) -> str:
    ctx = f" \\| {', '.join(e['context'])}" if e["context"] else ""
    return f"{e['output']} <- {', '.join(e['inputs'])}{ctx} ({e['form']})"


def report(root: Path, algos: list[str], seeds: int, episodes: int, far: float, command: str, wall: float) -> str:
    from report import machine
    from scipy.stats import mannwhitneyu

    runs = {a: [json.loads((root / a / f"seed-{s}" / "result.json").read_text()) for s in range(seeds)] for a in algos}
    spaces = list(runs[algos[0]][0]["evals"][str(episodes)]["error"])
    names = {"chime": "CHIME", "random": "Random", "sagg-riac": "SAGG-RIAC"}
    title = " vs ".join(names.get(a, a) for a in algos)
    lines = [f"# {title} on Setup3 (mobile-push), {episodes} episodes, {seeds} seed{'s' if seeds > 1 else ''}", "",
             f"Command: `{command}`  ", f"Machine: {machine()} (shared with other jobs)  ",
             f"Wall time of the benchmark: {wall / 60:.1f} min (finished runs reused: see the script).", ""]
    lines += ["CHIME starts with no task and discovers its models among all observables; Random and SAGG-RIAC are",
              "given the environment's outcome spaces as tasks.  Test error: normalised distance between test goal",
              "and outcome (100 shipped goals per space, goal i from `env.reset(seed=i)`), at the end of the run.", ""]
    # ---------------------------------------------------------------- discoveries
    lines += ["## Discovered models per seed (CHIME)", "",
              "Events: discovered, refined (a context added: the new model replaces the old), controllable (the "
              "output became controllable: an input of higher models), dropped.  Final: the active models at the "
              "end with their competence.", ""]
    first: dict[str, list[int]] = {}
    for r in runs.get("chime", []):
        lines.append(f"### seed {r['seed']}")
        lines.append("")
        lines.append("| episode | event | model | competence |")
        lines.append("|---:|---|---|---:|")
        for e in r["events"]:
            lines.append(f"| {e['episode']} | {e['event']} | {model_label(e)} | {e['competence']:.2f} |")
        seen = {}
        for e in r["events"]:
            if e["event"] == "discovered":
                seen.setdefault(e["output"], e["episode"])
        for k, v in seen.items():
            first.setdefault(k, []).append(v)
        active = "; ".join(f"{model_label(m)} {m['competence']:.2f}" + (" (controllable)" if m["controllable"] else "")
                           for m in r["active"])
        lines += ["", f"Final: {active}", ""]
    counted = [r for r in runs.get("chime", []) if "data" in r]
    if counted:
        keys = list(counted[0]["data"][str(episodes)])
        lines += ["### What CHIME's training primitives did (per seed)", "",
                  "A cylinder *moved away from the robot's path* moved although the robot's path (a straight segment "
                  "from its start to its end) never came within robot radius + largest cylinder radius + 2 u of it: "
                  "it was pushed by the other cylinder (a proxy).  A candidate model needs `chime.min_data` = 50 "
                  "points where its output (and its input) changed, or once the store holds more than "
                  "`chime.max_data` transitions min(50, max(`chime.min_rare` = 10, half its output's changes)).", "",
                  "| seed | episodes | " + " | ".join(keys) + " |", "|---:|---:|" + "---:|" * len(keys)]
        for r in counted:
            for at, got in sorted(r["data"].items(), key=lambda kv: int(kv[0])):
                lines.append(f"| {r['seed']} | {at} | " + " | ".join(str(got[k]) for k in keys) + " |")
        lines.append("")
    if first:
        lines += ["### Order of discovery", "", "| output | first model discovered at episode (per seed) | seeds |",
                  "|---|---|---:|"]
        for k, v in sorted(first.items(), key=lambda kv: np.median(kv[1])):
            lines.append(f"| {k} | {', '.join(map(str, v))} (median {np.median(v):.0f}) | {len(v)}/{seeds} |")
        lines.append("")
    chime_runs = runs.get("chime", [])
    if chime_runs:
        lines += ["### Third level and push inputs", "",
                  "Third level: the first discovered (or refined) model of a cylinder whose input is the other cylinder, "
                  "or of the button whose input is a cylinder; *after the pushes*: both cylinders had a push model "
                  "(input robot or actions) by then.  Push inputs: the inputs of every cylinder model ever discovered.", "",
                  "| seed | third level (episode, model) | after the pushes | inputs of the cylinder models |", "|---:|---|---|---|"]
        for r in chime_runs:
            t = third_level(r["events"])
            inputs = sorted({e["inputs"][0] for e in r["events"] if e["event"] in ("discovered", "refined")
                             and e["output"] in OBJECTS})
            lines.append(f"| {r['seed']} | " + (f"{t['episode']}: {t['model']}" if t else "none") + " | "
                         + ("yes" if t and t["after_pushes"] else ("-" if not t else "no")) + f" | {', '.join(inputs)} |")
        lines.append("")
        found = sum(third_level(r["events"]) is not None for r in chime_runs)
        lines += [f"Third level found in {found}/{len(chime_runs)} seeds.", ""]
        lines += ["### CHIME's plans for the cylinder test goals (per seed, final evaluation)", "",
                  "Context step: the planner reached a context before a push (\"get behind the object\"); its error is "
                  "the raw distance (u) between the context reached and its target.  Push step: a step of a model of "
                  "the goal's cylinder; *moved*: the cylinder changed (by more than `chime.change_tolerance`).", "",
                  "| seed | space | context steps | median error (u) | within 10 u | push steps | moved the object |",
                  "|---:|---|---:|---:|---:|---:|---:|"]
        for r in chime_runs:
            for space, got in r.get("plans", {}).get(str(episodes), {}).items():
                ctx = np.asarray(got["context"])
                med = f"{np.median(ctx):.1f}" if ctx.size else "-"
                within = f"{np.mean(ctx < 10):.0%}" if ctx.size else "-"
                moved = f"{got['moved'] / got['pushes']:.0%}" if got["pushes"] else "-"
                lines.append(f"| {r['seed']} | {space} | {ctx.size} | {med} | {within} | {got['pushes']} | {moved} |")
        lines.append("")
        allctx = np.concatenate([np.asarray(g["context"]) for r in chime_runs
                                 for g in r.get("plans", {}).get(str(episodes), {}).values()] or [np.zeros(0)])
        pushes = sum(g["pushes"] for r in chime_runs for g in r.get("plans", {}).get(str(episodes), {}).values())
        moved = sum(g["moved"] for r in chime_runs for g in r.get("plans", {}).get(str(episodes), {}).values())
        if allctx.size:
            per_seed = [np.median(np.concatenate([np.asarray(g["context"]) for g in r["plans"][str(episodes)].values()]))
                        for r in chime_runs if r.get("plans", {}).get(str(episodes))]
            lines += [f"All seeds: {allctx.size} context steps, median error {np.median(allctx):.1f} u (per seed "
                      f"{', '.join(f'{m:.1f}' for m in per_seed)}), {np.mean(allctx < 10):.0%} within 10 u; "
                      f"{pushes} push steps, {moved / max(pushes, 1):.0%} moved the object.", ""]
    # ---------------------------------------------------------------- errors
    lines += ["## Final test error per space (mean +- sem over seeds)", "",
              "| space | " + " | ".join(algos) + " | CHIME lower than (one-sided Mann-Whitney U p) |",
              "|---|" + "---:|" * len(algos) + "---|"]
    for space in spaces:
        per = {a: [r["evals"][str(episodes)]["error"][space] for r in runs[a]] for a in algos}
        tests = []
        for a in algos:
            if a != "chime" and "chime" in per:
                p = mannwhitneyu(per["chime"], per[a], alternative="less").pvalue
                tests.append(f"{a} {p:.3f}")
        lines.append(f"| {space} | " + " | ".join(mean_sem(per[a]) for a in algos) + f" | {', '.join(tests)} |")
    lines += ["", "Object goals, error per seed (CHIME; doing nothing: " + ", ".join(
        f"{k} {np.mean(start_distances()[k] / 400.0):.3f}" for k in OBJECTS) + "):", "",
              "| space | " + " | ".join(f"seed {r['seed']}" for r in runs.get("chime", [])) + " |",
              "|---|" + "---:|" * len(runs.get("chime", []))]
    for space in OBJECTS + ("button",):
        lines.append(f"| {space} | " + " | ".join(f"{r['evals'][str(episodes)]['error'][space]:.3f}"
                                                   for r in runs.get("chime", [])) + " |")
    lines.append("")
    points = sorted({int(t) for a in algos for r in runs[a] for t in r["evals"]})
    if len(points) > 1:
        lines += ["Test error at each evaluation (mean +- sem over seeds):", "",
                  "| space | algorithm | " + " | ".join(f"ep {t}" for t in points) + " |", "|---|---|" + "---:|" * len(points)]
        for space in spaces:
            for a in algos:
                lines.append(f"| {space} | {a} | " + " | ".join(
                    mean_sem([r["evals"][str(t)]["error"][space] for r in runs[a]]) for t in points) + " |")
    lines += ["", "Mean number of primitives used on the test goals:", "",
              "| space | " + " | ".join(algos) + " |", "|---|" + "---:|" * len(algos)]
    for space in spaces:
        lines.append(f"| {space} | " + " | ".join(
            f"{np.mean([r['evals'][str(episodes)]['primitives'][space] for r in runs[a]]):.1f}" for a in algos) + " |")
    # ---------------------------------------------------------------- near / far
    starts = start_distances()
    lines += ["", f"## Object goals near (start within {far:g} u of the goal) and far", "",
              "Error when doing nothing = the normalised start distance (the same for every algorithm).", "",
              "| space | goals | doing nothing | " + " | ".join(algos) + " |", "|---|---:|---:|" + "---:|" * len(algos)]
    for space in OBJECTS:
        box = 400.0
        for name, sel in (("near", starts[space] <= far), ("far", starts[space] > far)):
            if not sel.any():
                continue
            cells = []
            for a in algos:
                cells.append(mean_sem([np.asarray(r["evals"][str(episodes)]["distances"][space])[sel].mean()
                                       for r in runs[a]]))
            lines.append(f"| {space} {name} | {int(sel.sum())} | {np.mean(starts[space][sel] / box):.3f} | "
                         + " | ".join(cells) + " |")
    lines += ["", "## Time", "",
              "Training CPU time per episode (process time of the run's worker process; the machine is shared, 1-minute "
              "load at the start and end of each run), and wall time of training / evaluation (s), mean over seeds:", "",
              "| algorithm | CPU ms per training episode (per seed) | mean | load (start-end) | training / evaluation wall (s) |",
              "|---|---|---:|---|---|"]
    for a in algos:
        ms = [r.get("train_cpu_ms_per_episode", np.nan) for r in runs[a]]
        loads = ", ".join(f"{r['load'][0]:.1f}-{r['load'][1]:.1f}" for r in runs[a] if "load" in r)
        lines.append(f"| {a} | {', '.join(f'{m:.2f}' for m in ms)} | {np.mean(ms):.2f} | {loads} | "
                     f"{np.mean([r['train_s'] for r in runs[a]]):.0f} / {np.mean([r['eval_s'] for r in runs[a]]):.0f} |")
    lines.append("")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--eval-at", default="", help="extra evaluation points, comma separated")
    parser.add_argument("--far", type=float, default=150.0, help="object goals farther than this (units) are far")
    parser.add_argument("--algorithms", default="chime,random,sagg-riac")
    parser.add_argument("--name", default="chime_setup3")
    a = parser.parse_args()
    algos = a.algorithms.split(",")
    eval_at = [int(x) for x in a.eval_at.split(",") if x]
    root = HERE / "runs" / a.name
    t0 = time.perf_counter()
    jobs = [(algo, s, a.episodes, eval_at, str(root)) for algo in algos for s in range(a.seeds)]
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for out in pool.map(one_run, jobs):
            print("done", out, flush=True)
    command = "python benchmarks/chime_setup3.py " + " ".join(sys.argv[1:])
    text = report(root, algos, a.seeds, a.episodes, a.far, command.strip(), time.perf_counter() - t0)
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    target = results / f"{a.name}.md"
    from report import write_results

    write_results(target, text)                 # keeps the hand-written Findings
    if "chime" in algos:
        for fig in ("chime_hierarchy.png", "chime_timeline.png"):
            shutil.copy(root / "chime" / "seed-0" / fig, results / f"{a.name}_{fig.replace('chime_', '')}")
    print(text)


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    main()
