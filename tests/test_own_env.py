"""The README's "Your own environment": its example, as a user would run it (a module in the current
folder named by --env module:Class), registered by name, and passing the checker."""

import re
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import sgim
from sgim.cli import app
from sgim.envs import ENVIRONMENTS, env_class, env_reference, register_env
from sgim.envs.checker import check_env

README = Path(__file__).resolve().parent.parent / "README.md"


def _example() -> str:
    text = README.read_text()
    section = text[text.index("## Your own environment"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.fixture
def myrobot(tmp_path, monkeypatch):
    (tmp_path / "myrobot.py").write_text(_example())
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("myrobot", None)
    ENVIRONMENTS.pop("slider", None)


def test_the_readme_example_runs_from_the_command_line(myrobot):
    r = CliRunner().invoke(app, ["run", "--env", "myrobot:Slider", "--algo", "im-pb", "--episodes", "150",
                                 "--eval-every", "50", "--out", "runs/slider", "--quiet", "--set", "env.gain=0.5"])
    assert r.exit_code == 0, r.output
    folder = myrobot / "runs" / "slider"
    assert (folder / "summary.json").is_file() and (folder / "episodes.parquet").is_file()
    assert "env.gain = 0.5" in (folder / "config.toml").read_text().replace('"env.gain"', "env.gain")
    again = CliRunner().invoke(app, ["run", "--env", "myrobot:Slider", "--algo", "im-pb", "--episodes", "150",
                                     "--eval-every", "50", "--out", "runs/slider", "--quiet", "--set", "env.gain=0.5",
                                     "--resume"])
    assert again.exit_code == 0 and "already finished" in again.output


def test_the_example_registers_and_passes_the_checker(myrobot):
    import myrobot as module

    assert env_class("slider") is module.Slider and ENVIRONMENTS["slider"] is module.Slider
    assert env_reference(module.Slider) == "myrobot:Slider"          # what another process imports
    check_env(module.Slider())
    learner = sgim.make_learner("sagg-riac", "slider", seed=0).run(100)
    assert learner.memory.n == 100


def test_register_env_refuses_a_taken_name_and_a_non_environment():
    with pytest.raises(ValueError, match="'arm-pen-joysticks' is taken"):
        @register_env(name="arm-pen-joysticks")
        class Other(ENVIRONMENTS["simple-arm"]):
            pass
    with pytest.raises(TypeError, match="expects an Environment subclass"):
        register_env(dict)


@pytest.mark.parametrize("name, message", [
    ("no-such-robot", "unknown environment 'no-such-robot'"),
    ("no_such_module:Robot", "cannot import environment 'no_such_module:Robot'"),
    ("sgim.config:ConfigError", "is not an sgim Environment subclass"),
])
def test_an_unknown_environment_is_one_line(name, message):
    r = CliRunner().invoke(app, ["run", "--env", name, "--algo", "random", "--episodes", "5", "--out", "x"])
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output


def test_non_default_parameters_are_scored_on_goals_generated_for_them():
    """A shorter arm is not scored on the default arm's goals: goals_for generates them with the scripted solver
    for these parameters (reproducibly, cached), and every one is within the shorter reach."""
    from sgim.envs import make_env
    from sgim.evaluation import goals_for, load

    short = make_env("arm-pen-joysticks", lengths=[0.35, 0.3, 0.25])
    goals = goals_for(short, n=20)
    shipped = load("arm-pen-joysticks")
    assert set(goals) == set(shipped) and goals["hand"].shape == (20, 2)
    assert np.linalg.norm(goals["hand"], axis=1).max() <= 0.9 + 1e-9 < np.linalg.norm(shipped["hand"], axis=1).max()
    assert all(np.array_equal(goals[k], goals_for(make_env("arm-pen-joysticks", lengths=[0.35, 0.3, 0.25]), n=20)[k])
               for k in goals)
    default = goals_for(make_env("arm-pen-joysticks"))
    assert all(np.array_equal(default[k], shipped[k]) for k in shipped)
