"""CHIME on Setup1 (arm-pen-joysticks) and Setup2 (arm-sounds): which models it discovers among all observables.

    python benchmarks/chime_setups12.py --episodes 5000 --seeds 3 --jobs 1

CHIME starts with no task and no model on each environment and discovers its
models among all its outcome spaces (the learner is never told the
hierarchy).  Every (environment, seed) runs in its own process and leaves
benchmarks/runs/chime_setups12/<env>/seed-<s>/result.json (reused when
present: delete the folder to start over).  The report
benchmarks/results/chime_setups12.md gives, per environment, the known
hierarchy edges and the episode at which each was first modelled in each
seed, every model event per seed, the final active models, and the data:
how many primitives changed each space and each (input, output) pair, which
is what a candidate model needs (``chime.min_data`` points where its output
and its input changed).  A hand-written section starting ``## Findings`` at
its end is kept when the report is written again.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
# the environments' documented hierarchies, as (output, input) edges; "actions" are the primitives
KNOWN = {
    "arm-pen-joysticks": [("hand", "actions"), ("pen", "hand"), ("drawing", "pen"), ("joystick1", "hand"),
                          ("joystick2", "hand"), ("character", "joystick1"), ("character", "joystick2")],
    "arm-sounds": [("hand", "actions"), ("blue", "hand"), ("green", "hand"), ("blue_sound", "blue"),
                   ("green_sound", "green"), ("tune", "blue_sound"), ("tune", "green_sound")],
}


def one_run(args: tuple) -> str:
    env_name, seed, episodes, root = args
    from sgim import make_learner

    from report import run_folder

    out = run_folder(Path(root), env_name, seed, "result.json")
    if out is None:
        return str(Path(root) / env_name / f"seed-{seed}")
    out.mkdir(parents=True)
    learner = make_learner("chime", env_name, seed=seed)
    t0 = time.perf_counter()
    learner.run(episodes)
    train = time.perf_counter() - t0
    store = learner.models.store
    n = store.n
    names = list(store.spaces)
    changed = {k: store.changed[k][:n] for k in names}
    result = {"env": env_name, "seed": seed, "episodes": episodes, "train_s": round(train, 1), "transitions": n,
              "changed": {k: int(v.sum()) for k, v in changed.items()},
              "pairs": {f"{j} <- {i}": int((changed[i] & changed[j]).sum()) for j in names for i in names if i != j},
              "events": learner.models.summary(), "active": learner.models.active_models(),
              "min_data": learner.models.params.min_data}
    from sgim.report.chime import hierarchy_figure, timeline_figure

    title = f"chime on {env_name}, seed {seed}, {episodes} episodes"
    hierarchy_figure(learner.models, list(learner.env.outcome_spaces), out / "chime_hierarchy.png", title)
    timeline_figure(learner.models, episodes, out / "chime_timeline.png", title)
    (out / "result.json").write_text(json.dumps(result))
    return str(out)


def model_label(e: dict) -> str:
    ctx = f" \\| {', '.join(e['context'])}" if e["context"] else ""
    return f"{e['output']} <- {', '.join(e['inputs'])}{ctx} ({e['form']})"


def train_total(root: Path, envs: list[str], seeds: int) -> float:
    return sum(json.loads((root / e / f"seed-{s}" / "result.json").read_text())["train_s"]
               for e in envs for s in range(seeds))


def report(root: Path, envs: list[str], seeds: int, episodes: int, command: str, wall: float) -> str:
    from report import machine

    lines = [f"# CHIME on Setup1 (arm-pen-joysticks) and Setup2 (arm-sounds), {episodes} episodes, {seeds} seeds", "",
             f"Command: `{command}`  ", f"Machine: {machine()} (shared with other jobs)  ",
             f"Wall time of this invocation: {wall / 60:.1f} min (finished runs reused: see the script); training "
             f"time summed over the runs: {train_total(root, envs, seeds) / 60:.1f} min.", "",
             "CHIME starts with no task and no model and discovers its models among all the outcome spaces of the",
             "environment (default `chime.*` parameters, the same as on Setup3).  An edge `output <- input` is",
             "*modelled* when a model of that output with that input, or with that input's value at the start of the",
             "primitive as a context (`pen@start`), was discovered or refined; `(c)`: only as a context (e.g.",
             "drawing <- hand \\| pen@start models drawing <- pen only through the pen's start).", ""]
    for env in envs:
        runs = [json.loads((root / env / f"seed-{s}" / "result.json").read_text()) for s in range(seeds)]
        lines += [f"## {env}", "", "### Known hierarchy edges: episode first modelled, per seed", "",
                  "| edge | " + " | ".join(f"seed {r['seed']}" for r in runs) + " |",
                  "|---|" + "---:|" * len(runs)]
        found_edges: dict[tuple[str, str], list] = {}
        for r in runs:
            for e in r["events"]:
                if e["event"] not in ("discovered", "refined"):
                    continue
                uses = {u: "" for u in e["inputs"]}
                for c in e["context"]:
                    if c.endswith("@start"):
                        uses.setdefault(c[: -len("@start")], " (c)")
                for u, how in uses.items():
                    if u != e["output"]:
                        cells = found_edges.setdefault((e["output"], u), [None] * len(runs))
                        i = runs.index(r)
                        if cells[i] is None or (cells[i].endswith("(c)") and not how):
                            cells[i] = f"{e['episode']}{how}"
        for edge in KNOWN[env]:
            cells = found_edges.get(edge, [None] * len(runs))
            lines.append(f"| {edge[0]} <- {edge[1]} | " + " | ".join("-" if c is None else str(c) for c in cells) + " |")
        other = [k for k in found_edges if k not in KNOWN[env]]
        if other:
            lines += ["", "Other edges modelled (not in the documented hierarchy):", "",
                      "| edge | " + " | ".join(f"seed {r['seed']}" for r in runs) + " |",
                      "|---|" + "---:|" * len(runs)]
            for edge in sorted(other):
                lines.append(f"| {edge[0]} <- {edge[1]} | " + " | ".join(
                    "-" if c is None else str(c) for c in found_edges[edge]) + " |")
        names = list(runs[0]["changed"])
        lines += ["", f"### Data: primitives that changed each space (mean over seeds, of "
                  f"{np.mean([r['transitions'] for r in runs]):.0f} primitives)", "",
                  "| space | changed | and the input of its known edge changed too |", "|---|---:|---:|"]
        for k in names:
            ins = [i for o, i in KNOWN[env] if o == k and i != "actions"]
            cell = ", ".join(f"{np.mean([r['pairs'][f'{k} <- {i}'] for r in runs]):.0f} ({i})" for i in ins) or "-"
            lines.append(f"| {k} | {np.mean([r['changed'][k] for r in runs]):.0f} | {cell} |")
        lines += ["", f"A candidate model needs `chime.min_data` = {runs[0]['min_data']} points where both its input "
                  "and its output changed (once the store holds more than `chime.max_data` transitions, "
                  "min(`chime.min_data`, max(`chime.min_rare`, half its output's changes))).", ""]
        for r in runs:
            lines += [f"### {env}, seed {r['seed']} (training {r['train_s']:.0f} s)", "",
                      "| episode | event | model | competence |", "|---:|---|---|---:|"]
            for e in r["events"]:
                extra = f" ({e['reason']})" if e.get("reason") else ""
                lines.append(f"| {e['episode']} | {e['event']}{extra} | {model_label(e)} | {e['competence']:.2f} |")
            active = "; ".join(f"{model_label(m)} {m['competence']:.2f}" + (" (controllable)" if m["controllable"] else "")
                               for m in r["active"])
            lines += ["", f"Final: {active or 'none'}", ""]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5000)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--envs", default="arm-pen-joysticks,arm-sounds")
    parser.add_argument("--name", default="chime_setups12")
    a = parser.parse_args()
    envs = a.envs.split(",")
    root = HERE / "runs" / a.name
    t0 = time.perf_counter()
    jobs = [(env, s, a.episodes, str(root)) for env in envs for s in range(a.seeds)]
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for out in pool.map(one_run, jobs):
            print("done", out, flush=True)
    command = "python benchmarks/chime_setups12.py " + " ".join(sys.argv[1:])
    text = report(root, envs, a.seeds, a.episodes, command.strip(), time.perf_counter() - t0)
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    target = results / f"{a.name}.md"
    from report import write_results

    write_results(target, text)                 # keeps the hand-written Findings
    print(text)


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    main()
