"""Setup1: kinematics, grab and release, drawing, joysticks and character."""

import numpy as np
import pytest

from sgim.envs.kinematics import PlanarArm, segment_distances




@pytest.mark.parametrize("a, hand", [
    ([0, 0, 0], [0.0, 1.0]),                 # rest: straight up
    ([-0.5, 0, 0], [1.0, 0.0]),              # base turned by -pi/2: straight right
    ([0, 0.5, 0], [-0.6, 0.4]),              # elbow at +pi/2: links 2 and 3 point left
    ([0.5, -0.5, 1.0], [-0.4, 0.1]),         # base left, link 2 up, link 3 down
])
def test_forward_kinematics_by_hand(env, a, hand):
    np.testing.assert_allclose(env.arm.hand(env.arm.joints(np.array(a, float))), hand, atol=1e-12)


def test_inverse_kinematics_round_trip(env, rng):
    for _ in range(50):
        r, t = 0.1 + 0.85 * rng.random(), 2 * np.pi * rng.random()
        target = r * np.array([np.cos(t), np.sin(t)])
        a = env.arm.inverse(target)
        assert a is not None and np.all(np.abs(a) <= 1)
        np.testing.assert_allclose(env.arm.hand(env.arm.joints(a)), target, atol=1e-9)
    assert env.arm.inverse([1.5, 0.0]) is None


def test_segment_distance_catches_a_pass_between_samples():
    path = np.array([[-1.0, 0.0], [1.0, 0.0]])
    d = segment_distances(path, np.array([[0.0, 0.04], [0.0, 0.5], [2.0, 0.0]]))
    np.testing.assert_allclose(d[:, 0], [0.04, 0.5, 1.0])


def _to(env, via, end):
    return env.primitive_to(np.asarray(via, float), np.asarray(end, float))


def test_pen_is_grabbed_when_passed_and_stays_where_released(env):
    env.reset()
    obs = env.execute(_to(env, env.pen0, [0.5, -0.2])[None])
    np.testing.assert_allclose(obs.outcomes["pen"], [0.5, -0.2], atol=1e-9)
    assert obs.changed["pen"] and not obs.changed["joystick1"]
    # the pen lies under the released hand: the next primitive starts on it and carries it along
    obs = env.execute(_to(env, [-0.2, -0.8], [0.1, -0.9])[None])
    np.testing.assert_allclose(obs.outcomes["pen"], [0.1, -0.9], atol=1e-9)


def test_pen_not_grabbed_when_path_stays_away(env):
    env.reset()
    obs = env.execute(_to(env, [0.0, -0.5], [0.5, -0.5])[None])
    assert not obs.changed["pen"] and not obs.changed["drawing"]
    np.testing.assert_allclose(obs.outcomes["pen"], env.pen0)
    assert np.isnan(obs.outcomes["drawing"]).all()


def test_grab_radius_is_the_threshold(env):
    env.reset()
    # hand passes 0.03 from the pen (inside the 0.05 radius): grabbed
    off = env.pen0 + [0.03, 0.0]
    assert env.execute(_to(env, off, [0.5, -0.3])[None]).changed["pen"]
    env.reset()
    off = env.pen0 + [0.08, 0.0]
    end = [0.8, 0.5]
    obs = env.execute(np.concatenate([env.arm.inverse(off), env.arm.inverse(end)])[None])
    hand_path_min = segment_distances(env.arm.hand(env.arm.joint_path(env.arm.joints(np.zeros(3)),
                                                                      env.arm.joints(env.arm.inverse(off)),
                                                                      env.arm.joints(env.arm.inverse(end)))),
                                      env.pen0[None]).min()
    assert obs.changed["pen"] == (hand_path_min <= env.grab_radius)


def test_two_primitives_draw_from_a_to_b(env):
    a, b = np.array([-0.2, 0.45]), np.array([0.2, 0.65])
    env.reset()
    obs = env.execute(np.array([_to(env, env.pen0, a), _to(env, 0.5 * (a + b), b)]))
    first, last = obs.outcomes["drawing"][:2], obs.outcomes["drawing"][2:]
    np.testing.assert_allclose(first, a, atol=1e-9)
    np.testing.assert_allclose(last, b, atol=1e-9)
    np.testing.assert_allclose(obs.outcomes["pen"], b, atol=1e-9)


def test_one_primitive_draws_only_from_the_pen(env):
    env.reset()
    b = np.array([0.25, 0.7])
    obs = env.execute(_to(env, env.pen0, b)[None])
    np.testing.assert_allclose(obs.outcomes["drawing"], np.r_[env.pen0, b], atol=1e-9)


def test_a_move_off_the_paper_is_no_stroke(env):
    env.reset()
    obs = env.execute(_to(env, env.pen0, [0.0, -0.5])[None])
    assert np.allclose(obs.outcomes["pen"], [0.0, -0.5]) and not obs.changed["drawing"]
    # drawn a to b, then the pen carried off the paper: the drawing stays (a, b)
    a, b = np.array([-0.2, 0.45]), np.array([0.2, 0.65])
    env.reset()
    obs = env.execute(np.array([_to(env, env.pen0, a), _to(env, [0.9, 0.0], b), _to(env, [0.0, -0.6], [0.5, -0.5])]))
    np.testing.assert_allclose(obs.outcomes["drawing"], np.r_[a, b], atol=1e-9)


def test_drawing_composes_from_any_pen_moves(env):
    """The stroke is (where the pen lay, where it was released), whatever path the hand took: so two pen
    subgoals reached one after the other make the drawing between them (drawing <- (pen, pen))."""
    a, b = np.array([0.25, 0.4]), np.array([-0.25, 0.7])
    env.reset()
    obs = env.execute(np.array([_to(env, env.pen0, a), _to(env, [-0.9, -0.3], b)]))   # via far off the paper
    np.testing.assert_allclose(obs.outcomes["drawing"], np.r_[a, b], atol=1e-9)


def test_joystick_tilt_is_clipped_to_its_range(env):
    env.reset()
    base = env.bases[0]
    obs = env.execute(_to(env, base, base + [0.05, 0.0])[None])
    np.testing.assert_allclose(obs.outcomes["joystick1"], [0.5, 0.0], atol=1e-9)
    env.reset()
    obs = env.execute(_to(env, base, base + [0.0, -0.4])[None])      # far below: full tilt
    np.testing.assert_allclose(obs.outcomes["joystick1"], [0.0, -1.0], atol=1e-9)


def test_character_needs_both_joysticks(env):
    b1, b2 = env.bases
    R = env.joystick_range
    only1 = _to(env, b1, b1 + R * np.array([0.6, 0.0]))
    only2 = _to(env, b2, b2 + R * np.array([0.0, -0.7]))
    env.reset()
    c = env.execute(only1[None]).outcomes["character"]
    np.testing.assert_allclose(c, [0.6, 0.0], atol=1e-9)        # y needs joystick 2
    env.reset()
    c = env.execute(only2[None]).outcomes["character"]
    np.testing.assert_allclose(c, [0.0, -0.7], atol=1e-9)       # x needs joystick 1
    env.reset()
    obs = env.execute(np.array([only1, only2]))
    np.testing.assert_allclose(obs.outcomes["character"], [0.6, -0.7], atol=1e-9)
    np.testing.assert_allclose(obs.outcomes["joystick1"], [0.6, 0.0], atol=1e-9)


def test_released_knob_is_not_regrabbed_but_pen_is(env):
    b1 = env.bases[0]
    env.reset()
    env.execute(_to(env, b1, b1 + [0.05, 0.0])[None])
    obs = env.execute(_to(env, [0.0, -0.5], [0.2, -0.8])[None])       # start on the knob, leave it
    np.testing.assert_allclose(obs.outcomes["joystick1"], [0.5, 0.0], atol=1e-9)


def test_one_object_at_a_time(env):
    # from the pen to joystick 2: the pen is carried there, the joystick is not moved
    env.reset()
    obs = env.execute(_to(env, env.pen0, env.bases[1])[None])
    assert obs.changed["pen"] and not obs.changed["joystick2"]




def test_arm_rejects_wrong_joint_count():
    with pytest.raises(ValueError):
        PlanarArm([0.5, 0.5], offset=(0.0, 0.0, 0.0))
