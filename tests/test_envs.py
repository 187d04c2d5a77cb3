"""Every registered environment against the contract (sgim.envs.checker), its parameters (declared,
validated, named in errors, settable from the command line) and its drawing; the checker against broken
environments."""

import json
import typing

import numpy as np
import pytest
from matplotlib.image import imread

from sgim.algorithms import make_env_from, resolve_config
from sgim.config import ConfigError, toml_literal
from sgim.envs import ENVIRONMENTS, make_env
from sgim.envs.base import Environment, Observation
from sgim.envs.checker import CHECKS, EnvCheckError, check_env
from sgim.report.episodes import render
from sgim.spaces import ActionSpace, OutcomeSpace

from toy_env import Chain, Registers, TaughtRegisters

NAMES = list(ENVIRONMENTS)
TOYS = [Registers, TaughtRegisters, Chain]


@pytest.mark.parametrize("cls", [ENVIRONMENTS[n] for n in NAMES] + TOYS, ids=NAMES + [t.__name__ for t in TOYS])
def test_contract(cls):
    check_env(cls())


@pytest.mark.parametrize("name", NAMES)
def test_every_parameter_is_declared_with_a_meaning(name):
    cls = ENVIRONMENTS[name]
    table = cls.parameter_table()
    assert set(cls.PARAMETERS) == set(table), "PARAMETERS and __init__'s signature name the same parameters"
    assert all(p.doc for p in table.values()), [k for k, p in table.items() if not p.doc]
    params = cls().parameters()
    assert list(params) == list(table) and params == cls.default_parameters()
    assert json.loads(json.dumps(params)) == params                       # plain values: config.toml, checkpoints
    assert all(type(v) in (int, float, str, bool, list, dict, type(None)) for v in params.values())


@pytest.mark.parametrize("name", NAMES)
def test_a_value_of_the_wrong_type_names_the_key(name):
    for key, p in ENVIRONMENTS[name].parameter_table().items():
        with pytest.raises(ConfigError, match=f"env.{key}"):
            make_env(name, **{key: "not a number" if p.hint is not str else 5})
        if typing.get_origin(p.hint) is tuple and ... not in typing.get_args(p.hint):
            with pytest.raises(ConfigError, match=f"env.{key}: expected a list of {len(p.default)}"):
                make_env(name, **{key: p.default + p.default[:1]})


BAD = [
    ("arm-pen-joysticks", "grab_radius", 0.0), ("arm-pen-joysticks", "steps", 1),
    ("arm-pen-joysticks", "steps", 1_000_000_000), ("arm-pen-joysticks", "lengths", [-0.4, -0.35, -0.25]),
    ("arm-pen-joysticks", "lengths", [0.0, 0.0, 0.0]), ("arm-pen-joysticks", "pen", [1e308, 1e308]),
    ("arm-pen-joysticks", "pen", [float("inf"), 0.0]), ("arm-pen-joysticks", "paper", [0.3, 0.75, -0.3, 0.35]),
    ("arm-pen-joysticks", "joystick1", [-2.0, 0.3]), ("arm-pen-joysticks", "joystick_range", -0.1),
    ("arm-sounds", "grab_radius", 0.0), ("arm-sounds", "steps", 1), ("arm-sounds", "lengths", [0.4, -0.1, 0.2]),
    ("arm-sounds", "board", [0.5, 0.4, -0.5, 0.8]), ("arm-sounds", "board", [-0.9, 0.4, 0.9, 0.8]),
    ("arm-sounds", "blue", [0.0, 0.6]), ("arm-sounds", "blue", [2.0, 0.0]), ("arm-sounds", "green", [-0.55, 0.15]),
    ("arm-sounds", "green_pitch", [84.0, 72.0]), ("arm-sounds", "blue_pitch", [48.0, 200.0]),
    ("arm-sounds", "intensity", [-24.0, 3.0]), ("arm-sounds", "note_duration", 0.0),
    ("arm-sounds", "note_duration", float("nan")),
    ("mobile-push", "width", 0.0), ("mobile-push", "cylinders", 0), ("mobile-push", "cylinders", 1.5),
    ("mobile-push", "cylinders", 1000), ("mobile-push", "obstacles", -1), ("mobile-push", "speed", -1.0),
    ("mobile-push", "cylinder_radius", [22.0, 10.0]), ("mobile-push", "obstacle_radius", [0.0, 5.0]),
    ("mobile-push", "elasticity", 1.5), ("mobile-push", "damping", -0.1), ("mobile-push", "duration", 0.63),
    ("mobile-push", "substeps", 0), ("mobile-push", "reset_every", 0), ("mobile-push", "button", [10.0, 10.0]),
    ("mobile-push", "robot_start", [1.0, float("nan")]), ("mobile-push", "tolerance", -1.0),
    ("mobile-push", "motor_force", 0.0),
    ("simple-arm", "noise", -0.1), ("simple-arm", "length_ratio", 0.5), ("simple-arm", "max_angle", 2.0),
    ("simple-arm", "max_angle", 0.0),
]


@pytest.mark.parametrize("name, key, value", BAD, ids=[f"{n}-{k}-{v}" for n, k, v in BAD])
def test_a_value_out_of_range_names_the_key(name, key, value):
    with pytest.raises(ConfigError, match=f"env.{key}[ :[]") as e:
        make_env(name, **{key: value})
    assert "\n" not in str(e.value)


def test_a_crowded_world_is_a_configuration_error():
    with pytest.raises(ConfigError, match="env.cylinders.*cannot place"):
        make_env("mobile-push", cylinders=16, obstacles=16, width=100.0, height=100.0,
                 robot_start=[50.0, 50.0], button=[70.0, 70.0])


@pytest.mark.parametrize("name", NAMES)
def test_parameters_set_from_the_command_line_reach_the_env(name):
    defaults = ENVIRONMENTS[name].default_parameters()
    key, value = next((k, v) for k, v in defaults.items() if isinstance(v, float))
    text = {k: "none" if v is None else toml_literal(v) for k, v in defaults.items()}   # as --set would give them
    text[key] = repr(value * 1.01)
    config = resolve_config(name, "random", {f"env.{k}": v for k, v in text.items()})
    env = make_env_from(name, config)
    assert env.parameters()[key] == pytest.approx(value * 1.01)
    assert {k: v for k, v in env.parameters().items() if k != key} == {k: v for k, v in defaults.items() if k != key}


def test_unknown_parameter_is_named():
    with pytest.raises(ConfigError, match="unknown parameter 'env.radius' of arm-pen-joysticks"):
        make_env("arm-pen-joysticks", radius=0.1)


@pytest.mark.parametrize("name", NAMES)
def test_an_episode_is_drawn(name, tmp_path):
    env = make_env(name)
    rng = np.random.default_rng(0)
    space = list(env.outcome_spaces)[-1]
    try:
        actions = env.demonstrate(space, rng)
    except NotImplementedError:             # no scripted solver (Gymnasium): random primitives
        actions = env.action_space.sample(rng, 3)
    path = render(env, actions, tmp_path / "ep.png", goal=(space, env.outcome_spaces[space].sample(rng)))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(path)
    assert image.shape[0] > 300 and image.shape[1] > 300 and image[..., :3].std() > 0.05   # not blank


def test_an_environment_without_a_renderer_gets_its_outcomes_drawn(tmp_path):
    env = Registers()
    path = render(env, np.array([[0.2, 0.9], [0.8, 0.1]]), tmp_path / "toy.png", goal=("t", np.array([0.5, 0.5])))
    assert imread(path)[..., :3].std() > 0.05


# --------------------------------------------------------------- the checker
class _Counter(Environment):
    """A correct little environment the broken ones below change in one way each: one register x in [0, 1]
    written by a primitive (v,), observed with noise drawn from np_random."""

    name = "counter"

    def __init__(self, noise: float = 0.01) -> None:
        super().__init__()
        self.noise = noise
        self.action_space = ActionSpace([0.0], [1.0])
        self.outcome_spaces = {"x": OutcomeSpace([-1.0], [2.0], name="x")}
        self.reset()

    def reset(self, seed=None):
        super().reset(seed=seed)
        self.x = np.zeros(1)
        return {}

    def execute(self, actions, record=False):
        for (v,) in self.action_space.check_compound(actions):
            self.x = np.array([v])
        self.x = self.x + self.noise * self.np_random.standard_normal(1)
        return self.observe()

    def observe(self):
        return Observation({"x": self.x.copy()}, {"x": self.changed(self.x, np.zeros(1))})


class _GlobalRandom(_Counter):
    def execute(self, actions, record=False):
        obs = super().execute(actions)
        self.x = self.x + np.random.random(1) * 0.01
        return self.observe() if obs else obs


class _IgnoresSeed(_Counter):
    def reset(self, seed=None):
        return super().reset(seed=None if seed is None else 0)


class _ForgetsItsWorld(_Counter):
    """A world that persists across resets, missing from get_state."""

    def reset(self, seed=None):
        super().reset(seed=seed)
        self.drift = getattr(self, "drift", 0.0) + 0.01 if seed is None else 0.0
        return {}

    def observe(self):
        y = self.x + self.drift
        return Observation({"x": y}, {"x": self.changed(y, np.zeros(1))})


class _DemoMoves(_Counter):
    def demonstrate(self, space, rng):
        self.x = np.array([0.5])
        return np.array([[0.5]])


class _ForgetfulSteps(_Counter):
    """Each execute starts from 0 again: one primitive at a time does not end where the compound action does."""

    def __init__(self) -> None:
        super().__init__(noise=0.0)

    def execute(self, actions, record=False):
        a = self.action_space.check_compound(actions)
        self.x = np.array([a[:, 0].sum()]) / len(a)
        return self.observe()


class _AcceptsAnything(_Counter):
    def execute(self, actions, record=False):
        for v in np.reshape(actions, -1):
            self.x = np.array([v])
        self.x = self.x + self.noise * self.np_random.standard_normal(1)
        return self.observe()


@pytest.mark.parametrize("cls, check", [
    (_GlobalRandom, "same_seed_same_trajectory"), (_IgnoresSeed, "different_seeds_differ"),
    (_ForgetsItsWorld, "state_round_trip"), (_DemoMoves, "demonstrate_leaves_state"),
    (_ForgetfulSteps, "step_by_step_equals_compound"), (_AcceptsAnything, "bad_actions_rejected"),
])
def test_the_checker_names_the_broken_promise(cls, check):
    check_env(_Counter())                       # the unbroken one passes
    with pytest.raises(EnvCheckError, match=f"^{check}: .*likely cause"):
        check_env(cls())
    assert check in [c.__name__ for c in CHECKS]
