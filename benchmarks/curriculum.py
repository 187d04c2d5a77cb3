"""The curriculum's root-cause numbers (issue 15): IM-PB on Setup1, the interest map, the shares, the test phase.

    python benchmarks/curriculum.py [--episodes 12000 --seeds 3] [--label after]

Runs IM-PB on arm-pen-joysticks for each seed and measures what drives the curriculum:

* the interest map: leaves (per task, and per strategy where a strategy has its own tree), the mean
  interest of the (leaf, strategy) windows holding at least ``interest.window`` points, and the noise
  floor of the progress measure (below);
* raw goal competences: per task, the windowed progress |mean of the newer half - mean of the older
  half| of 20 consecutive goal competences against the same windows shuffled (no trend): equal means
  no trend is visible in them;
* the episodes: share per task, share of procedure babbling per task, mean goal competence per task,
  (pen, pen) procedures tried for drawing goals;
* the test phase: pen test goals whose k nearest pen outcomes are all multi-primitive, test sequence
  lengths, drawing test goals credited to (pen, pen).

It reads the interest map of either layout (one tree per (task, strategy) before issue 15, one
partition per task after), so the same script measures the code before and after
(``PYTHONPATH=<old checkout>/src python benchmarks/curriculum.py --label before``).  It prints one
JSON line per seed and writes benchmarks/results/curriculum_<label>.json (the results file
benchmarks/results/curriculum.md is written by hand from them).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WINDOW = 20


def halves(c: np.ndarray) -> tuple[float, float]:
    """(|mean newer half - mean older half|, its standard error)."""
    h = len(c) // 2
    a, b = c[:h], c[h:]
    return abs(b.mean() - a.mean()), float(np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b)))


def interest_windows(imap, rng) -> dict:
    """Leaves and interest of the map, in either layout."""
    out: dict = {}
    if hasattr(imap, "trees"):                                   # before: one tree per (task, strategy)
        out["leaves"] = {f"{t}/{s}": len(ls) for (t, s), ls in imap.leaves.items()}
        values, within, floor = [], [], []
        for ls in imap.leaves.values():
            for leaf in ls:
                c = np.asarray(leaf.competences[-WINDOW:])
                if len(c) < WINDOW:
                    continue
                d, se = halves(c)
                values.append(leaf.interest)
                within.append(d <= 2 * se)
                floor.append(np.mean([halves(rng.permutation(c))[0] for _ in range(200)]))
        out.update(windows=len(values), mean_interest=float(np.mean(values)), within_2se=float(np.mean(within)),
                   noise_floor_shuffled=float(np.mean(floor)))
        return out
    out["leaves"] = {t: len(p.leaves) for t, p in imap.tasks.items()}   # after: one partition per task
    values = []
    for part in imap.tasks.values():
        for leaf in part.leaves:
            for k in range(len(part.strategies)):
                if leaf.counts[k] >= WINDOW:
                    values.append(leaf.interest[k])
    out.update(windows=len(values), mean_interest=float(np.mean(values)) if values else 0.0,
               positive=float(np.mean(np.asarray(values) > 0)) if values else 0.0)
    return out


def goal_competence_trend(memory, rng) -> dict:
    """Per task: mean windowed progress of 20 consecutive goal competences, real and shuffled."""
    n = memory.n
    out = {}
    for t, name in enumerate(memory.names):
        c = memory.competence[:n][memory.task[:n] == t]
        real, shuffled = [], []
        for s in range(0, len(c) - WINDOW, WINDOW // 2):
            w = c[s: s + WINDOW]
            real.append(halves(w)[0])
            shuffled.append(halves(rng.permutation(w))[0])
        out[name] = [round(float(np.mean(real)), 4), round(float(np.mean(shuffled)), 4)]
    return out


def one(seed: int, episodes: int) -> dict:
    from sgim import evaluate, load_test_goals, make_learner
    from sgim.statistics import strategy_share

    t = time.process_time()
    learner = make_learner("im-pb", "arm-pen-joysticks", seed=seed).run(episodes)
    cpu = time.process_time() - t
    m, rng = learner.memory, np.random.default_rng(0)
    n = m.n
    task = m.task[:n]
    names = m.names
    d, p = names.index("drawing"), names.index("pen")
    pen_pen = int(((task == d) & (m.procedure_spaces[:n, 0] == p) & (m.procedure_spaces[:n, 1] == p)).sum())
    goals = load_test_goals("arm-pen-joysticks")
    u = learner.env.outcome_spaces["pen"].normalise(goals["pen"])
    _, nn = m.index["pen"].query(u, learner.k)
    scores = evaluate(learner, goals)
    return {
        "seed": seed, "episodes": episodes, "cpu_episodes_per_s": round(episodes / cpu),
        "interest": interest_windows(learner.interest, rng),
        "goal_competence_window_progress_real_vs_shuffled": goal_competence_trend(m, rng),
        "episode_share": {k: round(float((task == i).mean()), 3) for i, k in enumerate(names)},
        "procedure_babbling_share": {k: round(v.get("procedure_babbling", 0.0), 3)
                                     for k, v in strategy_share(m).items()},
        "mean_goal_competence": {k: round(float(np.nanmean(m.competence[:n][task == i])), 4)
                                 for i, k in enumerate(names)},
        "pen_pen_procedures_for_drawing_goals": pen_pen,
        "pen_test_goals_all_k_nearest_multi_primitive": round(float((m.n_primitives[nn] > 1).all(axis=1).mean()), 3),
        "test_error": {k: round(s.error, 4) for k, s in scores.items()},
        "test_sequence_length": {k: round(s.n_primitives, 2) for k, s in scores.items()},
        "test_hierarchy_drawing": {k: round(v, 2) for k, v in list(scores["drawing"].procedure_pairs.items())[:3]},
        "test_hierarchy_character": {k: round(v, 2) for k, v in list(scores["character"].procedure_pairs.items())[:3]},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=12000)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--label", default="after")
    a = parser.parse_args()
    import sgim

    rows = []
    for seed in range(a.seeds):
        rows.append(one(seed, a.episodes))
        print(json.dumps(rows[-1]), flush=True)
    commit = subprocess.run(["git", "-C", str(Path(sgim.__file__).parent), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    record = {"command": "python benchmarks/curriculum.py " + " ".join(sys.argv[1:]), "sgim": sgim.__file__,
              "commit": commit, "machine": f"{os.cpu_count()} cores, Python {platform.python_version()}, "
              f"numpy {np.__version__}, load {os.getloadavg()[0]:.2f}", "runs": rows}
    out = HERE / "results" / f"curriculum_{a.label}.json"
    out.write_text(json.dumps(record, indent=1) + "\n")
    print(out)


if __name__ == "__main__":
    main()
