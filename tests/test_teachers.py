"""Teachers and the socially guided strategies: who, what and when to imitate."""

import numpy as np
import pytest

from sgim import make_learner
from sgim.config import ConfigError
from sgim.statistics import teacher_share
from sgim.strategies import EmulateProcedure, MimicAction
from sgim.teachers import Teacher
from toy_env import TaughtRegisters

FEW = {f"teacher.{n}.demos": 20 for n in ("hand_teacher", "pen_teacher", "joystick_teacher", "drawing_teacher",
                                          "character_teacher")}


def test_teacher_answers_with_its_nearest_demonstration():
    outcomes = {"a": np.array([[0.1], [0.5], [0.9]])}
    demos = {"a": [np.array([[0.1, 0.1]]), np.array([[0.5, 0.5]]), np.array([[0.9, 0.9]])]}
    t = Teacher("x", ("action",), 5.0, ("a",), outcomes, demos)
    np.testing.assert_array_equal(t.answer("a", np.array([0.62])), [[0.5, 0.5]])
    np.testing.assert_array_equal(t.answer("a", np.array([0.97])), [[0.9, 0.9]])
    with pytest.raises(ValueError, match="not expert in 'b'"):
        t.answer("b", np.array([0.5]))
    with pytest.raises(ValueError, match="answers with action, not 'procedure'"):
        t.answer("a", np.array([0.5]), "procedure")


def test_demonstrations_reach_their_outcomes():
    learner = make_learner("sgim-pb", "arm-pen-joysticks", seed=0, overrides=FEW)
    env = learner.env
    for s in learner.strategies.values():
        if s.teacher is None:
            continue
        for space in s.teacher.spaces:
            outcome = s.teacher.outcomes[space][3]
            env.reset()
            reached = env.execute(s.teacher.demos[space][3]).outcomes[space]
            np.testing.assert_allclose(env.outcome_spaces[space].normalise(reached), outcome)
            if isinstance(s, EmulateProcedure):
                assert set(s.teacher.procedures[space][3].spaces) <= set(env.outcome_spaces)


def test_noise_is_applied_and_bounded():
    learner = make_learner("sgim-pb", TaughtRegisters(), seed=0, overrides={"explore.noise": 0.2,
                                                                            "procedure.noise": 0.2})
    rng = np.random.default_rng(0)
    mimic = learner.strategies["mimic_action:registers"]
    emulate = learner.strategies["emulate_procedure:composer"]
    goal = np.array([0.5])
    demo = mimic.teacher.answer("a", goal)
    tries = np.array([mimic.attempt(learner, "a", goal, rng).actions for _ in range(200)])
    assert tries.min() >= 0 and tries.max() <= 1
    assert 0.1 < np.std(tries[:, 0, 1] - demo[0, 1]) < 0.3
    for _ in range(50):
        att = emulate.attempt(learner, "t", np.array([0.5, 0.5]), rng)
        assert att.teacher == "composer" and att.procedure.spaces == ("a", "b")
        assert all(0 <= g.min() and g.max() <= 1 for g in att.procedure.goals)


def test_costs_change_how_often_the_learner_asks():
    asked = {}
    for cost in (1.0, 20.0):
        overrides = {"teacher.registers.cost": cost, "teacher.composer.cost": cost}
        m = make_learner("sgim-pb", TaughtRegisters(), seed=3, overrides=overrides).run(800).memory
        asked[cost] = float((m.teacher[:800] >= 0).mean())
    assert asked[20.0] < 0.5 * asked[1.0]


def test_a_teacher_is_only_asked_in_its_spaces():
    learner = make_learner("sgim-pb", "arm-pen-joysticks", seed=1, overrides=FEW).run(400)
    m = learner.memory
    expertise = {s.teacher.name: set(s.teacher.spaces) for s in learner.strategies.values() if s.teacher}
    asked = m.teacher[:400] >= 0
    assert asked.any()
    for i in np.flatnonzero(asked):
        assert m.names[m.task[i]] in expertise[m.teacher_names[m.teacher[i]]]
    shares = teacher_share(m)
    assert "drawing_teacher" not in shares["hand"] and "hand_teacher" not in shares["drawing"]


def test_sgim_acts_has_action_teachers_only_and_one_primitive():
    learner = make_learner("sgim-acts", "arm-pen-joysticks", seed=0, overrides=FEW).run(200)
    kinds = {s.kind for s in learner.strategies.values()}
    assert kinds == {"action_exploration", "mimic_action"}
    assert (learner.memory.n_primitives[:200] == 1).all()


def test_sgim_pb_is_deterministic():
    a = make_learner("sgim-pb", "arm-pen-joysticks", seed=4, overrides=FEW).run(150).memory
    b = make_learner("sgim-pb", "arm-pen-joysticks", seed=4, overrides=FEW).run(150).memory
    assert np.array_equal(a.actions[:150], b.actions[:150]) and np.array_equal(a.teacher[:150], b.teacher[:150])


@pytest.mark.parametrize("key, value, message", [
    ("teacher.pen_teacher.spaces", ["pen", "ink"], "teacher.pen_teacher.spaces: unknown outcome space 'ink'"),
    ("teacher.pen_teacher.demos", 0, "teacher.pen_teacher.demos must be >= 1"),
    ("teacher.pen_teacher.cost", -1.0, "teacher.pen_teacher.cost must be > 0"),
    ("teacher.pen_teacher.kinds", ["dance"], "teacher.pen_teacher.kinds must be a non-empty list of action, procedure"),
    ("teacher.pen_teacher.kinds", [], "teacher.pen_teacher.kinds must be a non-empty list"),
    ("teacher.pen_teacher.kinds", ["action", "procedure"], "arm-pen-joysticks cannot demonstrate a procedure for 'pen'"),
])
def test_bad_teacher_declarations(key, value, message):
    with pytest.raises(ConfigError, match=message):
        make_learner("sgim-pb", "arm-pen-joysticks", overrides={key: value})


def test_setup2_procedure_demonstrations_name_their_subgoals():
    from sgim.envs import make_env

    env = make_env("arm-sounds")
    rng = np.random.default_rng(0)
    procedure, actions = env.demonstrate_procedure("tune", rng)
    env.reset()
    reached = env.execute(actions).outcomes
    assert procedure.spaces == ("blue_sound", "green_sound")
    np.testing.assert_allclose(np.concatenate(procedure.goals), reached["tune"], atol=1e-9)
    procedure, actions = env.demonstrate_procedure("green_sound", rng)
    env.reset()
    reached = env.execute(actions).outcomes
    assert procedure.spaces == ("green", "hand")
    np.testing.assert_allclose(reached["green_sound"], env.sound_at("green", procedure.goals[0]), atol=1e-9)
    assert set(env.default_teachers()) == {"hand_teacher", "object_teacher", "sound_teacher", "tune_teacher"}


def test_what_to_imitate_is_a_choice_per_teacher_and_kind():
    """A teacher of a space the environment decomposes answers with actions and with procedures: SGIM-PB has
    a mimic and an emulate strategy for it, and teacher_share counts each (teacher, kind)."""
    learner = make_learner("sgim-pb", "arm-pen-joysticks", seed=2, overrides=FEW).run(600)
    names = set(learner.strategies)
    assert {"mimic_action:drawing_teacher", "emulate_procedure:drawing_teacher", "mimic_action:hand_teacher"} <= names
    assert "emulate_procedure:hand_teacher" not in names
    shares = teacher_share(learner.memory)
    kinds = {k for per in shares.values() for k in per}
    assert {"drawing_teacher:mimic_action", "drawing_teacher:emulate_procedure"} & kinds
    assert all(k == "none" or k.split(":")[1] in ("mimic_action", "emulate_procedure") for k in kinds)
    for task, per in shares.items():
        assert sum(per.values()) == pytest.approx(1.0)
