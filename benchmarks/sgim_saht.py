"""SGIM-SAHT against the partial algorithms on the three setups (issue 19): `python benchmarks/sgim_saht.py`.

    python benchmarks/sgim_saht.py [--setups 1,2,3] [--episodes12 25000] [--episodes3 3000] [--seeds 5]
                                   [--long 10000] [--jobs 2] [--cost 500] [--cost-end 200] [--report-only]

The full version (the issue's): 5 seeds on each setup, Setup1 and Setup2 at 25,000 episodes, Setup3 at
3,000, and one 10,000-episode sgim-saht run on Setup3 (``--long``, seed 0).  On each setup the partial
algorithms run in the same benchmark: Random, SAGG-RIAC, IM-PB, SGIM-PB (where the env has teachers) and
CHIME.  The runs are sweeps (:mod:`sgim.experiments.sweep`) into
benchmarks/runs/sgim_saht/e<episodes>/<env>/<algorithm>/seed-<n> (kept between invocations: finished
runs reused, unfinished resumed).  ``--cost N``: before the runs, each algorithm's CPU time per episode
(``time.process_time``) over N episodes in this process, seed 0; ``--cost-end N``: after them, over N more
episodes from seed 0's final checkpoint (the cost where the runs ended).

The results file benchmarks/results/sgim_saht.md (and its figures) holds, per setup: the final test error
per space (mean +- sem), the issue's Done-when checks with their numbers (no worse than the best partial
algorithm by more than 2 sem on each space; one-sided Mann-Whitney U, p < 0.05 against every partial
algorithm on a top task; order of task emergence; the merged H against the setup's decompositions;
teacher requests; cost per episode), and a timeline figure of task emergence over seeds.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from report import machine, write_results  # noqa: E402

SETUPS = {
    "1": dict(env="arm-pen-joysticks", top=("drawing", "character"), simple="hand",
              order=[["hand"], ["pen", "joystick1", "joystick2"], ["drawing", "character"]],
              decompositions={"drawing": [("pen",)], "character": [("joystick1",), ("joystick2",)]},
              built_on={"pen": [("hand",)], "joystick1": [("hand",)], "joystick2": [("hand",)], "drawing": [("pen",)],
                        "character": [("joystick1", "joystick2")]}),
    "2": dict(env="arm-sounds", top=("tune", "blue_sound", "green_sound"), simple="hand",
              order=[["hand"], ["blue", "green"], ["blue_sound", "green_sound"], ["tune"]],
              decompositions={"blue_sound": [("blue", "hand")], "green_sound": [("green", "hand")],
                              "tune": [("blue_sound",), ("green_sound",)]},
              built_on={"blue": [("hand",)], "green": [("hand",)], "blue_sound": [("blue", "hand")],
                        "green_sound": [("green", "hand")], "tune": [("blue_sound", "green_sound")]}),
    "3": dict(env="mobile-push", top=("cylinder1", "cylinder2", "button"), simple="robot",
              order=[["robot"], ["cylinder1_rel", "cylinder2_rel", "cylinder1", "cylinder2", "cylinder1_rel_cylinder2",
                                 "cylinder1_rel_button", "cylinder2_rel_button"], ["button"]],
              decompositions={"cylinder1": [("robot",)], "cylinder2": [("robot",)]},
              built_on={**{k: [("robot",)] for k in ("cylinder1_rel", "cylinder2_rel", "cylinder1", "cylinder2",
                                                     "cylinder1_rel_cylinder2", "cylinder1_rel_button",
                                                     "cylinder2_rel_button")},
                        "button": [("cylinder1",), ("cylinder2",)]}),
}
"""Per setup: its top tasks, the simple task, the developmental levels (the issue's: hand / robot first;
pen, objects, joysticks next; drawing, character, sounds, tune, pushes by other objects last; on Setup3 every
view of a cylinder is a cylinder's level, and the button, pressed by a pushed cylinder, is above), the
decompositions it is built on (each a list of alternatives; met when H has an edge task -> every space of one)
and, per task, the tasks it is built on (alternatives again: met when every task of one emerged no later)."""

PARTIAL = ["random", "sagg-riac", "im-pb", "sgim-pb", "chime"]
FOCUS = "sgim-saht"


META = ("episodes", "from", "repeats", "load")   # the keys of a costs entry that are not algorithms


def algorithms_of(env: str) -> list[str]:
    from sgim.envs import make_env

    teachers = bool(make_env(env).default_teachers())
    return [a for a in PARTIAL if teachers or a not in ("sgim-pb",)] + [FOCUS]


def cost(env: str, algos: list[str], episodes: int) -> dict[str, float]:
    """CPU seconds per episode of each algorithm over ``episodes`` episodes (seed 0), in this process."""
    from sgim import make_learner

    out = {}
    for algo in algos:
        learner = make_learner(algo, env, seed=0)
        t = time.process_time()
        learner.run(episodes)
        out[algo] = (time.process_time() - t) / episodes
        print(f"cost {env} {algo}: {out[algo] * 1000:.2f} ms/episode", flush=True)
    return out


def cost_at_end(root: Path, algos: list[str], episodes: int, repeats: int = 3) -> dict[str, float]:
    """CPU seconds per episode of each algorithm over ``episodes`` more episodes from seed 0's final checkpoint
    (the cost where the run ended: memory and models grown), in this process: the least of ``repeats`` runs
    of the same episodes (the algorithms taking turns), as timeit does, since a shared machine only adds time."""
    from sgim.store import checkpoint as ck

    found = {a: sorted((root / a / "seed-0" / "checkpoints").glob("ckpt-*.npz")) for a in algos}
    found = {a: f[-1] for a, f in found.items() if f and (root / a / "seed-0" / "summary.json").exists()}
    out = {a: math.inf for a in found}
    for _ in range(repeats):
        for algo, file in found.items():
            learner = ck.load(file)[0]["learner"]
            t = time.process_time()
            learner.run(episodes)
            out[algo] = min(out[algo], (time.process_time() - t) / episodes)
    for algo, c in out.items():
        print(f"cost at the end {root.name} {algo}: {c * 1000:.2f} ms/episode (least of {repeats})", flush=True)
    return out


def sweep(root: Path, name: str, env: str, algos: list[str], seeds: list[int], episodes: int, jobs: int,
          report_only: bool) -> Path:
    from sgim.config import to_toml
    from sgim.experiments.sweep import load_sweep, run_sweep

    folder = root / f"e{episodes}"
    folder.mkdir(parents=True, exist_ok=True)
    file = folder / f"{name}.toml"
    file.write_text(to_toml({"sweep": {"envs": [env], "algorithms": algos, "seeds": seeds, "episodes": episodes,
                                       "eval_every": max(episodes // 10, 1), "out": "."}}))
    if not report_only:
        outcome = run_sweep(load_sweep(file), jobs=jobs)
        if outcome.failed:
            print(f"{len(outcome.failed)} runs failed: {', '.join(outcome.failed)}", file=sys.stderr)
    return folder / env


def finished(root: Path, algos: list[str]) -> dict[str, list[dict]]:
    out = {}
    for algo in algos:
        out[algo] = [json.loads((p / "summary.json").read_text())
                     for p in sorted((root / algo).glob("seed-*")) if (p / "summary.json").exists()]
    return out


def sem(x) -> float:
    x = np.asarray(x, float)
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def emergence(summary: dict) -> dict[str, int]:
    """{space: episode of the first discovered model of that output}."""
    out: dict[str, int] = {}
    for e in summary.get("discovered_models", []):
        if e["event"] == "discovered":
            out.setdefault(e["output"], int(e["episode"]))
    return out


def built_on_late(at: dict[str, int], built_on: dict) -> list[str]:
    """The emerged tasks that emerged before every alternative of the tasks they are built on had (a task
    that never emerged counts as later)."""
    return [t for t, e in at.items() if t in built_on
            and not any(all(at.get(b, np.inf) <= e for b in alt) for alt in built_on[t])]


def h_edges(summary: dict, task: str) -> set[str]:
    """The spaces the merged H links ``task`` to: summary.json's ``hierarchy_merged`` (any weight), and the
    test-phase pairs of at least 0.1 (``hierarchy``; runs written before ``hierarchy_merged`` held them as
    ``test``)."""
    h = summary.get("hierarchy_merged", {})
    edges = {s for s, e in h.get(task, {}).items() if any(v > 0 for v in e.values())}
    return edges | {s for pair, share in summary.get("hierarchy", {}).get(task, {}).items() if share >= 0.1
                    for s in pair.split(",") if s != task}


def recovered(summary: dict, decompositions: dict, through: bool = False) -> dict[str, bool]:
    """Whether the merged H has edges task -> every space of one alternative (:func:`h_edges`); with
    ``through``, paths instead of edges (blue_sound -> blue -> hand: CHIME's chain of models, the input's
    own models standing for the subgoal that moves it)."""
    reach = h_edges
    if through:
        import networkx as nx

        tasks = set(summary.get("hierarchy_merged", {})) | set(summary.get("hierarchy", {}))
        graph = nx.DiGraph((t, s) for t in tasks for s in h_edges(summary, t))
        reach = lambda _, task: nx.descendants(graph, task) if task in graph else set()   # noqa: E731
    return {task: any(set(alt) <= reach(summary, task) for alt in alternatives)
            for task, alternatives in decompositions.items()}


def timeline_figure(runs: list[dict], order: list[list[str]], path: Path, title: str) -> None:
    from sgim.report.draw import _pyplot, save_figure

    plt = _pyplot()
    spaces = [s for level in order for s in level]
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(spaces) + 1.8))
    colours = plt.get_cmap("tab10")
    for k, summary in enumerate(runs):
        em = emergence(summary)
        ys = [i + (k - len(runs) / 2) * 0.08 for i, s in enumerate(spaces) if s in em]
        xs = [em[s] for s in spaces if s in em]
        ax.scatter(xs, ys, s=36, color=colours(k % 10), label=f"seed {summary['seed']}", edgecolors="black",
                   linewidths=0.4, zorder=3)
    level_of = {s: i for i, level in enumerate(order) for s in level}
    ax.set_yticks(range(len(spaces)), [f"{s}  (level {level_of[s]})" for s in spaces], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, max(runs[0]["episodes"], 1) if runs else 1)
    ax.set_xlabel("episode its first model was discovered (the task emerges); a space without a dot never did")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def report_setup(key: str, root: Path, algos: list[str], costs: dict | None, results: Path) -> list[str]:
    spec = SETUPS[key]
    env = spec["env"]
    runs = finished(root, algos)
    if not runs.get(FOCUS):
        return [f"## Setup{key} ({env})", "", "No finished sgim-saht run.", ""]
    spaces = list(runs[FOCUS][0]["final_error"])
    episodes = runs[FOCUS][0]["episodes"]
    partial = [a for a in algos if a != FOCUS and runs.get(a)]
    lines = [f"## Setup{key} ({env}), {episodes} episodes", "",
             "Seeds per algorithm: " + ", ".join(f"{a} {len(runs[a])}" for a in algos) + ".", "",
             "### Final test error per space (normalised distance, mean +- sem over seeds)", "",
             "| space | " + " | ".join(algos) + " |", "|---|" + "---|" * len(algos)]
    err = {(a, s): [r["final_error"][s] for r in runs[a]] for a in algos for s in spaces if runs.get(a)}
    for s in spaces:
        lines.append(f"| {s} | " + " | ".join(
            f"{np.mean(err[(a, s)]):.4f} +- {sem(err[(a, s)]):.4f}" if (a, s) in err else "-" for a in algos) + " |")
    # 1. no worse than the best partial by more than 2 sem; strictly lower than every partial on a top task
    lines += ["", "### Done when: no worse than the best partial algorithm by more than 2 sem (on every space)", "",
              "| space | best partial | its mean | sgim-saht mean | 2 sem (sgim-saht, best) | holds |", "|---|---|---|---|---|---|"]
    worse = []
    for s in spaces:
        best = min(partial, key=lambda a: np.mean(err[(a, s)]))
        m_best, m_me = np.mean(err[(best, s)]), np.mean(err[(FOCUS, s)])
        band = 2 * np.nanmax([sem(err[(FOCUS, s)]), sem(err[(best, s)]), 0.0])
        ok = m_me <= m_best + band
        worse += [] if ok else [s]
        lines.append(f"| {s} | {best} | {m_best:.4f} | {m_me:.4f} | {band:.4f} | {'yes' if ok else 'NO'} |")
    lines += ["", f"Holds on {len(spaces) - len(worse)} of {len(spaces)} spaces" + (f" (not: {', '.join(worse)})." if worse else "."),
              "", "### Done when: strictly lower than every partial algorithm on a top task (one-sided Mann-Whitney U, p-values)", "",
              "| top task | " + " | ".join(f"< {a}" for a in partial) + " | all p < 0.05 |", "|---|" + "---|" * (len(partial) + 1)]
    wins = []
    for s in spaces:
        if s not in spec["top"]:
            continue
        ps = [mannwhitneyu(err[(FOCUS, s)], err[(a, s)], alternative="less").pvalue for a in partial]
        ok = all(p < 0.05 for p in ps)
        wins += [s] if ok else []
        lines.append(f"| {s} | " + " | ".join(f"{p:.4f}" for p in ps) + f" | {'yes' if ok else 'no'} |")
    n_seeds = len(runs[FOCUS])
    lines += ["", ("Holds on " + ", ".join(wins) + ".") if wins else
              f"Holds on no top task (with {n_seeds} seeds the smallest one-sided p is "
              f"{mannwhitneyu(np.zeros(n_seeds), np.ones(n_seeds), alternative='less').pvalue:.4f}).", ""]
    # 2. emergence order
    fig = results / f"sgim_saht_setup{key}_timeline.png"
    timeline_figure(runs[FOCUS], spec["order"], fig, f"sgim-saht on {env}: when each task emerged, per seed")
    level_of = {s: i for i, level in enumerate(spec["order"]) for s in level}
    lines += ["### Done when: tasks emerge in developmental order", "",
              "| seed | tasks in order of emergence (episode) | order respected |", "|---|---|---|"]
    ordered = 0
    for r in runs[FOCUS]:
        em = sorted(emergence(r).items(), key=lambda kv: kv[1])
        at = dict(em)
        # respected: no task emerged before a task of a lower level (one that never emerged counts as later)
        ok = bool(em) and all(at.get(low, np.inf) <= at[high] for high in at for low in level_of
                              if level_of[low] < level_of.get(high, 99))
        ordered += ok
        lines.append(f"| {r['seed']} | " + ", ".join(f"{s} ({e})" for s, e in em) + f" | {'yes' if ok else 'no'} |")
    lines += ["", f"Order respected (no task emerged before one of a lower level; one that never emerged counts "
              f"as later) in {ordered} of {n_seeds} seeds (levels: "
              + "; ".join(f"{i}: {', '.join(l)}" for i, l in enumerate(spec["order"])) + f").  ![timeline]({fig.name})", ""]
    late = [built_on_late(emergence(r), spec["built_on"]) for r in runs[FOCUS]]
    lines += ["Built on (a weaker reading, not the issue's: each task emerged no earlier than the tasks it is built "
              "on, " + "; ".join(f"{t} <- {' or '.join('(' + ', '.join(a) + ')' for a in alts)}"
                                 for t, alts in spec["built_on"].items())
              + f") in {sum(not x for x in late)} of {n_seeds} seeds"
              + "".join(f"; seed {r['seed']}: {', '.join(x)} before what it is built on"
                        for r, x in zip(runs[FOCUS], late) if x) + ".", ""]
    # 3. merged H
    lines += ["### Done when: the merged H recovers the setup's decompositions (in at least 3 of 5 seeds)", "",
              "| decomposition | seeds where H has it |", "|---|---|"]
    for task, alts in spec["decompositions"].items():
        got = [r["seed"] for r in runs[FOCUS] if recovered(r, {task: alts})[task]]
        lines.append(f"| {task} <- {' or '.join('(' + ', '.join(a) + ')' for a in alts)} | {len(got)} of {n_seeds} {got} |")
    through = {task: [r["seed"] for r in runs[FOCUS] if recovered(r, {task: alts}, through=True)[task]]
               for task, alts in spec["decompositions"].items()}
    top = {task: [max(r.get("hierarchy_learned", {}).get(task, {"-": 0}).items(), key=lambda kv: kv[1])
                  for r in runs[FOCUS]] for task in spec["decompositions"]}
    lines += ["", "Through paths (a weaker reading, not the issue's: every space of the decomposition reachable from "
              "the task in H, e.g. blue_sound -> blue -> hand through the models' chain): "
              + "; ".join(f"{t} {len(s)} of {n_seeds}" for t, s in through.items()) + ".  The procedures' H "
              "learned while exploring, its most probable pair per seed: "
              + "; ".join(f"{t} " + ", ".join(f"({k}) {v:.2f}" for k, v in top[t]) for t in top) + "."]
    lines.append("")
    # 4. teachers
    if any("teacher_share" in r for r in runs[FOCUS]):
        asked = [r["demonstrations_requested"] / r["episodes"] for r in runs[FOCUS]]
        per = {s: [1 - r["teacher_share"].get(s, {}).get("none", 1.0) for r in runs[FOCUS]] for s in spaces}
        lines += ["### Done when: teachers asked sparingly (under 15 % of episodes), more for complex tasks", "",
                  f"Demonstrations requested: {np.mean(asked):.3f} +- {sem(asked):.3f} of all episodes "
                  f"({'holds' if np.mean(asked) < 0.15 else 'does NOT hold'}).", "",
                  "| task | share of the task's episodes asking a teacher | > simple task (one-sided MWU p) |", "|---|---|---|"]
        for s in spaces:
            p = mannwhitneyu(per[s], per[spec["simple"]], alternative="greater").pvalue if s != spec["simple"] else float("nan")
            lines.append(f"| {s} | {np.mean(per[s]):.3f} +- {sem(per[s]):.3f} | {p:.4f} |")
        lines.append("")
    # 5. cost
    lines += ["### Done when: cost per episode at most 2x the slowest partial algorithm", "",
              "| algorithm | training wall time per episode in the runs (ms, mean over seeds; shared machine) | "
              "training CPU time per episode in the runs (ms, mean over seeds) | "
              "CPU time per episode (ms, --cost-end, else --cost) |", "|---|---|---|---|"]
    run_cpu = {a: np.mean([r["train_cpu_s"] / r["episodes"] for r in runs[a]])
               for a in algos if runs.get(a) and all("train_cpu_s" in r for r in runs[a])}
    for a in algos:
        if runs.get(a):
            wall = np.mean([r["train_time_s"] / r["episodes"] * 1000 for r in runs[a]])
            cpu = f"{costs[a] * 1000:.2f}" if costs and a in costs else "-"
            lines.append(f"| {a} | {wall:.2f} | {f'{run_cpu[a] * 1000:.2f}' if a in run_cpu else '-'} | {cpu} |")
    wall = {a: np.mean([r["train_time_s"] / r["episodes"] for r in runs[a]]) for a in algos if runs.get(a)}
    slowest = max(partial, key=lambda a: wall[a])
    ratios = [f"Wall: sgim-saht / slowest partial ({slowest}) = {wall[FOCUS] / wall[slowest]:.2f}"]
    if FOCUS in run_cpu and any(a in run_cpu for a in partial):
        ratios.append(f"CPU in the runs: {run_cpu[FOCUS] / max(run_cpu[a] for a in partial if a in run_cpu):.2f}")
    if costs and FOCUS in costs:
        ratios.append(f"CPU: {costs[FOCUS] / max(costs[a] for a in partial if a in costs):.2f}")
    lines += ["", "; ".join(ratios) + ".", ""]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--setups", default="1,2,3")
    parser.add_argument("--episodes12", type=int, default=25000)
    parser.add_argument("--episodes3", type=int, default=3000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--long", type=int, default=10000, help="episodes of one sgim-saht run on Setup3 (0: none)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--cost", type=int, default=0, help="measure CPU time per episode over N episodes first")
    parser.add_argument("--cost-end", type=int, default=0,
                        help="after the runs, CPU time per episode over N more episodes from seed 0's final checkpoint")
    parser.add_argument("--report-only", action="store_true")
    a = parser.parse_args()
    root = HERE / "runs" / "sgim_saht"
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    costs_file = root / "costs.json"
    costs = json.loads(costs_file.read_text()) if costs_file.exists() else {}
    keys = a.setups.split(",")
    if a.cost and not a.report_only:
        root.mkdir(parents=True, exist_ok=True)
        for k in keys:
            costs[SETUPS[k]["env"]] = {"episodes": a.cost, **cost(SETUPS[k]["env"], algorithms_of(SETUPS[k]["env"]), a.cost)}
        costs_file.write_text(json.dumps(costs, indent=1))
    folders = {}
    for k in keys:
        env = SETUPS[k]["env"]
        episodes = a.episodes3 if k == "3" else a.episodes12
        folders[k] = sweep(root, f"setup{k}", env, algorithms_of(env), list(range(a.seeds)), episodes, a.jobs,
                           a.report_only)
    end_file = root / "costs_end.json"
    ends = json.loads(end_file.read_text()) if end_file.exists() else {}
    if a.cost_end:
        for k in keys:
            env = SETUPS[k]["env"]
            load = os.getloadavg()[0]
            c = cost_at_end(folders[k], algorithms_of(env), a.cost_end)
            ends[env] = {"episodes": a.cost_end, "from": folders[k].parent.name, "repeats": 3,
                         "load": [round(load, 2), round(os.getloadavg()[0], 2)], **c}
        end_file.write_text(json.dumps(ends, indent=1))
    if a.long and "3" in keys:
        long_root = sweep(root, "setup3_long", "mobile-push", [FOCUS], [0], a.long, a.jobs, a.report_only)
    command = "python benchmarks/sgim_saht.py " + " ".join(sys.argv[1:])
    lines = ["# sgim_saht", "", f"Command: `{command.strip()}`", "", f"Machine: {machine()}", "",
             "SGIM-SAHT (`--algo sgim-saht`) against the partial algorithms on each setup (issue 19).", ""]
    if costs:
        lines += ["CPU time per episode (`--cost`, seed 0, in one process, ms): " + "; ".join(
            f"{env} over {c['episodes']} episodes: " + ", ".join(f"{k} {v * 1000:.2f}" for k, v in c.items() if k != "episodes")
            for env, c in costs.items()) + ".", ""]
    if ends:
        lines += ["CPU time per episode at the end of the runs (`--cost-end`: more episodes from seed 0's final "
                  "checkpoint, in one process, ms): " + "; ".join(
                      f"{env} ({c['from']}, {c['episodes']} more episodes, least of {c.get('repeats', 1)}, load "
                      f"{'-'.join(str(x) for x in c.get('load', ['?']))}): "
                      + ", ".join(f"{k} {v * 1000:.2f}" for k, v in c.items() if k not in META)
                      for env, c in ends.items()) + ".", ""]
    for k in keys:
        env = SETUPS[k]["env"]
        c = ends.get(env) or costs.get(env)
        lines += report_setup(k, folders[k], algorithms_of(env),
                              {x: v for x, v in c.items() if x not in META} if c else None, results)
    if a.long and "3" in keys:
        runs = finished(long_root, [FOCUS])[FOCUS]
        lines += [f"## Setup3, one sgim-saht run of {a.long} episodes", ""]
        for r in runs:
            lines += ["| space | final error |", "|---|---|"] + [f"| {s} | {v:.4f} |" for s, v in r["final_error"].items()]
            lines += ["", "Emergence: " + ", ".join(f"{s} ({e})" for s, e in sorted(emergence(r).items(), key=lambda kv: kv[1])), ""]
        if not runs:
            lines += ["Not run (or not finished).", ""]
    write_results(results / "sgim_saht.md", "\n".join(lines) + "\n")
    print(results / "sgim_saht.md")


if __name__ == "__main__":
    main()
