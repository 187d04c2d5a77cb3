"""Procedures: execution, the length cap, recursion, the learned hierarchy, determinism, bad input."""

import numpy as np
import pytest

from sgim import make_learner
from sgim.config import ConfigError
from sgim.hierarchy import learned_hierarchy
from sgim.statistics import strategy_share
from sgim.spaces import Procedure
from toy_env import Registers


def record(learner, actions, procedure=None):
    env = learner.env
    env.reset()
    obs = env.execute(actions)
    learner.memory.add(actions, obs.outcomes, obs.changed, strategy=0, procedure=procedure)
    return obs


def test_drawing_procedure_of_two_pen_subgoals_reproduces_the_drawing():
    learner = make_learner("im-pb", "arm-pen-joysticks", seed=0)
    env = learner.env
    a, b = np.array([-0.15, 0.5]), np.array([0.15, 0.6])
    record(learner, env.primitive_to(env.pen0, a)[None])      # known: a primitive putting the pen at a
    record(learner, env.primitive_to(env.pen0, b)[None])      # known: a primitive putting the pen at b
    done = learner.resolver.execute(Procedure(("pen", "pen"), (a, b)), budget=4)
    actions = done.actions
    assert actions.shape == (2, 6) and done.means == (0, 1)   # each subgoal replayed a recorded episode
    env.reset()
    obs = env.execute(actions)
    np.testing.assert_allclose(obs.outcomes["pen"], b, atol=1e-9)
    np.testing.assert_allclose(obs.outcomes["drawing"][2:], b, atol=1e-9)
    np.testing.assert_allclose(obs.outcomes["drawing"][:2], a, atol=1e-9)


def test_length_cap_falls_back_to_shorter_means():
    learner = make_learner("im-pb", Registers(), seed=0)
    record(learner, np.array([[0.1, 0.9], [0.2, 0.8], [0.3, 0.3]]))   # 3 primitives: a = 0.3 exactly
    record(learner, np.array([[0.35, 0.35]]))                         # 1 primitive:  a = 0.35
    record(learner, np.array([[0.6, 0.6]]))                           # 1 primitive:  b = 0.6
    proc = Procedure(("a", "b"), (np.array([0.3]), np.array([0.6])))
    for budget in (2, 3, 4, 5):
        assert len(learner.resolver.execute(proc, budget).actions) <= budget
    np.testing.assert_allclose(learner.resolver.execute(proc, 2).actions, [[0.35, 0.35], [0.6, 0.6]])  # 3 do not fit
    np.testing.assert_allclose(learner.resolver.execute(proc, 4).actions[:3], [[0.1, 0.9], [0.2, 0.8], [0.3, 0.3]])
    assert learner.resolver.execute(proc, 1) is None


def test_recursion_terminates_on_cyclic_procedures():
    learner = make_learner("im-pb", Registers(), seed=0)
    rng = np.random.default_rng(0)
    for _ in range(60):                                        # procedures of a that use a and b, of b that use a...
        names = tuple(rng.choice(["a", "b"], size=2))
        actions = rng.random((int(rng.integers(2, 5)), 2))
        record(learner, actions, Procedure(names, tuple(rng.random((2, 1)))))
    calls = {"n": 0}
    resolve = learner.resolver.resolve

    def counting(*args):
        calls["n"] += 1
        return resolve(*args)

    learner.resolver.resolve = counting
    means = learner.resolver.resolve("a", np.array([0.4]), 4)
    assert means is not None and len(means.actions) <= 4
    assert calls["n"] < 200


def test_hierarchy_prunes_to_the_true_decomposition():
    learner = make_learner("im-pb", Registers(), seed=1).run(1500)
    grid = np.linspace(0.05, 0.95, 7)
    goals = {"t": np.array([[x, y] for x in grid for y in grid]), "a": grid[:, None], "b": grid[:, None]}
    h = learned_hierarchy(learner, goals)
    # only the valid decompositions remain: (a, a) and (b, b) are pruned; the rest of t's goals are reached
    # by compound actions that procedures of other tasks recorded
    valid = h["t"].get("a,b", 0) + h["t"].get("b,a", 0)
    assert valid > 0.3 and valid >= 0.85 * sum(h["t"].values())
    shares = strategy_share(learner.memory)
    # a single primitive never reaches t: procedure babbling is chosen more for t than for a
    assert shares["t"]["procedure_babbling"] > shares["a"]["procedure_babbling"]


def test_test_phase_reaches_t_through_the_procedure():
    learner = make_learner("im-pb", Registers(), seed=1).run(1500)
    means = learner.exploit_means("t", np.array([[0.2, 0.7], [0.8, 0.3]]))
    for m, goal in zip(means, ([0.2, 0.7], [0.8, 0.3])):
        assert m is not None and len(m.actions) >= 2
        learner.env.reset()
        reached = learner.env.execute(m.actions).outcomes["t"]
        assert np.linalg.norm(reached - goal) < 0.05
        assert m.procedure is None or set(m.procedure.spaces) == {"a", "b"}


def test_im_pb_is_deterministic():
    a = make_learner("im-pb", "arm-pen-joysticks", seed=5).run(200).memory
    b = make_learner("im-pb", "arm-pen-joysticks", seed=5).run(200).memory
    assert np.array_equal(a.actions[:200], b.actions[:200])
    assert np.array_equal(a.procedure_spaces[:200], b.procedure_spaces[:200])
    assert np.array_equal(a.procedure_goals[:200], b.procedure_goals[:200], equal_nan=True)
    assert (a.procedure_spaces[:200, 0] >= 0).any() and (a.n_primitives[:200] <= 4).all()


def test_bad_procedures_and_keys():
    learner = make_learner("im-pb", "arm-pen-joysticks", seed=0)
    with pytest.raises(ValueError, match="unknown outcome space 'paint'"):
        Procedure(("pen", "paint"), (np.zeros(2), np.zeros(2))).check(learner.env.outcome_spaces)
    with pytest.raises(ValueError, match="at least 2 subgoals"):
        Procedure(("pen",), (np.zeros(2),))
    with pytest.raises(ConfigError, match=r"procedure.length must be in \[2, 100\]"):
        make_learner("im-pb", "arm-pen-joysticks", overrides={"procedure.length": 1})
    with pytest.raises(ConfigError, match=r"explore.max_primitives must be in \[1, 100\]"):
        make_learner("im-pb", "arm-pen-joysticks", overrides={"explore.max_primitives": 0})


def test_a_subgoal_under_a_budget_searches_past_the_k_nearest():
    """Every one of a's k = 8 nearest outcomes is a 3-primitive means: under a budget of 1 the subgoal still
    gets the nearest 1-primitive one, farther away."""
    learner = make_learner("im-pb", Registers(), seed=0)
    for i in range(12):
        v = 0.30 + 0.001 * i
        record(learner, np.array([[0.1, 0.9], [0.2, 0.8], [0.3, v]]))          # 3 primitives: a = v
    record(learner, np.array([[0.2, 0.5]]))                                    # 1 primitive: a = 0.5
    means = learner.resolver.resolve("a", np.array([0.3]), budget=1)
    np.testing.assert_allclose(means.actions, [[0.2, 0.5]])
    assert means.source == 12


def test_the_length_penalty_prefers_one_primitive_at_nearly_the_same_distance():
    learner = make_learner("im-pb", Registers(), seed=0)
    record(learner, np.array([[0.1, 0.9], [0.2, 0.8], [0.3, 0.496]]))   # 3 primitives, at 0.004 from 0.5
    record(learner, np.array([[0.3, 0.505]]))                           # 1 primitive, at 0.005: 1.2 d < 1.2^3 d
    record(learner, np.array([[0.1, 0.9], [0.3, 0.700]]))
    means = learner.resolver.resolve("a", np.array([0.5]), budget=4)
    np.testing.assert_allclose(means.actions, [[0.3, 0.505]])
    assert learner.exploit_means("a", np.array([[0.5]]))[0].source == 1


def test_credit_goes_to_the_procedure_tree_whatever_the_goal():
    """An episode run for a goal of a through the procedure (t, a), whose t subgoal replayed an episode of
    the procedure (a, b): its t outcome is credited to (a, b), one level down the tree; its a outcome to
    nothing (the last a subgoal replayed a plain action)."""
    learner = make_learner("im-pb", Registers(), seed=0)
    record(learner, np.array([[0.2, 0.1], [0.8, 0.7]]),
           Procedure(("a", "b"), (np.array([0.1]), np.array([0.7]))))          # episode 0: t = (0.1, 0.7)
    record(learner, np.array([[0.2, 0.4]]))                                     # episode 1: a = 0.4
    env = learner.env
    env.reset()
    actions = np.array([[0.2, 0.1], [0.8, 0.7], [0.2, 0.4]])
    obs = env.execute(actions)
    learner.memory.add(actions, obs.outcomes, obs.changed, strategy=0, task=0,
                       procedure=Procedure(("t", "a"), (np.array([0.1, 0.7]), np.array([0.4]))), means=(0, 1))
    assert learner.memory.credit(2, "t").spaces == ("a", "b")
    assert learner.memory.credit(2, "a") is None and learner.memory.credit(2, "b").spaces == ("t", "a")
    means = learner.exploit_means("t", np.array([[0.4, 0.7]]))[0]            # episode 2 reached it
    assert means.source == 2 and means.procedure.spaces == ("a", "b")


def test_the_learned_hierarchy_prunes_the_decompositions_that_fail():
    """H learned while exploring (Thompson draws over Beta posteriors of the competences): dense at first,
    then t <- (a, b) or (b, a) hold most of the probability of being t's best decomposition."""
    learner = make_learner("im-pb", Registers(), seed=1)
    others = ["a", "b"]
    assert learner.hierarchy.shares("t", others) == pytest.approx({k: 0.25 for k in ("a,a", "a,b", "b,a", "b,b")},
                                                                  abs=0.03)
    learner.run(1500)
    h = learner.hierarchy.shares("t", others)
    assert h.get("a,b", 0) + h.get("b,a", 0) > 0.9
    assert learner.hierarchy.tried("t", others) > 50
