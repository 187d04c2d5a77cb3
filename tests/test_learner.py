import numpy as np
import pytest

from sgim import evaluate, load_test_goals, make_learner
from sgim.config import ConfigError


def test_same_seed_same_episodes():
    a = make_learner("sagg-riac", "arm-pen-joysticks", seed=7).run(300)
    b = make_learner("sagg-riac", "arm-pen-joysticks", seed=7).run(300)
    c = make_learner("sagg-riac", "arm-pen-joysticks", seed=8).run(300)
    n = a.memory.n
    assert np.array_equal(a.memory.actions[:n], b.memory.actions[:n])
    assert np.array_equal(a.memory.goal[:n], b.memory.goal[:n], equal_nan=True)
    assert not np.array_equal(a.memory.actions[:n], c.memory.actions[:n])


def test_sagg_riac_records_goals_and_competences():
    learner = make_learner("sagg-riac", "arm-pen-joysticks", seed=0).run(200)
    m = learner.memory
    assert m.n == 200 and (m.task[:200] >= 0).all() and (m.n_primitives[:200] == 1).all()
    assert np.all((m.competence[:200] > 0) & (m.competence[:200] <= 1))
    # the competence is exp(-d / kappa) of the goal and the outcome reached in the goal's space
    i = 150
    space_name = m.names[m.task[i]]
    space = m.spaces[space_name]
    goal, reached = m.goal[i, : space.dim], m.outcomes[space_name][i]
    d = np.linalg.norm(space.normalise(goal) - space.normalise(reached))
    if np.isnan(d):
        d = space.diagonal
    assert m.competence[i] == pytest.approx(np.exp(-d / 0.25))


def test_random_uses_sequences_and_no_goals():
    m = make_learner("random", "arm-pen-joysticks", seed=0).run(200).memory
    assert set(np.unique(m.n_primitives[:200])) == {1, 2, 3, 4}
    assert (m.task[:200] == -1).all() and np.isnan(m.competence[:200]).all()


def test_evaluation_does_not_change_the_learner():
    learner = make_learner("sagg-riac", "arm-pen-joysticks", seed=0).run(100)
    goals = load_test_goals("arm-pen-joysticks")
    n, state = learner.memory.n, learner.rng_explore.bit_generator.state
    first = evaluate(learner, goals)
    assert learner.memory.n == n and learner.rng_explore.bit_generator.state == state
    assert evaluate(learner, goals) == first


def test_sagg_riac_beats_random_on_the_joysticks():
    """Goal babbling reaches the objects better than random sequences at equal episodes (fixed seeds).

    On the hand space the two are even on this non-redundant 3-joint arm: random postures already
    cover the hand disc (see the issue note); the gain of goal babbling shows on the objects."""
    goals = load_test_goals("arm-pen-joysticks")
    goals = {k: goals[k] for k in ("joystick1", "joystick2")}

    def error(algo):
        scores = [evaluate(make_learner(algo, "arm-pen-joysticks", seed=s).run(1500), goals) for s in range(3)]
        return np.mean([[s[k].error for k in goals] for s in scores])

    assert error("sagg-riac") < 0.92 * error("random")


def test_keyword_overrides_and_errors():
    learner = make_learner("sagg-riac", "arm-pen-joysticks", seed=0, interest__window=30)
    assert learner.interest.window == 30
    with pytest.raises(ConfigError, match="unknown parameter"):
        make_learner("sagg-riac", "arm-pen-joysticks", bogus=1)


def test_recorded_competence_is_that_of_the_normalised_distance():
    """comp(w_g) = exp(-d / kappa) of the normalised distance from the goal to the outcome reached in its space
    (sqrt(dim) when nothing was reached), for every goal-directed episode."""
    from sgim.competence import competence, normalised_distance

    learner = make_learner("im-pb", "arm-pen-joysticks", seed=3).run(300)
    m = learner.memory
    for i in range(300):
        name = m.names[m.task[i]]
        space = m.spaces[name]
        expected = competence(normalised_distance(space, m.goal[i, : space.dim], m.outcomes[name][i]), learner.scale)
        assert m.competence[i] == pytest.approx(float(expected), rel=1e-12, abs=1e-15)


def test_best_means_of_one_goal_with_k_1_is_the_batched_answer():
    learner = make_learner("im-pb", "arm-pen-joysticks", seed=1).run(400)
    m, rng = learner.memory, np.random.default_rng(7)
    for space in m.names:
        for budget in (None, 1, 2, 4):
            for g in rng.random((20, m.spaces[space].dim)):
                one = m.best_means(space, g, 1, learner.gamma, budget)
                batched = m.best_means(space, g[None, :], 1, learner.gamma, budget)
                for a, b in zip(one, batched):
                    assert a.shape == b.shape == (1,) and a.dtype == b.dtype and np.array_equal(a, b)


@pytest.mark.parametrize("algo", ["im-pb", "sgim-pb"])
def test_procedures_need_two_outcome_spaces(algo):
    """simple-arm has one outcome space: procedure babbling has no other space to decompose into (it failed
    at its first random procedure with numpy's 'high <= 0')."""
    with pytest.raises(ConfigError, match="simple-arm has one \\(hand\\): use sagg-riac or sgim-acts"):
        make_learner(algo, "simple-arm", seed=0)
