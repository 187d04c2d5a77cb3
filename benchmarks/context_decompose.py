"""Where the contextual inverse model's test error comes from (issue 18; the Findings of benchmarks/results/context.md).

    python benchmarks/context_decompose.py mobile sagg-riac 10 1.0     # algorithm, env.reset_every, context.weight
    python benchmarks/context_decompose.py pusher                      # IM-PB, gym-pusher with a randomised start
    python benchmarks/context_decompose.py forward                     # the forward model's own error (below)

Seed 0, 3,000 episodes (mobile-push) or 5,000 (gym-pusher). For each test goal of the space: the episode whose
compound action the learner replays, and in the space's relative frame (displacements from the start):
the test error, how far that episode's recorded displacement is from the goal's (what the memory knows), how far
replaying it from the test's start lands from what it recorded (whether it transfers), and how far that
episode's start was from the test's.  ``forward``: how well the contextual forward model predicts, per space
and number of primitives, each of 300 episodes that moved the space from its r (d + 1) nearest others in
(S_T, action) (leave-one-out, r = context.forward_points), against the nearest other's displacement and
against predicting no displacement (IM-PB, seed 0: gym-pusher's object and fingertip, randomised start, 5,000
episodes; mobile-push's robot, 3,000).  Printed, not written: the numbers are quoted in the results file.
"""

from __future__ import annotations

import sys

import numpy as np


def chosen(learner, env, goals, space, seeds, start_key):
    m, rows = learner.memory, []
    for i, s in enumerate(seeds):
        ctx = env.reset(seed=int(s))
        means = learner.exploit_means(space, goals[i:i + 1], context=ctx)[0]
        e = means.source if isinstance(means.source, (int, np.integer)) else -1
        obs = env.execute(means.actions)
        if e < 0:
            continue
        st = ctx[f"{space}_start"]
        rec = m.outcomes[space][e] - m.context[f"{space}_start"][e]
        want, got = goals[i] - st, obs.outcomes[space] - st
        rows.append([np.linalg.norm(want - got), np.linalg.norm(rec - want), np.linalg.norm(got - rec),
                     np.linalg.norm(m.context[start_key][e] - ctx[start_key]), len(means.actions)])
    return np.array(rows)


def mobile(algo: str, reset_every: int, weight: float) -> None:
    from sgim import load_test_goals, make_env, make_learner

    learner = make_learner(algo, "mobile-push", seed=0,
                           overrides={"env.reset_every": reset_every, "context.weight": weight}).run(3000)
    g = load_test_goals("mobile-push")["robot"]
    env = make_env("mobile-push")
    scale = env.outcome_spaces["robot"].range
    r = chosen(learner, env, g, "robot", range(len(g)), "robot_start")
    r[:, :4] /= scale[0]                     # normalised units (a square box)
    far = (np.abs(g - 200).max(axis=1) > 120)[: len(r)]
    print(f"{algo} reset_every={reset_every} weight={weight}: test error {r[:, 0].mean():.4f} (near goals {r[~far, 0].mean():.4f}); "
          f"best known displacement off the goal's {r[:, 1].mean():.4f} (near {r[~far, 1].mean():.4f}); replay vs record "
          f"{r[:, 2].mean():.4f} (near {r[~far, 2].mean():.4f}); chosen start from the test's {r[:, 3].mean():.3f}; "
          f"primitives {r[:, 4].mean():.2f}")
    m, n = learner.memory, learner.memory.n
    disp = np.linalg.norm(m.outcomes["robot"][:n] - m.context["robot_start"][:n], axis=1)
    one = np.flatnonzero(m.n_primitives[:n] == 1)
    command = np.linalg.norm(m.actions[one, 0], axis=1) * 120.0
    near_wall = np.minimum(m.context["robot_start"][:n], 400 - m.context["robot_start"][:n]).min(axis=1) < 120
    print(f"  one-primitive episodes {one.size}: moved less than 80 % of their command {(disp[one] < 0.8 * command).mean():.3f}; "
          f"episodes starting within 120 u of a wall {near_wall.mean():.3f}")


def pusher() -> None:
    from sgim.algorithms import build_learner, make_env_from, resolve_config
    from sgim.evaluation import goals_for
    from sgim.evaluation.test_goals import start_seeds

    config = resolve_config("gym-pusher", "im-pb", {"env.world_seed": None, "env.bounds": "auto"})
    env = make_env_from("gym-pusher", config)
    goals = goals_for(env)
    learner = build_learner("im-pb", make_env_from("gym-pusher", config), config, 0).run(5000)
    for k in ("object", "fingertip"):
        r = chosen(learner, env, goals[k], k, start_seeds(goals, k), "object_start")
        print(f"{k} (m): test error {r[:, 0].mean():.4f}; best known displacement off the goal's {r[:, 1].mean():.4f}; "
              f"replay vs record {r[:, 2].mean():.4f}; chosen episode's object start from the test's {r[:, 3].mean():.4f}")
    m, n = learner.memory, learner.memory.n
    print(f"episodes that moved the object {m.changed['object'][:n].mean():.3f} of {n}; object start std (m) "
          f"{m.context['object_start'][:n].std(axis=0).round(3)}")


def leave_one_out(memory, space: str, r: int, rng) -> None:
    """The forward model's leave-one-out error on episodes that moved ``space`` (normalised units)."""
    from sgim.memory.regression import local_linear

    memory._forward_catch_up(space)
    for n in range(1, memory.max_primitives + 1):
        data = memory.forward_data.get((space, n))
        if data is None or len(data.index) < 50:
            continue
        X, Y = data.index.points[: len(data.index)], data.y[: len(data.index)]
        moved = np.flatnonzero(np.linalg.norm(Y, axis=1) > 0.01)
        test = rng.choice(moved, min(300, moved.size), replace=False)
        k = r * (X.shape[1] + 1)
        d = np.linalg.norm(X[test][:, None] - X[None], axis=2)
        d[np.arange(test.size), test] = np.inf                     # each without itself
        nn = np.argsort(d, axis=1)[:, :k]
        b = local_linear(X, Y, X[test], nn, memory.forward_ridge)[0]
        err = lambda pred: np.linalg.norm(pred - Y[test], axis=1).mean()   # noqa: E731
        print(f"  {space}, {n} primitive(s): {len(X)} episodes, d = {X.shape[1]}, K = {k}: local linear "
              f"{err(b):.4f}, nearest other {err(Y[nn[:, 0]]):.4f}, no displacement {err(0.0):.4f}")


def forward() -> None:
    from sgim import make_learner
    from sgim.algorithms import build_learner, make_env_from, resolve_config

    rng = np.random.default_rng(0)
    config = resolve_config("gym-pusher", "im-pb", {"env.world_seed": None, "env.bounds": "auto"})
    learner = build_learner("im-pb", make_env_from("gym-pusher", config), config, 0).run(5000)
    print("gym-pusher, randomised start, IM-PB seed 0, 5,000 episodes:")
    for k in ("object", "fingertip"):
        leave_one_out(learner.memory, k, learner.memory.forward_points, rng)
    learner = make_learner("im-pb", "mobile-push", seed=0).run(3000)
    print("mobile-push, IM-PB seed 0, 3,000 episodes:")
    leave_one_out(learner.memory, "robot", learner.memory.forward_points, rng)


if __name__ == "__main__":
    if sys.argv[1] == "mobile":
        mobile(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]))
    elif sys.argv[1] == "forward":
        forward()
    else:
        pusher()
