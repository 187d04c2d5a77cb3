"""The command line end to end: a small run, its folder, determinism (bad input: tests/test_bad_input.py)."""

import json
import subprocess
import sys

import pyarrow.parquet as pq
import pytest

ENV = "arm-pen-joysticks"


def sgim(*args, cwd=None):
    """``python -m sgim`` in a fresh process (the entry point end to end)."""
    return subprocess.run([sys.executable, "-m", "sgim", *map(str, args)], capture_output=True, text=True, cwd=cwd)


class _Done:
    def __init__(self, r):
        self.returncode, self.stdout, self.stderr = r.exit_code, r.stdout, r.stderr


def here(*args):
    """The CLI in this process (no interpreter start-up), with ``sgim``'s result attributes."""
    from typer.testing import CliRunner

    from sgim.cli import app

    return _Done(CliRunner().invoke(app, [str(a) for a in args]))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "a"
    r = sgim("run", "--env", ENV, "--algo", "sagg-riac", "--episodes", 120, "--eval-every", 50, "--seed", 3,
             "--out", out)
    assert r.returncode == 0, r.stderr
    return out, r


def test_run_writes_the_folder(small_run):
    out, r = small_run
    assert {p.name for p in out.iterdir()} >= {"config.toml", "episodes.parquet", "metrics.parquet",
                                               "summary.json", "learning_curves.png", "checkpoints"}
    assert "results:" in r.stdout
    episodes = pq.read_table(out / "episodes.parquet")
    assert episodes.column_names == ["episode", "strategy", "teacher", "task", "goal", "reached", "n_primitives",
                                     "competence", "procedure", "subgoals"]
    assert episodes.num_rows == 120
    row = episodes.slice(5, 1).to_pylist()[0]
    assert row["teacher"] is None and row["strategy"] == "action_exploration"
    assert len(row["goal"]) == len(row["reached"]) == {"drawing": 4}.get(row["task"], 2)
    metrics = pq.read_table(out / "metrics.parquet")
    assert metrics.column_names == ["episode", "space", "error", "error_std", "error_raw", "n_primitives",
                                    "procedure_share"]
    assert sorted(set(metrics.column("episode").to_pylist())) == [0, 50, 100, 120]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 120 and summary["algorithm"] == "sagg-riac" and summary["episodes_per_s"] > 0
    assert 0 < summary["train_cpu_s"] < 10 * summary["wall_time_s"]   # the CPU of training is recorded
    assert set(summary["final_error"]) == {"hand", "pen", "drawing", "joystick1", "joystick2", "character"}
    assert (out / "learning_curves.png").read_bytes()[:4] == b"\x89PNG"


def test_same_command_twice_gives_identical_metrics(small_run, tmp_path):
    out, _ = small_run
    again = tmp_path / "b"
    r = here("run", "--env", ENV, "--algo", "sagg-riac", "--episodes", 120, "--eval-every", 50, "--seed", 3,
             "--out", again)
    assert r.returncode == 0, r.stderr
    assert pq.read_table(out / "metrics.parquet").equals(pq.read_table(again / "metrics.parquet"))
    assert pq.read_table(out / "episodes.parquet").equals(pq.read_table(again / "episodes.parquet"))


def test_im_pb_run_logs_procedures_and_hierarchy(tmp_path):
    out = tmp_path / "i"
    r = here("run", "--env", ENV, "--algo", "im-pb", "--episodes", 150, "--eval-every", 150, "--out", out)
    assert r.returncode == 0, r.stderr
    ep = pq.read_table(out / "episodes.parquet").to_pylist()
    with_proc = [e for e in ep if e["procedure"] is not None]
    assert with_proc and all(e["strategy"] == "procedure_babbling" for e in with_proc)
    e = with_proc[0]
    assert len(e["procedure"]) == len(e["subgoals"]) == 2 and e["n_primitives"] >= 2
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["strategy_share"]["drawing"]) == {"action_exploration", "procedure_babbling"}
    assert set(summary["test_sequence_length"]) == set(summary["final_error"])
    assert "hierarchy" in summary
    for name in ("strategies.png", "hierarchy.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"


def test_sgim_pb_run_logs_teachers(tmp_path):
    out = tmp_path / "s"
    few = [a for n in ("hand", "pen", "joystick", "drawing", "character") for a in ("--set", f"teacher.{n}_teacher.demos=20")]
    r = here("run", "--env", ENV, "--algo", "sgim-pb", "--episodes", 150, "--eval-every", 150, "--out", out, *few)
    assert r.returncode == 0, r.stderr
    ep = pq.read_table(out / "episodes.parquet")
    teachers = set(ep.column("teacher").drop_null().to_pylist())
    assert teachers and teachers <= {"hand_teacher", "pen_teacher", "joystick_teacher", "drawing_teacher",
                                     "character_teacher"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["demonstrations_requested"] == ep.column("teacher").drop_null().length()
    assert summary["teacher_share"] and set(summary["teacher_share"]) <= set(summary["final_error"])
    assert (out / "teachers.png").read_bytes()[:4] == b"\x89PNG"


def test_random_run(tmp_path):
    r = here("run", "--env", ENV, "--algo", "random", "--episodes", 40, "--eval-every", 40, "--out", tmp_path / "r")
    assert r.returncode == 0, r.stderr
    ep = pq.read_table(tmp_path / "r" / "episodes.parquet")
    assert ep.column("task").null_count == 40 and ep.column("goal").null_count == 40


def test_existing_results_are_never_overwritten(small_run):
    out, _ = small_run
    before = (out / "summary.json").read_bytes()
    r = here("run", "--env", ENV, "--algo", "random", "--episodes", 10, "--out", out)
    assert r.returncode == 2 and "exists and is not empty" in r.stderr
    assert (out / "summary.json").read_bytes() == before


def test_listings():
    r = sgim("envs")
    assert r.returncode == 0 and r.stdout.startswith("arm-pen-joysticks")
    r = here("algos")
    assert r.returncode == 0 and "sagg-riac" in r.stdout and "random" in r.stdout
    r = here("params")
    assert r.returncode == 0 and "interest.split_threshold" in r.stdout and "env.grab_radius" in r.stdout


def test_render_a_trained_learners_means(small_run, tmp_path):
    out, _ = small_run
    r = here("render", "--run", out, "--goal-space", "hand", "--goal", "0.2,0.5", "--out", tmp_path / "h.png")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "h.png").read_bytes()[:4] == b"\x89PNG"
    for args, message in ((["--goal-space", "ink", "--goal", "1,2"], "unknown outcome space 'ink'"),
                          (["--goal-space", "hand", "--goal", "1"], "'hand' has 2 coordinates, got 1"),
                          (["--goal-space", "hand", "--goal", "a,b"], "--goal: expected 2 numbers")):
        r = here("render", "--run", out, *args, "--out", tmp_path / "x.png")
        assert r.returncode == 2 and message in r.stderr, r.stderr
    r = here("render", "--run", tmp_path, "--goal-space", "hand", "--goal", "0,0", "--out", tmp_path / "x.png")
    assert r.returncode == 2 and "no checkpoint" in r.stderr


def test_render_demo(tmp_path):
    r = here("render", "--env", ENV, "--demo", "drawing", "--out", tmp_path / "d.png")
    assert r.returncode == 0 and (tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"
    r = here("render", "--env", ENV, "--actions", "0,0,0", "--out", tmp_path / "e.png")
    assert r.returncode == 2 and "shape" in r.stderr
