"""The README's "Your own environment": its example, as a user would run it (a module in the current
folder named by --env module:Class), registered by name, and passing the checker."""

import json
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import sgim
from sgim.cli import app
from sgim.envs import ENVIRONMENTS, env_class, env_reference, make_env, register_env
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


# ------------------------------------------------------------------ run folders and sweeps
def test_a_run_records_the_goals_it_is_scored_on_and_takes_given_ones(tmp_path):
    from sgim.config import ConfigError
    from sgim.evaluation import test_goals
    from sgim.experiments.run import RunFolderError, run_experiment

    mine = {"hand": np.array([[0.5, 0.2], [0.3, -0.4], [0.6, 0.0]])}
    out = tmp_path / "run"
    result = run_experiment("simple-arm", "sagg-riac", 60, out, eval_every=30, checkpoint_every=20, test_goals=mine)
    assert set(result.summary["final_error"]) == {"hand"}
    assert result.summary["test_goals"]["goals"] == {"hand": 3}
    np.testing.assert_array_equal(test_goals.read(out / "test_goals.npz", make_env("simple-arm"))["hand"], mine["hand"])
    spaces = json.loads((out / "spaces.json").read_text())
    assert spaces["outcome_spaces"]["hand"]["low"] == [-0.5, -1.0]
    other = {"hand": mine["hand"] + 0.1}
    with pytest.raises(RunFolderError, match="was scored on other test goals"):
        run_experiment("simple-arm", "sagg-riac", 60, out, eval_every=30, checkpoint_every=20, resume=True,
                       test_goals=other)
    for bad, message in (({"pen": mine["hand"]}, "simple-arm has no outcome space 'pen'"),
                         ({"hand": np.zeros((2, 3))}, "'hand' must be an (n, 2) array"),
                         ({"hand": np.array([[np.nan, 0.0]])}, "non-finite goal")):
        with pytest.raises(ConfigError, match=re.escape(message)):
            run_experiment("simple-arm", "sagg-riac", 60, tmp_path / "x", test_goals=bad)
        assert not (tmp_path / "x").exists()


def test_sgim_run_takes_a_goals_file(tmp_path):
    from sgim.evaluation import test_goals

    test_goals.save(tmp_path / "g.npz", {"hand": np.array([[0.5, 0.2], [0.4, 0.4]])})
    r = CliRunner().invoke(app, ["run", "--env", "simple-arm", "--algo", "sagg-riac", "--episodes", "40",
                                 "--eval-every", "40", "--goals", str(tmp_path / "g.npz"), "--out", str(tmp_path / "o"),
                                 "--quiet"])
    assert r.exit_code == 0, r.output
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    r = CliRunner().invoke(app, ["run", "--env", "simple-arm", "--algo", "sagg-riac", "--episodes", "40",
                                 "--goals", str(tmp_path / "bad.npz"), "--out", str(tmp_path / "p")])
    assert r.exit_code == 2 and "not a .npz of goal arrays" in r.output and not (tmp_path / "p").exists()


def test_run_experiment_takes_an_environment_object(tmp_path):
    import tomllib

    from sgim.experiments.run import run_experiment

    env = make_env("simple-arm", noise=0.0)
    result = run_experiment(env, "sagg-riac", 40, tmp_path / "o", eval_every=40)
    config = tomllib.loads((tmp_path / "o" / "config.toml").read_text())
    assert config["overrides"] == {"env.noise": 0.0} and config["run"]["env"] == "simple-arm"
    assert result.summary["final_error"]["hand"] < 1.0


def test_a_user_environment_through_a_sweep_killed_resumed_and_reported(tmp_path):
    """toy_env.Registers, defined in a test module and registered here: sgim sweep --jobs 2 (its workers import
    the module by its reference), killed by SIGKILL after its first checkpoints, the same sweep run again
    resumes and ends with the files of runs never interrupted; sgim report draws it."""
    import signal
    import subprocess
    import time

    import toy_env
    from sgim.experiments.run import run_experiment

    register_env(toy_env.Registers)
    assert env_reference(toy_env.Registers) == "toy_env:Registers"
    sweep = tmp_path / "s.toml"
    sweep.write_text('[sweep]\nenvs = ["toy-registers"]\nalgorithms = ["sagg-riac", "im-pb"]\nseeds = [0]\n'
                     'episodes = 1500\neval_every = 500\ncheckpoint_every = 100\nout = "runs"\n')
    tests = str(Path(__file__).resolve().parent)
    script = ("import sys; sys.path.insert(0, sys.argv[1]); import toy_env; from sgim.envs import register_env; "
              "register_env(toy_env.Registers); from sgim.cli import app; app(sys.argv[2:])")
    proc = subprocess.Popen([sys.executable, "-c", script, tests, "sweep", str(sweep), "--jobs", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 60
    while not list((tmp_path / "runs").rglob("ckpt-*.npz")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(10)
    assert list((tmp_path / "runs").rglob("ckpt-*.npz")), proc.stderr.read().decode()
    r = CliRunner().invoke(app, ["sweep", str(sweep), "--jobs", "2"])
    assert r.exit_code == 0 and "resumed from episode" in r.output, r.output
    for algo in ("sagg-riac", "im-pb"):
        straight = run_experiment("toy-registers", algo, 1500, tmp_path / "straight" / algo, eval_every=500,
                                  checkpoint_every=100)
        folder = tmp_path / "runs" / "toy-registers" / algo / "seed-0"
        for name in ("episodes.parquet", "metrics.parquet"):
            assert (folder / name).read_bytes() == (straight.out / name).read_bytes(), (algo, name)
    r = CliRunner().invoke(app, ["report", str(tmp_path / "runs")])
    assert r.exit_code == 0, r.output
    page = (tmp_path / "runs" / "report" / "index.html").read_text()
    assert "toy-registers" in page and "fig-solution-" in page


def test_an_installed_package_declares_its_environment_by_an_entry_point(tmp_path):
    """A package installed with ``[project.entry-points."sgim.envs"] slider = "myrobot:Slider"`` (its dist-info
    on the path, as pip leaves it): a fresh process lists it, runs it by name, and the run folder names it
    by that name alone (another process finds it the same way)."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "myrobot.py").write_text(_example())
    info = site / "myrobot-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: myrobot\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[sgim.envs]\nslider = myrobot:Slider\nbroken = nowhere:Thing\n")
    env = {**os.environ, "PYTHONPATH": str(site)}
    sgim_cli = [sys.executable, "-m", "sgim"]
    import subprocess

    listed = subprocess.run([*sgim_cli, "envs"], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert listed.returncode == 0 and "slider" in listed.stdout, listed.stdout + listed.stderr
    assert re.search(r"broken +\(installed, but not usable: cannot import", listed.stdout), listed.stdout
    out = tmp_path / "run"
    ran = subprocess.run([*sgim_cli, "run", "--env", "slider", "--algo", "sagg-riac", "--episodes", "60",
                          "--eval-every", "30", "--out", str(out), "--quiet"], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=300)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    config = (out / "config.toml").read_text()
    assert re.search(r'env = "slider"', config) and "env_class" not in config, config
    assert json.loads((out / "summary.json").read_text())["env"] == "slider"


def test_a_user_environment_on_a_dask_cluster_of_worker_processes(tmp_path):
    """A sweep over ``toy_env:Registers`` (a module on the path, named by reference) submitted to a local Dask
    cluster whose worker is another process: the worker imports the module and writes the files of the same
    run made here."""
    distributed = pytest.importorskip("distributed")
    from sgim.experiments.run import run_experiment

    sweep = tmp_path / "s.toml"
    sweep.write_text('[sweep]\nenvs = ["toy_env:Registers"]\nalgorithms = ["sagg-riac"]\nseeds = [0]\n'
                     'episodes = 200\neval_every = 100\nout = "runs"\n')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        r = CliRunner().invoke(app, ["sweep", str(sweep), "--out", str(tmp_path / "runs"),
                                     "--cluster", cluster.scheduler_address])
    assert r.exit_code == 0, r.output
    folders = [p.parent for p in (tmp_path / "runs").rglob("summary.json")]
    assert len(folders) == 1, folders
    straight = run_experiment("toy_env:Registers", "sagg-riac", 200, tmp_path / "straight", eval_every=100)
    for name in ("episodes.parquet", "metrics.parquet"):
        assert (folders[0] / name).read_bytes() == (straight.out / name).read_bytes(), name



@pytest.mark.parametrize("algo", ["sagg-riac", "im-pb", "chime"])
@pytest.mark.parametrize("mode, phrase", [
    ("shape", "outcome 'x' has shape (2,), its space declares (1,)"),
    ("missing", "the observation has no outcome 'lamp' (it has x)"),
    ("none", "observe() or execute() returned None, not an Observation"),
])
def test_an_environment_that_returns_what_it_did_not_declare_is_named(algo, mode, phrase):
    """A user's environment whose observations break its declaration fails with one EnvOutputError naming
    the environment and what is wrong, not with numpy's error from inside the learner."""
    from sgim.envs import Environment, Observation
    from sgim.envs.checker import EnvOutputError
    from sgim.spaces import ActionSpace, OutcomeSpace

    class Broken(Environment):
        name = "broken"
        description = "observations that break the declaration"
        PARAMETERS = {}

        def __init__(self) -> None:
            super().__init__()
            self.action_space = ActionSpace([-1.0], [1.0])
            self.outcome_spaces = {"x": OutcomeSpace([-2.0], [2.0], name="x"),
                                   "lamp": OutcomeSpace([0.0], [1.0], name="lamp")}
            self.x = 0.0

        def parameters(self):
            return {}

        def reset(self, seed=None):
            super().reset(seed=seed)
            self.x = 0.0
            return {}

        def execute(self, actions, record=False):
            for (v,) in self.action_space.check_compound(actions):
                self.x = float(np.clip(self.x + 0.3 * v, -2.0, 2.0))
            return self.observe()

        def observe(self):
            if mode == "none":
                return None
            out = {"x": np.array([self.x, 0.0] if mode == "shape" else [self.x]), "lamp": np.array([float(self.x > .5)])}
            if mode == "missing":
                del out["lamp"]
            return Observation(out, {k: True for k in out})

    with pytest.raises(EnvOutputError) as e:
        sgim.make_learner(algo, Broken(), seed=0).run(30)
    assert str(e.value) == f"broken: {phrase}" or str(e.value).startswith(f"broken: {phrase}")
