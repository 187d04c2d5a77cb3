"""Setup3: pymunk world, pushing, walls, button, persistent world and its reset schedule, checkpoints."""

import json

import numpy as np
import pytest

from sgim import make_learner
from sgim.algorithms import resolve_config
from sgim.config import ConfigError
from sgim.envs import make_env
from sgim.envs.push_solver import PushSolver, waypoint


@pytest.fixture
def push():
    return make_env("mobile-push")


def place(env, robot, cylinders, radii=None, obstacles=None, obstacle_radii=None):
    """Put the bodies where a test wants them (world and episode start alike)."""
    s = env.get_state()
    n = len(cylinders)
    world = {"robot": robot, "cylinders": cylinders, "angles": np.zeros(n),
             "cylinder_radius": radii if radii is not None else s["world.cylinder_radius"]}
    if obstacles is not None:
        world.update(obstacles=obstacles, obstacle_radius=obstacle_radii)
    for key, value in world.items():
        s[f"world.{key}"] = s[f"start.{key}"] = np.array(value, dtype=float)
    env.set_state(s)




def test_spaces_and_context(push):
    assert list(push.outcome_spaces) == ["robot", "cylinder1", "cylinder1_rel", "cylinder2", "cylinder2_rel", "button",
                                        "cylinder1_rel_cylinder2", "cylinder1_rel_button", "cylinder2_rel_button"]
    ctx = push.reset(seed=4)
    lo, hi = push.parameters()["cylinder_radius"]
    assert lo <= ctx["cylinder1_radius"][0] <= hi and 0 <= ctx["obstacle1_colour"][0] <= 1
    start = push.observe().outcomes
    for k, v in start.items():
        np.testing.assert_array_equal(ctx[f"{k}_start"], v)
    np.testing.assert_array_equal(ctx["robot_start"], [200.0, 200.0])      # a new world starts at the centre
    assert json.loads(json.dumps(push.parameters())) == push.parameters()


def test_free_drive_moves_speed_times_duration(push):
    place(push, [100.0, 100.0], [[350.0, 350.0], [50.0, 350.0]], obstacles=[[350.0, 50.0]], obstacle_radii=[15.0])
    obs = push.execute(np.array([[0.5, 1.0]]))
    reach = push.physics.speed * push.physics.duration                    # 120 u per axis at full command
    np.testing.assert_allclose(obs.outcomes["robot"] - [100.0, 100.0], [0.5 * reach, reach], atol=0.6)
    assert obs.changed["robot"] and obs.changed["cylinder1_rel"] and not obs.changed["cylinder1"]


def test_push_moves_the_cylinder_and_the_obstacle_holds(push):
    place(push, [100.0, 200.0], [[150.0, 200.0], [50.0, 350.0]], radii=[15.0, 15.0],
          obstacles=[[300.0, 60.0]], obstacle_radii=[15.0])
    obs = push.execute(np.array([[1.0, 0.0]]))
    assert obs.outcomes["cylinder1"][0] > 250 and obs.changed["cylinder1"] and not obs.changed["cylinder2"]
    # drive into the fixed obstacle: the robot stops against it, the obstacle stays
    place(push, [300.0, 160.0], [[50.0, 50.0], [50.0, 350.0]], radii=[15.0, 15.0],
          obstacles=[[300.0, 60.0]], obstacle_radii=[15.0])
    obs = push.execute(np.array([[0.0, -1.0], [0.0, -1.0]]))
    np.testing.assert_array_equal(push.world.obstacles, [[300.0, 60.0]])
    assert obs.outcomes["robot"][1] == pytest.approx(60.0 + 15.0 + push.physics.robot_radius, abs=1.0)


def test_pushing_a_cylinder_against_the_obstacle_does_not_go_through(push):
    place(push, [100.0, 20.0], [[100.0, 60.0], [300.0, 300.0]], radii=[10.0, 15.0],
          obstacles=[[100.0, 100.0]], obstacle_radii=[15.0])
    push.execute(np.array([[0.0, 1.0]] * 3))
    assert np.linalg.norm(push.world.cylinders[0] - [100.0, 100.0]) > 25.0 - 1.0


def test_a_cylinder_pushes_another(push):
    place(push, [60.0, 200.0], [[100.0, 200.0], [140.0, 200.0]], radii=[15.0, 15.0],
          obstacles=[[350.0, 50.0]], obstacle_radii=[15.0])
    obs = push.execute(np.array([[0.6, 0.0]]))
    assert obs.changed["cylinder2"] and obs.outcomes["cylinder2"][0] > 160
    # the third level's observables: cylinder 1 relative to cylinder 2 and to the button
    o = obs.outcomes
    np.testing.assert_array_equal(o["cylinder1_rel_cylinder2"], o["cylinder1"] - o["cylinder2"])
    np.testing.assert_array_equal(o["cylinder2_rel_button"], o["cylinder2"] - push.button)
    assert obs.changed["cylinder1_rel_cylinder2"] and obs.changed["cylinder2_rel_button"]


@pytest.mark.parametrize("space", ["cylinder1_rel_cylinder2", "cylinder2_rel_button"])
def test_the_solver_puts_a_cylinder_beside_another_or_the_button(push, space):
    push.reset(seed=3)
    rng = np.random.default_rng(1)
    solver = PushSolver(push)
    obs = push.execute(solver.demonstrate(space, rng))
    assert obs.changed[space] and np.linalg.norm(obs.outcomes[space] - solver.target) < 60.0


def test_walls_hold(push, rng):
    W, H = push.physics.width, push.physics.height
    for _ in range(40):
        push.reset()
        obs = push.execute(rng.uniform(-1, 1, (3, 2)), record=True)
        r = push.world.cylinder_radius
        for path in obs.trace["cylinders"]:        # (T + 1, n, 2): squeezed, a few u into a wall at most
            assert np.all(path >= r[:, None] - 6) and np.all(path <= np.array([W, H]) - r[:, None] + 6)
        R = push.physics.robot_radius
        assert np.all(push.world.robot >= R) and np.all(push.world.robot <= [W - R, H - R])
        assert np.all(push.world.cylinders >= r[:, None]) and np.all(push.world.cylinders <= np.array([W, H]) - r[:, None])


def test_button_is_pressed_while_a_cylinder_covers_it(push):
    b = push.button
    place(push, [100.0, 100.0], [b + [14.0, 0.0], [50.0, 350.0]], radii=[15.0, 15.0])
    obs = push.observe()
    assert obs.outcomes["button"][0] == 1.0 and not obs.changed["button"]
    place(push, [100.0, 100.0], [b + [16.0, 0.0], [50.0, 350.0]], radii=[15.0, 15.0])
    assert push.observe().outcomes["button"][0] == 0.0
    # pushed onto it: the scripted solver for the button
    push.reset(seed=3)
    obs = push.execute(push.demonstrate("button", np.random.default_rng(0)))
    assert obs.outcomes["button"][0] == 1.0 and obs.changed["button"]


def test_world_persists_and_is_redrawn_every_reset_every():
    env = make_env("mobile-push", reset_every=3)
    env.reset(seed=5)
    radii = env.world.cylinder_radius.copy()
    for _ in range(3):
        env.reset()
        np.testing.assert_array_equal(env.world.cylinder_radius, radii)
        obs = env.execute(np.array([[0.4, -0.3]]))
    end = obs.outcomes["robot"]
    ctx = env.reset()                                                     # the 4th: a new world
    assert not np.array_equal(env.world.cylinder_radius, radii)
    np.testing.assert_array_equal(ctx["robot_start"], [200.0, 200.0])
    assert not np.allclose(end, [200.0, 200.0])


def test_robot_and_objects_continue_and_changed_is_per_episode(push):
    place(push, [100.0, 200.0], [[150.0, 200.0], [50.0, 350.0]], radii=[15.0, 15.0],
          obstacles=[[350.0, 50.0]], obstacle_radii=[15.0])
    first = push.execute(np.array([[1.0, 0.0]]))
    ctx = push.reset()                                                    # not a redraw: the world continues
    np.testing.assert_array_equal(ctx["robot_start"], first.outcomes["robot"])
    np.testing.assert_array_equal(ctx["cylinder1_start"], first.outcomes["cylinder1"])
    second = push.execute(np.array([[0.0, -0.5]]))                         # away from cylinder 1
    np.testing.assert_array_equal(second.outcomes["cylinder1"], first.outcomes["cylinder1"])
    assert not second.changed["cylinder1"] and second.changed["robot"]


def test_checkpoint_continues_identically(push, rng):
    push.reset(seed=11)
    for _ in range(7):
        push.reset()
        push.execute(rng.uniform(-1, 1, (2, 2)))
    state = push.get_state()
    for k, v in state.items():
        assert isinstance(v, np.ndarray) or json.loads(json.dumps(v)) == v, k
    actions = [rng.uniform(-1, 1, (int(rng.integers(1, 4)), 2)) for _ in range(8)]   # crosses a redraw

    def run(env):
        out = []
        for a in actions:
            ctx = env.reset()
            obs = env.execute(a)
            out.append((ctx, obs.outcomes, obs.changed))
        return out

    a = run(push)
    fresh = make_env("mobile-push")
    fresh.set_state(state)
    for x, y in zip(a, run(fresh)):
        for d1, d2 in zip(x, y):
            assert d1.keys() == d2.keys() and all(np.array_equal(d1[k], d2[k]) for k in d1)




def test_demonstrations_reach_and_do_not_change_the_world(push):
    push.reset(seed=2)
    state = push.get_state()
    rng = np.random.default_rng(1)
    solver = PushSolver(push)
    actions = solver.demonstrate("robot", rng)
    assert all(np.array_equal(v, push.get_state()[k]) if isinstance(v, np.ndarray) else v == push.get_state()[k]
               for k, v in state.items())
    obs = push.execute(actions)
    assert np.linalg.norm(obs.outcomes["robot"] - solver.target) < 2.0
    push.reset(seed=2)
    actions = solver.demonstrate("cylinder2", rng)
    assert 1 < len(actions) <= push.demo_primitives
    obs = push.execute(actions)
    assert obs.changed["cylinder2"]
    with pytest.raises(ValueError, match="unknown outcome space"):
        push.demonstrate("pen", rng)


def test_waypoint_goes_around_a_disc():
    w = waypoint(np.array([0.0, 0.0]), np.array([10.0, 0.0]), [(np.array([5.0, 0.5]), 2.0)])
    assert np.linalg.norm(w - [5.0, 0.5]) == pytest.approx(2.2) and w[1] < 0
    np.testing.assert_array_equal(waypoint(np.zeros(2), np.array([10.0, 0.0]), [(np.array([5.0, 5.0]), 2.0)]), [10.0, 0.0])




def test_config_overrides_reach_the_env():
    config = resolve_config("mobile-push", "sagg-riac", {"env.reset_every": 5})
    assert config["env.reset_every"] == 5 and config["env.cylinder_radius"] == [10.0, 22.0]
    with pytest.raises(ConfigError, match="env.speed"):
        make_learner("sagg-riac", "mobile-push", overrides={"env.speed": -3.0})




def test_evaluation_starts_every_goal_from_the_same_world():
    """Each test goal starts from reset(seed=i): the persistent world does not leak from goal to goal."""
    from sgim import evaluate, load_test_goals

    goals = {k: v[:8] for k, v in load_test_goals("mobile-push").items()}
    assert set(goals) == set(make_env("mobile-push").outcome_spaces) and (goals["button"] == 1).all()
    learner = make_learner("sagg-riac", "mobile-push", seed=0).run(40)
    env = make_env("mobile-push")
    first = evaluate(learner, goals, env)
    assert evaluate(learner, goals, env) == first


def test_test_goals_are_reproducible():
    from sgim.evaluation.test_goals import generate

    a, b = (generate(make_env("mobile-push"), n=2, seed=5) for _ in range(2))
    assert all(np.array_equal(a[k], b[k]) for k in a)
