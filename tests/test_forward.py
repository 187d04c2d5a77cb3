"""The forward check of the contextual inverse model: each candidate's action predicted (and corrected) in the
context at hand by a local linear forward model, the record kept where the model is no more precise."""

import numpy as np
import pytest

from sgim import make_learner
from sgim.memory import Memory
from sgim.chime.models import local_linear
from sgim.spaces import ActionSpace, OutcomeSpace
from toy_env import Slide


def wall_memory(forward_points: int, step: bool = True, noise: float = 0.0, n: int = 400, wall: bool = True) -> Memory:
    """x in [0, 1] starts at x_start and moves by 0.2 a (a in [-1, 1]), stopped by walls at 0 and 1 (plus
    ``noise`` uniform in +-noise that no action controls); the context S_T is the start.  With ``wall``, a last
    episode whose displacement is exactly +0.05: a full push from 0.95, stopped by the wall."""
    space = OutcomeSpace([0.0], [1.0], name="x")
    start = OutcomeSpace([0.0], [1.0], name="x_start")
    m = Memory({"x": space}, 1, 1, ["s"], contexts={"x_start": start}, frames={"x": "x_start"}, context_weight=0.0,
               action_space=ActionSpace([-1.0], [1.0]), forward_points=forward_points, forward_step=step)
    rng = np.random.default_rng(0)
    for _ in range(n):
        s, a = rng.uniform(0, 1), rng.uniform(-1, 1)
        x = np.clip(s + 0.2 * a, 0.0, 1.0) + rng.uniform(-noise, noise)
        m.add(np.array([[a]]), {"x": np.array([x])}, {"x": True}, strategy=0, context={"x_start": np.array([s])})
    if wall:
        m.add(np.array([[1.0]]), {"x": np.array([1.0])}, {"x": True}, strategy=0, context={"x_start": np.array([0.95])})
    return m


def test_a_displacement_a_wall_stopped_is_not_replayed_in_the_open():
    here = {"x_start": np.array([0.5])}
    goal = np.array([0.55])                                       # +0.05 from 0.5: a = 0.25
    plain = wall_memory(0)
    ids, _, actions = plain.best_compounds("x", goal, 1, 1.0, context=here)
    assert ids[0] == len(plain) - 1 and actions[0][0, 0] == 1.0   # the stopped push, replayed: +0.2
    checked = wall_memory(2)
    ids, costs, actions = checked.best_compounds("x", goal, 8, 1.0, context=here)
    assert actions[0][0, 0] == pytest.approx(0.25, abs=1e-3)      # one step under the (exactly linear) fit
    assert costs[0] < 1e-3


def test_without_the_step_the_check_chooses_among_the_recorded_actions():
    m = wall_memory(2, step=False)
    ids, _, actions = m.best_compounds("x", np.array([0.55]), 8, 1.0, context={"x_start": np.array([0.5])})
    assert ids[0] != len(m) - 1 and actions[0][0, 0] == m.actions[ids[0], 0, 0]
    assert abs(0.2 * actions[0][0, 0] - 0.05) < 0.01


def test_where_no_action_controls_the_outcome_the_record_stands():
    m = wall_memory(2, noise=0.3, wall=False)                      # noise larger than any push
    plain = wall_memory(0, noise=0.3, wall=False)
    here = {"x_start": np.array([0.5])}
    ids, costs, actions = m.best_compounds("x", np.array([0.55]), 8, 1.0, context=here)
    p_ids, p_costs, p_actions = plain.best_compounds("x", np.array([0.55]), 8, 1.0, context=here)
    assert ids[0] == p_ids[0] and costs[0] == p_costs[0] and np.array_equal(actions[0], p_actions[0])


def test_local_linear_recovers_a_plane_and_its_slopes():
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 1, (50, 3))
    Y = X @ np.array([[1.0], [-2.0], [0.5]]) + 0.3
    nn = np.tile(np.arange(50), (2, 1))
    b, J, rms = local_linear(X[nn] - X[:2, None, :], Y[nn], 1e-9, residual=True)
    assert np.allclose(b[:, 0], Y[:2, 0], atol=1e-6) and np.allclose(J[0, :, 0], [1.0, -2.0, 0.5], atol=1e-6)
    assert np.all(rms < 1e-6)


def test_a_learner_in_context_learns_through_the_forward_check():
    """Slide: the learner's memory feeds the check, its episodes replay corrected actions, a checkpoint-free run
    is reproducible."""
    a = make_learner("sagg-riac", Slide(), seed=3).run(60)
    b = make_learner("sagg-riac", Slide(), seed=3).run(60)
    assert np.array_equal(a.memory.actions[: a.memory.n], b.memory.actions[: b.memory.n])
    assert a.memory.forward_data and a.memory.forward_upto["a"] <= a.memory.n
    off = make_learner("sagg-riac", Slide(), seed=3, overrides={"context.forward_points": 0}).run(60)
    assert not off.memory.forward_data
    assert not np.array_equal(a.memory.actions[: a.memory.n], off.memory.actions[: off.memory.n])


def test_the_neighbours_past_the_matrix_product_are_the_tree_s_and_the_buffer_s():
    """Up to BRUTE points one matrix product, past it the index's tree and the rest: the same k nearest."""
    from sgim.memory.forward import ForwardData

    rng = np.random.default_rng(4)
    points = rng.random((900, 5))
    small, large = ForwardData(5, 1), ForwardData(5, 1)
    large.BRUTE = 100                                             # this instance searches its tree past 100 points
    for data in (small, large):
        data.add_many(points[:700], np.zeros((700, 1)))
        data.add_many(points[700:], np.zeros((200, 1)))           # a buffer beside the tree
    assert large.index.tree is not None and large.index.n_tree < large.index.n
    x = rng.random((6, 5))
    exact = np.argsort(((x[:, None] - points[None]) ** 2).sum(axis=2), axis=1)[:, :12]
    for data in (small, large):
        rows, radius = data.neighbours(x, 12)
        assert [sorted(r) for r in rows.tolist()] == [sorted(r) for r in exact.tolist()]
        assert np.allclose(radius, np.linalg.norm(points[exact[:, -1]] - x, axis=1))
