"""simple-arm: explauto's simple_arm 'low_dimensional' kinematics, bounds, noise, contract."""

import numpy as np
import pytest

from sgim.algorithms import make_learner
from sgim.envs import make_env
from sgim.envs.simple_arm import link_lengths
from sgim.evaluation import evaluate, generate, load

S3 = np.sqrt(3.0)
P3 = np.pi / 3


@pytest.fixture
def arm():
    return make_env("simple-arm")




def test_link_lengths_decrease_from_the_base_in_ratio_3(arm):
    np.testing.assert_allclose(arm.arm.lengths, np.array([9.0, 3.0, 1.0]) / 13, atol=1e-15)
    np.testing.assert_allclose(link_lengths(4, 2.0), np.array([8.0, 4.0, 2.0, 1.0]) / 15)


@pytest.mark.parametrize("q, hand", [
    ([0, 0, 0], [1.0, 0.0]),                                   # stretched along +x
    ([P3, 0, 0], [0.5, S3 / 2]),                               # whole arm turned by 60 degrees
    ([-P3, 0, 0], [0.5, -S3 / 2]),
    ([0, P3, -P3], [11.5 / 13, 1.5 * S3 / 13]),                 # only the middle link at 60 degrees
    ([P3, P3, P3], [2.0 / 13, 6 * S3 / 13]),                    # links at 60, 120, 180 degrees
])
def test_forward_kinematics_by_hand(arm, q, hand):
    np.testing.assert_allclose(arm.forward(np.array(q, float)), hand, atol=1e-12)


def test_scalar_forward_kinematics_equals_the_vectorised_one(arm, rng):
    for q in arm.action_space.sample(rng, 200):
        np.testing.assert_allclose(arm._hand_xy(*q.tolist()), arm.forward(q), rtol=0, atol=1e-15)


def test_noiseless_execute_is_forward_kinematics():
    arm = make_env("simple-arm", noise=0.0)
    arm.reset(seed=0)
    q = np.array([0.3, -0.5, 0.9])
    obs = arm.execute(q[None])
    np.testing.assert_allclose(obs.outcomes["hand"], arm.forward(q), atol=1e-15)
    assert obs.changed["hand"]
    assert not arm.execute(np.zeros((1, 3))).changed["hand"]       # the rest posture changes nothing


def test_bounds(arm, rng):
    np.testing.assert_allclose(arm.action_space.low, -P3 * np.ones(3))
    np.testing.assert_allclose(arm.action_space.high, P3 * np.ones(3))
    space = arm.outcome_spaces["hand"]
    np.testing.assert_allclose(space.low, [-0.5, -1.0])
    np.testing.assert_allclose(space.high, [1.0, 1.0])
    hands = arm.forward(arm.action_space.sample(rng, 20000))
    assert np.all(hands >= space.low) and np.all(hands <= space.high)
    assert hands[:, 0].min() > 0.15 and np.abs(hands[:, 1]).max() < 0.91     # what the joint limits reach
    with pytest.raises(ValueError, match="outside the action bounds"):
        arm.execute(np.array([[1.1, 0.0, 0.0]]))


def test_noise_level(arm):
    arm.reset(seed=3)
    q = np.array([0.3, -0.2, 0.1])
    hands = np.array([arm.execute(q[None]).outcomes["hand"] for _ in range(4000)])
    residual = hands - arm.forward(q)
    np.testing.assert_allclose(residual.mean(axis=0), 0.0, atol=0.0015)       # 4.5 standard errors
    np.testing.assert_allclose(residual.std(axis=0), 0.02, rtol=0.05)
    assert abs(np.corrcoef(residual.T)[0, 1]) < 0.06


def test_noisy_hand_is_clipped_to_the_bounds(arm):
    arm.reset(seed=1)
    xs = np.array([arm.execute(np.zeros((1, 3))).outcomes["hand"][0] for _ in range(200)])
    assert xs.max() == 1.0 and xs.min() < 1.0




def test_compound_action_observes_its_last_posture():
    arm = make_env("simple-arm", noise=0.0)
    actions = np.array([[0.5, 0.5, 0.5], [P3, 0.0, 0.0]])
    np.testing.assert_allclose(arm.execute(actions).outcomes["hand"], [0.5, S3 / 2], atol=1e-12)
    np.testing.assert_allclose(arm.observe().outcomes["hand"], [0.5, S3 / 2], atol=1e-12)




def test_demonstrate_draws_postures_in_the_box(arm, rng):
    a = arm.demonstrate("hand", rng)
    assert a.shape == (1, 3) and arm.action_space.contains(a)
    with pytest.raises(ValueError, match="unknown outcome space 'pen'"):
        arm.demonstrate("pen", rng)


def test_shipped_test_goals_are_reproducible(arm):
    goals = load("simple-arm")
    assert set(goals) == {"hand"} and goals["hand"].shape == (100, 2)
    np.testing.assert_array_equal(generate(make_env("simple-arm"))["hand"], goals["hand"])


def test_sagg_riac_learns_to_reach():
    learner = make_learner("sagg-riac", "simple-arm", seed=0).run(1000)
    score = evaluate(learner, load("simple-arm"))["hand"]
    assert score.error_raw < 0.08                  # after one episode it misses by ~0.58
