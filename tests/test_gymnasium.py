"""The Gymnasium adapter (sgim.envs.gymnasium): PD posture primitives, constant primitives on a non-MuJoCo
environment, outcomes from bodies and from the observation, pinned and randomised worlds, bounds,
configuration errors, a learner on the presets, checkpoints."""

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")

import sgim  # noqa: E402
from sgim.config import ConfigError  # noqa: E402
from sgim.envs import make_env  # noqa: E402
from sgim.envs.checker import check_env  # noqa: E402
from sgim.store import checkpoint as ck  # noqa: E402


@pytest.fixture(scope="module")
def reacher():
    return make_env("gym-reacher")


def test_a_posture_primitive_reaches_its_target(reacher):
    reacher.reset()
    a = np.array([0.4, -0.5])
    reacher.execute(a[None])
    d = reacher.gym.data
    target = reacher._q_low + (a + 1) / 2 * (reacher._q_high - reacher._q_low)
    assert np.abs(d.qpos[reacher._qadr] - target).max() < 0.02          # the PD controller got there
    hand = reacher.observe().outcomes["fingertip"]
    lengths = 0.1, 0.11                                                   # Reacher's links, fingertip at the end
    q0, q1 = target
    expected = [lengths[0] * np.cos(q0) + lengths[1] * np.cos(q0 + q1), lengths[0] * np.sin(q0) + lengths[1] * np.sin(q0 + q1)]
    np.testing.assert_allclose(hand, expected, atol=0.005)


def test_the_world_is_pinned_or_randomised_with_its_start_as_context():
    pinned = make_env("gym-reacher")
    starts = {tuple(pinned.gym.data.qpos.round(6)) for _ in range(3) if pinned.reset() is not None}
    assert len(starts) == 1 and pinned.context_spaces == {}
    free = make_env("gym-reacher", world_seed=None, bounds="auto", bounds_episodes=20)
    contexts = [free.reset()["start"] for _ in range(3)]
    assert set(free.context_spaces) == {"start", "fingertip_start"} and contexts[0].shape == (free.context_spaces["start"].dim,)
    assert free.context_frames == {"fingertip": "fingertip_start"}                # the fingertip relative to its start
    assert not np.array_equal(contexts[0], contexts[1])                   # the target moves from reset to reset
    free.reset(seed=4)
    a = free.reset()
    free.reset(seed=4)
    np.testing.assert_array_equal(a["start"], free.reset()["start"])      # from the run's seed


def test_constant_primitives_and_observation_outcomes_on_a_classic_control_env():
    env = make_env("gymnasium", id="Pendulum-v1", primitive="constant", steps=5, outcomes={"tip": "obs:0:2"},
                   bounds={"tip": [[-1.0, -1.0], [1.0, 1.0]]})
    assert env.action_space.dim == 1
    check_env(env, episodes=8)
    env.reset()
    before = env.observe().outcomes["tip"]
    obs = env.execute(np.array([[1.0], [1.0]]))
    assert obs.changed["tip"] and not np.allclose(obs.outcomes["tip"], before)


def test_auto_bounds_hold_what_exploration_reaches():
    env = make_env("gym-reacher", bounds="auto", bounds_episodes=30, margin=0.1)
    space = env.outcome_spaces["fingertip"]
    assert np.all(space.high - space.low > 0.3) and np.all(space.high < 0.3) and np.all(space.low > -0.3)
    again = make_env("gym-reacher", bounds="auto", bounds_episodes=30, margin=0.1).outcome_spaces["fingertip"]
    assert np.array_equal(again.low, space.low) and np.array_equal(again.high, space.high)


@pytest.mark.parametrize("overrides, message", [
    ({"id": "NoSuchEnv-v0"}, "env.id: gymnasium.make"),
    ({"joints": ["joint0", "elbow"]}, "env.joints: 'elbow' is not an actuated joint"),
    ({"outcomes": {"hand": "body:hand"}}, "env.outcomes: 'hand': no body 'hand'"),
    ({"outcomes": {"hand": "obs:0:99"}}, "outside the observation"),
    ({"outcomes": {"hand": "limb:x"}}, "must be 'body:NAME"),
    ({"primitive": "torque"}, "env.primitive must be one of posture, constant"),
    ({"bounds": {"fingertip": [[0.0], [1.0]]}}, "env.bounds: 'fingertip' needs 2 finite lows"),
    ({"joint_ranges": {"joint1": [1.0, -1.0]}}, "env.joint_ranges: 'joint1' needs [low, high]"),
    ({"gains": [1.0]}, "env.gains: expected a list of 2"),
    ({"id": "CartPole-v1", "primitive": "constant", "outcomes": {"x": "obs:0:1"}},
     "env.id: CartPole-v1's action space is Discrete.2.; sgim's primitives need a one-dimensional continuous"),
])
def test_configuration_errors_name_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
        make_env("gym-reacher", **overrides)


def test_set_values_of_any_toml_type_reach_the_adapter():
    config = sgim.resolve_config("gymnasium", "random", {
        "env.id": "Pendulum-v1", "env.primitive": '"constant"', "env.steps": "5", "env.world_seed": "none",
        "env.outcomes": '{tip = "obs:0:2", speed = "obs:2:3"}', "env.bounds": "auto", "env.bounds_episodes": "10"})
    assert config["env.outcomes"] == {"tip": "obs:0:2", "speed": "obs:2:3"} and config["env.world_seed"] is None
    from sgim.algorithms import make_env_from

    env = make_env_from("gymnasium", config)
    assert list(env.outcome_spaces) == ["tip", "speed"] and set(env.context_spaces) == {"start", "tip_start", "speed_start"}


def test_im_pb_learns_on_the_pusher_and_a_checkpoint_resumes_identically(tmp_path):
    learner = sgim.make_learner("im-pb", "gym-pusher", seed=0).run(40)
    ck.save(tmp_path / "c.npz", {"learner": learner})
    straight = learner.run(30)
    resumed = ck.load(tmp_path / "c.npz")[0]["learner"].run(30)
    for k in straight.memory.names:
        np.testing.assert_array_equal(straight.memory.outcomes[k][:70], resumed.memory.outcomes[k][:70])
    scores = sgim.evaluate(straight, {k: v[:10] for k, v in sgim.load_test_goals("gym-pusher").items()})
    assert set(scores) == {"fingertip", "object"} and scores["fingertip"].error < 0.5


def test_imitation_needs_teachers():
    with pytest.raises(ConfigError, match="gym-pusher has no action or procedure teacher"):
        sgim.make_learner("sgim-pb", "gym-pusher")
    with pytest.raises(ConfigError, match="gym-reacher has no action teacher"):
        sgim.make_learner("sgim-acts", "gym-reacher")


def test_an_episode_is_as_long_as_its_compound_action(reacher):
    """No Gymnasium time limit cuts it (Reacher's is 50 steps): 10 primitives of 25 steps run whole."""
    obs = reacher.record_episode(np.zeros((10, 2)))
    assert len(obs.trace["outcomes"]["fingertip"]) == 10 * 25 + 1


def test_sgim_render_draws_a_mujoco_episode_without_opengl(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from sgim.cli import app

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    r = CliRunner().invoke(app, ["render", "--env", "gym-pusher", "--actions", "0.5,0.2,-0.3;-0.5,0.8,0.1",
                                 "--out", str(tmp_path / "p.png")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
