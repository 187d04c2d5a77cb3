"""Learning in context (the task's S_T): context recorded per episode, the contextual inverse model in the
environment's relative frame, evaluation from each goal's start, and no change without context."""

import numpy as np
import pytest

from sgim import make_learner
from sgim.envs.arm_pen_joysticks import ArmPenJoysticks
from sgim.envs.simple_arm import SimpleArm
from sgim.evaluation import evaluate
from sgim.evaluation.test_goals import Goals, read, save
from sgim.memory import Memory
from sgim.spaces import OutcomeSpace
from sgim.store.tables import episodes_table, goal_distances_table, success_share
from toy_env import Slide


def constant_context(cls):
    """``cls`` with a context space that never changes: it carries no information."""

    class ConstantContext(cls):
        context_spaces = {"light": OutcomeSpace([0.0], [1.0], name="light")}

        def reset(self, seed=None):
            super().reset(seed)
            return {"light": np.array([0.3])}

    return ConstantContext


def _episodes(learner):
    m = learner.memory
    return m.actions[: m.n].copy(), {k: v[: m.n].copy() for k, v in m.outcomes.items()}


@pytest.mark.parametrize("cls, algo", [(SimpleArm, "sagg-riac"), (ArmPenJoysticks, "im-pb")])
def test_a_context_that_carries_nothing_changes_no_episode(cls, algo):
    """The contextual path (joint index, context recorded, attempt after the reset) reduces to the plain one
    (the forward check, which also refines actions in a constant context, is off: tests/test_forward.py); without
    context spaces the memory has no contextual path at all."""
    plain = make_learner(algo, cls(), seed=5).run(80)
    ctx = make_learner(algo, constant_context(cls)(), seed=5, overrides={"context.forward_points": 0}).run(80)
    a, o = _episodes(plain)
    b, p = _episodes(ctx)
    np.testing.assert_array_equal(a, b)
    for k in o:
        np.testing.assert_array_equal(o[k], p[k])
    assert np.all(ctx.memory.context["light"][: ctx.memory.n] == 0.3) and not plain.memory.contexts
    assert not plain.memory.forward_points and not plain.memory.forward_data


def test_memory_finds_the_displacement_in_the_context_at_hand():
    space = OutcomeSpace([0.0], [1.0], name="x")
    start = OutcomeSpace([0.0], [1.0], name="x_start")
    m = Memory({"x": space}, 1, 1, ["s"], contexts={"x_start": start}, frames={"x": "x_start"}, context_weight=1.0)
    for i, (s0, s1) in enumerate([(0.5, 0.7), (0.7, 0.75), (0.8, 0.5)]):      # displacements +0.2, +0.05, -0.3
        m.add(np.array([[float(i)]]), {"x": np.array([s1])}, {"x": True}, strategy=0, context={"x_start": np.array([s0])})
    ids, _, _ = m.best_means("x", np.array([0.75]), 1, 1.0, context={"x_start": np.array([0.55])})   # +0.2 from 0.55
    assert ids[0] == 0
    ids, _, _ = m.best_means("x", np.array([0.75]), 1, 1.0)                  # without context: the nearest outcome
    assert ids[0] == 1
    assert m.relative_goals("x", np.array([0.75]), {"x_start": np.array([0.55])}).tolist() == [[pytest.approx(0.2), 0.55]]


def _goals_from_their_starts(env, n=40):
    rng = np.random.default_rng(11)
    goals, seeds = [], []
    for i in range(n):
        s = 1000 + i
        env.reset(seed=s)
        goals.append(env.execute(rng.uniform(-1, 1, (1, 2))).outcomes["a"])
        seeds.append(s)
    return Goals({"a": np.array(goals)}, {"a": np.array(seeds)})


def test_the_relative_frame_reaches_goals_from_wherever_the_world_starts():
    goals = _goals_from_their_starts(Slide())
    lookup = {"context.forward_points": 0}       # the recorded outcomes alone (the forward check generalises too)
    relative = make_learner("sagg-riac", Slide(frame=True), seed=2, overrides=lookup).run(300)
    absolute = make_learner("sagg-riac", Slide(frame=False), seed=2, overrides=lookup).run(300)
    rel = evaluate(relative, goals, Slide(frame=True), success={"a": 0.02})["a"]
    ab = evaluate(absolute, goals, Slide(frame=False), success={"a": 0.02})["a"]
    assert rel.error < 0.5 * ab.error
    assert rel.success > ab.success
    assert rel.seeds.tolist() == goals.seeds["a"].tolist() and rel.raw.shape == (40,)
    table = goal_distances_table([[300, "a", rel.seeds.tolist(), rel.distances.tolist(), rel.raw.tolist()]])
    assert success_share(table, {"a": 0.02}) == {"a": pytest.approx(rel.success)}


def test_batches_and_the_episode_log_keep_each_episode_context():
    learner = make_learner("im-pb", Slide(), seed=1, overrides={"learner.batch": 8}).run(40)
    m = learner.memory
    starts = m.context["a_start"][: m.n]
    assert np.isfinite(starts).all() and len(np.unique(starts[:, 0])) > 30     # a new start per episode
    table = episodes_table(learner)
    assert np.allclose(np.array(table.column("context.a_start").to_pylist()), starts)


def test_goal_files_keep_their_start_seeds(tmp_path):
    env = Slide()
    goals = Goals({"a": np.full((3, 2), 0.5)}, {"a": np.array([7, 8, 9])})
    path = save(tmp_path / "g.npz", goals)
    back = read(path, env)
    assert back.seeds["a"].tolist() == [7, 8, 9]
    with np.load(path) as data:
        bad = {k: data[k] for k in data.files}
    bad["a:seed"] = np.array([1, 2])
    np.savez(tmp_path / "bad.npz", **bad)
    from sgim.config import ConfigError
    with pytest.raises(ConfigError, match="a:seed"):
        read(tmp_path / "bad.npz", env)


def test_a_run_folder_keeps_each_goal_distance_and_the_cli_reports_the_success_share(tmp_path):
    from typer.testing import CliRunner

    from sgim.cli import app
    from sgim.experiments.run import run_experiment
    from sgim.store.results import read_parquet

    goals = _goals_from_their_starts(Slide(), n=10)
    out = tmp_path / "runs" / "slide"
    result = run_experiment(Slide(), "sagg-riac", 30, out, seed=0, eval_every=15, test_goals=goals)
    table = read_parquet(out / "goal_distances.parquet")
    assert table.num_rows == 3 * 10 and set(table.column("seed").to_pylist()) == set(goals.seeds["a"].tolist())
    assert result.summary["test_goals"]["start_seeds"] == ["a"]
    share = success_share(table, {"a": 0.05})["a"]
    shown = CliRunner().invoke(app, ["results", str(tmp_path / "runs"), "--success", "a=0.05"])
    assert shown.exit_code == 0 and f"{share:.2f}" in shown.stdout.splitlines()[-1]
    bad = CliRunner().invoke(app, ["results", str(tmp_path / "runs"), "--success", "a=far"])
    assert bad.exit_code == 2 and "--success must be SPACE=THRESHOLD" in bad.stderr
