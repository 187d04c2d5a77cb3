"""Batched episodes (learner.batch > 1): the same learner, its lines 1 to 3 run B episodes at a time."""

import shutil

import numpy as np
import pytest

from sgim import batch, evaluate, load_test_goals, make_learner
from sgim.config import ConfigError
from sgim.envs import make_env
from sgim.store import checkpoint as ck
from sgim.experiments.run import run_experiment
from sgim.interest import InterestMap
from sgim.memory import Memory
from sgim.memory.index import NNIndex
from sgim.spaces import Procedure

from test_checkpoint import assert_same_learner, assert_same_run

TREE = {"explore.noise": 0.1, "explore.random_rate": 0.0, "explore.neighbours": 1}
FEW = {f"teacher.{n}.demos": 20 for n in ("hand_teacher", "pen_teacher", "joystick_teacher", "drawing_teacher",
                                          "character_teacher")}


def test_chunks_do_not_change_a_batched_run():
    """Batches are aligned on the episode count: run(100) == run(37) + run(63) == 100 steps."""
    ov = {"learner.batch": 16}
    whole = make_learner("sagg-riac", "arm-pen-joysticks", seed=3, overrides=ov).run(100)
    cut = make_learner("sagg-riac", "arm-pen-joysticks", seed=3, overrides=ov).run(37).run(63)
    stepped = make_learner("sagg-riac", "arm-pen-joysticks", seed=3, overrides=ov)
    for _ in range(100):
        stepped.step()
    assert_same_learner(whole, cut)
    assert_same_learner(whole, stepped)
    other = make_learner("sagg-riac", "arm-pen-joysticks", seed=4, overrides=ov).run(100)
    assert not np.array_equal(whole.memory.actions[:100], other.memory.actions[:100])


def test_plan_and_learn_of_one_episode_are_step():
    """batch.plan / batch.learn at B = 1 give the bits of Learner.step, episode after episode (the default
    learner.batch is 1, so step is the sequential loop)."""
    stepped = make_learner("sgim-pb", "arm-pen-joysticks", seed=1, overrides=FEW)
    planned = make_learner("sgim-pb", "arm-pen-joysticks", seed=1, overrides=FEW)
    for _ in range(120):
        stepped.step()
        batch.learn(planned, batch.plan(planned, 1), 1)
    assert_same_learner(stepped, planned)
    assert (stepped.memory.procedure_spaces[:120, 0] >= 0).any() and (stepped.memory.teacher[:120] >= 0).any()


def test_within_a_batch_the_map_and_memory_stand_still():
    """The B goals of a batch come from the map as it stood and their means from the memory as it stood:
    every perturbed means of the second batch is an episode of the first."""
    learner = make_learner("sagg-riac", "simple-arm", seed=0, overrides={**TREE, "learner.batch": 32}).run(64)
    sources = [a.info.get("from_episode") for a in learner._planned.attempts]
    assert learner._planned.left == 0 and all(s is not None and s < 32 for s in sources)
    assert learner.memory.n == 64 and (learner.memory.task[:64] == 0).all()


def test_chunks_past_the_first_tree_rebuild():
    """Memory.add_many feeds the NN index as one add per episode would: the same tree over the same points
    (n_tree compared) however the run is cut, past min_buffer = 256 points."""
    ov = {"learner.batch": 16}
    whole = make_learner("sagg-riac", "mobile-push", seed=3, overrides=ov).run(700)
    cut = make_learner("sagg-riac", "mobile-push", seed=3, overrides=ov)
    for n in [7] * 100:
        cut.run(n)
    assert whole.memory.index["robot"].n_tree > 256
    assert_same_learner(whole, cut)


@pytest.mark.parametrize("algo, env", [("sgim-pb", "arm-pen-joysticks"), ("random", "arm-sounds"),
                                       ("im-pb", "mobile-push")])
def test_a_checkpoint_in_the_middle_of_a_batch_continues_exactly(algo, env):
    ov = {"learner.batch": 8}
    straight = make_learner(algo, env, seed=2, overrides=ov).run(44)
    half = make_learner(algo, env, seed=2, overrides=ov).run(21)
    assert half._planned.left == 3
    restored = ck.decode(*ck.encode(half))
    restored.run(23)
    assert_same_learner(straight, restored)


def test_batched_run_with_evaluations_and_a_resume(tmp_path):
    """run_experiment cuts the batches at evaluation points and checkpoints without changing the run, and a
    run resumed from a checkpoint in the middle of a batch (episode 105 = 6 x 16 + 9) ends as the run left
    alone."""
    run = dict(episodes=120, seed=1, eval_every=50, checkpoint_every=35, overrides={"learner.batch": 16})
    run_experiment("arm-pen-joysticks", "sagg-riac", out=tmp_path / "a", **run)
    other = dict(run, checkpoint_every=1000)
    run_experiment("arm-pen-joysticks", "sagg-riac", out=tmp_path / "b", **other)
    assert_same_run(tmp_path / "a", tmp_path / "b")
    shutil.copytree(tmp_path / "a", tmp_path / "c")
    for name in ("summary.json", "episodes.parquet", "metrics.parquet", "checkpoints/ckpt-000000120.npz"):
        (tmp_path / "c" / name).unlink()
    result = run_experiment("arm-pen-joysticks", "sagg-riac", out=tmp_path / "c", resume=True, **run)
    assert result.resumed_from == 105
    assert_same_run(tmp_path / "a", tmp_path / "c")


def test_chime_refuses_batches():
    with pytest.raises(ConfigError, match="learner.batch must be 1 for a dynamic task set"):
        make_learner("chime", "mobile-push", seed=0, overrides={"learner.batch": 8})


def test_batched_goal_babbling_learns_as_well():
    """sagg-riac on simple-arm, 2,000 episodes, 3 seeds: batches of 32 reach the test goals as well as
    the sequential loop (within 10 %)."""
    goals = load_test_goals("simple-arm")

    def error(batch):
        runs = [make_learner("sagg-riac", "simple-arm", seed=s, overrides={**TREE, "learner.batch": batch}).run(2000)
                for s in range(3)]
        return np.mean([evaluate(r, goals, make_env("simple-arm"))["hand"].error_raw for r in runs])

    sequential, batched = error(1), error(32)
    assert batched < 0.045 and batched < 1.1 * sequential


def test_bad_batch_size():
    for bad, rule in ((0, r"must be in \[1, 4096\], got 0"), (10**7, "must be in"), (2.5, "expected an int")):
        with pytest.raises(ConfigError, match=rule):
            make_learner("sagg-riac", "simple-arm", seed=0, overrides={"learner.batch": bad})


# ------------------------------------------------------------------ the pieces
@pytest.mark.parametrize("name", ["arm-pen-joysticks", "arm-sounds", "mobile-push", "simple-arm"])
def test_execute_many_is_reset_then_execute_in_turn(name):
    a, b = make_env(name), make_env(name)
    a.reset(seed=5)
    b.reset(seed=5)
    rng = np.random.default_rng(0)
    actions = [a.action_space.sample(rng, int(n)) for n in rng.integers(1, 4, 12)]
    outcomes, changed = a.execute_many(actions)
    for i, act in enumerate(actions):
        b.reset()
        obs = b.execute(act)
        for k in a.outcome_spaces:
            assert np.allclose(outcomes[k][i], obs.outcomes[k], atol=1e-12, equal_nan=True), (k, i)
            assert changed[k][i] == obs.changed[k]
    assert a.np_random.bit_generator.state == b.np_random.bit_generator.state


def test_execute_many_names_a_bad_action():
    env = make_env("simple-arm")
    good = env.action_space.sample(np.random.default_rng(0), 1)
    with pytest.raises(ValueError, match="outside the action bounds"):
        env.execute_many([good, good + 10.0])
    with pytest.raises(ValueError, match=r"must have shape \(n, 3\) with n >= 1, got \(1, 2\)"):
        env.execute_many([good, np.zeros((1, 2))])
    with pytest.raises(ValueError, match=r"got \(0, 3\)"):
        env.execute_many([np.zeros((0, 3)), good])


@pytest.mark.parametrize("every_goal", [False, True])
def test_memory_add_many_is_m_adds(every_goal):
    spaces = make_env("arm-pen-joysticks").outcome_spaces
    names = list(spaces)
    rng = np.random.default_rng(1)
    one, many = (Memory(spaces, 3, 3, ["s0", "s1"], capacity=4, procedure_length=2) for _ in range(2))
    m = 40
    actions = [rng.random((int(n), 3)) for n in rng.integers(1, 4, m)]
    outcomes = {k: rng.random((m, s.dim)) for k, s in spaces.items()}
    changed = {k: rng.random(m) < 0.6 for k in spaces}
    goals = [rng.random(2) if i % 3 or every_goal else None for i in range(m)]
    procs = [Procedure((names[0], names[1]), (rng.random(2), rng.random(2))) if i % 5 == 0 else None for i in range(m)]
    strategy, task, teacher = rng.integers(0, 2, m), rng.integers(-1, 3, m), rng.integers(-1, 1, m)
    comp = rng.random(m)
    for i in range(m):
        one.add(actions[i], {k: v[i] for k, v in outcomes.items()}, {k: bool(v[i]) for k, v in changed.items()},
                strategy=int(strategy[i]), task=int(task[i]), goal=goals[i], competence=float(comp[i]),
                teacher=int(teacher[i]), procedure=procs[i])
    ids = many.add_many(actions, outcomes, changed, strategy=strategy, task=task, goal=goals, competence=comp,
                        teacher=teacher, procedure=procs)
    assert list(ids) == list(range(m)) and many.n == one.n == m
    for col in ("actions", "n_primitives", "strategy", "teacher", "task", "goal", "competence",
                "procedure_spaces", "procedure_goals", "subgoal_means"):
        assert np.array_equal(getattr(one, col)[:m], getattr(many, col)[:m], equal_nan=True), col
    for k in names:
        assert np.array_equal(one.outcomes[k][:m], many.outcomes[k][:m])
        assert np.array_equal(one.changed[k][:m], many.changed[k][:m])
        for index in ("index", "procedure_index"):
            a, b = getattr(one, index)[k], getattr(many, index)[k]
            assert np.array_equal(a.points[: a.n], b.points[: b.n]) and np.array_equal(a.ids[: a.n], b.ids[: b.n])
    with pytest.raises(ValueError, match="exceeds max_primitives = 3"):
        many.add_many([rng.random((4, 3))], {k: v[:1] for k, v in outcomes.items()},
                      {k: v[:1] for k, v in changed.items()}, strategy=[0], task=[0], goal=[None],
                      competence=[0.5], teacher=[-1], procedure=[None])
    assert many.n == m


def test_nearest_of_many_rows_is_the_stable_merge():
    """query(x, 1) of many rows (argmin over the buffer) == the merge and stable sort of the tree's and the
    buffer's answers, ties (coarse grids of points) included."""
    rng = np.random.default_rng(1)
    for trial in range(60):
        idx = NNIndex(2, min_buffer=int(rng.integers(1, 50)))
        pts = rng.random((int(rng.integers(1, 300)), 2))
        if trial % 2:
            pts = np.round(pts, 1)
        for i, p in enumerate(pts):
            idx.add(p, 3 * i)
        q = np.round(rng.random((25, 2)), 1)
        d, ids = idx.query(q, 1)
        parts_d, parts_i = [], []
        if idx.tree is not None:
            dt, it = idx.tree.query(q, k=1)
            parts_d.append(dt[:, None])
            parts_i.append(it[:, None])
        buf = idx.points[idx.n_tree: idx.n]
        if len(buf):
            parts_d.append(np.linalg.norm(q[:, None, :] - buf[None], axis=2))
            parts_i.append(np.broadcast_to(np.arange(idx.n_tree, idx.n), (len(q), len(buf))))
        dd, ii = np.concatenate(parts_d, 1), np.concatenate(parts_i, 1)
        order = np.argsort(dd, axis=1, kind="stable")[:, :1]
        assert np.allclose(np.take_along_axis(dd, order, 1), d, rtol=0, atol=1e-15)
        assert np.array_equal(idx.ids[np.take_along_axis(ii, order, 1)], ids), trial


def test_select_many_draws_like_select():
    """select_many(n) draws what n calls of select draw from the map as it stands: modes in the proportions
    p, interest-chosen goals inside leaves of positive interest, random choices while no leaf has any."""
    imap = InterestMap({"s": 1.0}, np.random.default_rng(0), split_threshold=20)
    imap.add_task("t", 2, ["s"])
    assert {c.mode for c in imap.select_many(50)} == {"random"}
    rng = np.random.default_rng(1)
    for i in range(400):   # progress in x < 0.5 only: interest there
        g = rng.random(2)
        imap.update("s", "t", g, 0.5, 0.05 * float(g[0] < 0.5) * rng.random())
    state = imap.rng.bit_generator.state
    choices = imap.select_many(4000)
    imap.rng.bit_generator.state = state
    one_by_one = [imap.select() for _ in range(4000)]
    assert all(a.mode == b.mode and a.task == b.task and np.array_equal(a.goal, b.goal)
               for a, b in zip(choices, one_by_one))
    modes = [c.mode for c in choices]
    for mode, p in zip(InterestMap.MODES, imap.p):
        assert abs(modes.count(mode) / 4000 - p) < 4 * np.sqrt(p * (1 - p) / 4000), mode
    root = imap.tasks["t"].root
    for c in choices:
        assert c.goal.shape == (2,) and ((0 <= c.goal) & (c.goal <= 1)).all()
        if c.mode == "interest":
            leaf = root.leaf_for(c.goal)
            assert leaf in imap.tasks["t"].leaves and leaf.interest[0] > 0
