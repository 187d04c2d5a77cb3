"""`sgim results` against a hand computation on fixture runs; `sgim report` contains every figure it promises."""

import base64
import json
import math
import re
import shutil
import statistics

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sgim.cli import app
from sgim.config import to_toml
from sgim.report.episodes import render

ENV = "arm-pen-joysticks"
SPACES = ("hand", "pen")


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


# finals[(algorithm, seed)] = {space: final error}; the curves also hold an earlier evaluation at episode 0
FINALS = {("random", 0): {"hand": 0.30, "pen": 0.50}, ("random", 1): {"hand": 0.20, "pen": 0.70},
          ("random", 2): {"hand": 0.25, "pen": 0.40}, ("sagg-riac", 0): {"hand": 0.10, "pen": 0.35},
          ("sagg-riac", 1): {"hand": 0.12, "pen": 0.25}}
SPEED = {("random", 0): 100.0, ("random", 1): 120.0, ("random", 2): 110.0, ("sagg-riac", 0): 50.0,
         ("sagg-riac", 1): 70.0}


@pytest.fixture
def fixture_runs(tmp_path):
    for (algo, seed), finals in FINALS.items():
        run = tmp_path / algo / f"seed-{seed}"
        run.mkdir(parents=True)
        (run / "config.toml").write_text(to_toml({"run": {"env": ENV, "algorithm": algo, "seed": seed,
                                                          "episodes": 200, "eval_every": 200},
                                                  "parameters": {"explore.noise": 0.05}}))
        rows = [(0, s, 1.0) for s in SPACES] + [(200, s, finals[s]) for s in SPACES]
        pq.write_table(pa.table({"episode": [r[0] for r in rows], "space": [r[1] for r in rows],
                                 "error": [r[2] for r in rows]}), run / "metrics.parquet")
        pq.write_table(pa.table({"episode": [0], "strategy": ["s"], "teacher": [None], "task": [None]}),
                       run / "episodes.parquet")
        (run / "summary.json").write_text(json.dumps({"episodes": 200, "episodes_per_s": SPEED[(algo, seed)]}))
    (tmp_path / "random" / "seed-9").mkdir()                  # an unfinished run: config only
    (tmp_path / "random" / "seed-9" / "config.toml").write_text(
        (tmp_path / "random" / "seed-0" / "config.toml").read_text())
    return tmp_path


def test_results_table_is_mean_and_sem_over_seeds(fixture_runs):
    r = cli("results", fixture_runs)
    assert r.exit_code == 0, r.output
    assert "1 unfinished run folder(s) left out" in r.stderr
    lines = r.stdout.strip().splitlines()
    assert lines[0].split()[:5] == ["env", "algorithm", "variant", "episodes", "space"]
    for algo in ("random", "sagg-riac"):
        for space in SPACES:
            errors = [f[space] for (a, _), f in FINALS.items() if a == algo]
            mean = statistics.mean(errors)
            sem = statistics.stdev(errors) / math.sqrt(len(errors))
            speed = statistics.mean(v for (a, _), v in SPEED.items() if a == algo)
            line = next(x for x in lines if x.split()[1:2] == [algo] and x.split()[4] == space)
            assert line.split()[5:] == [str(len(errors)), f"{mean:.4f}", "+-", f"{sem:.4f}", f"{speed:.1f}"]


def test_results_json_and_csv_records(fixture_runs):
    r = cli("results", fixture_runs, "--format", "json")
    records = json.loads(r.stdout)
    assert len(records) == len(FINALS) * len(SPACES)
    assert {k for k in records[0]} >= {"env", "algorithm", "seed", "space", "episode", "error"}
    for rec in records:
        assert rec["episode"] == 200 and rec["error"] == FINALS[(rec["algorithm"], rec["seed"])][rec["space"]]
    r = cli("results", fixture_runs, "--format", "json", "--curves")
    assert len(json.loads(r.stdout)) == 2 * len(FINALS) * len(SPACES)
    r = cli("results", fixture_runs, "--format", "csv")
    head, *rows = r.stdout.strip().splitlines()
    assert head.startswith("env,algorithm,variant,seed,space,episode,error") and len(rows) == 10
    assert cli("results", fixture_runs, "--format", "xml").exit_code == 2
    r = cli("results", fixture_runs / "nothing-here")
    assert r.exit_code == 2 and "no such folder" in r.stderr


def test_results_of_real_runs(small_sweep):
    _, root, _ = small_sweep
    r = cli("results", root, "--format", "json")
    records = json.loads(r.stdout)
    assert {(x["algorithm"], x["seed"]) for x in records} == {(a, s) for a in ("random", "sagg-riac") for s in (0, 1)}
    for x in records:
        final = json.loads((root / x["run"] / "summary.json").read_text())["final_error"][x["space"]]
        assert x["error"] == final and x["episode"] == 60


def test_report_holds_every_figure(small_sweep, tmp_path):
    _, root, _ = small_sweep
    root = shutil.copytree(root, tmp_path / "runs")
    # what the lead's algorithms will add: a hierarchy in summary.json, teachers in episodes.parquet
    for seed in (0, 1):
        run = root / ENV / "sagg-riac" / f"seed-{seed}"
        summary = json.loads((run / "summary.json").read_text())
        summary["hierarchy"] = {"pen": {"hand,hand": 0.4}, "drawing": {"pen,pen": 0.7, "hand,pen": 0.2},
                                "character": {"joystick1,joystick2": 0.9}, "joystick1": {}, "joystick2": {}}
        (run / "summary.json").write_text(json.dumps(summary))
    episodes = pq.read_table(root / ENV / "sagg-riac" / "seed-0" / "episodes.parquet")
    teacher = pa.array([("pen-teacher" if i % 3 == 0 else None) for i in range(episodes.num_rows)], pa.string())
    pq.write_table(episodes.set_column(episodes.column_names.index("teacher"), "teacher", teacher),
                   root / ENV / "sagg-riac" / "seed-0" / "episodes.parquet")
    r = cli("report", root, "--goals", 1)
    assert r.exit_code == 0, r.output
    page = (root / "report" / "index.html").read_text()
    ids = re.findall(r'<figure id="([^"]+)"><img alt="[^"]*" src="data:image/png;base64,([^"]+)"', page)
    found = {fid for fid, _ in ids}
    e = "arm-pen-joysticks"
    for fid in ("curves", "strategy", "task", "teacher", "seqlen", "hierarchy"):
        assert f"fig-{fid}-{e}" in found, fid
    spaces = ("hand", "pen", "drawing", "joystick1", "joystick2", "character")
    shots = 0
    for algo in ("random", "sagg-riac"):
        for space in spaces:
            # a rendered solution, or (a tiny run may not have reached the space) the page says there is none
            shown = any(f.startswith(f"fig-solution-{e}-{algo}-solution-") and f"-{space}-" in f for f in found)
            assert shown or f"{space}: no known means for test goal" in page, (algo, space)
            shots += shown
    assert shots >= len(spaces)
    for _, data in ids:
        assert base64.b64decode(data)[:4] == b"\x89PNG"
    pngs = {p.name for p in (root / "report").glob("*.png")}
    assert len(pngs) == len(ids) == 6 + shots
    assert "Final test error" in page and "sagg-riac" in page
    assert "Left out, never asking a teacher: random." in page      # no row of grey "(no teacher)" panels


def test_report_skips_what_the_runs_do_not_record(small_sweep, tmp_path):
    from sgim.report.page import build_report

    _, root, _ = small_sweep
    root = shutil.copytree(root, tmp_path / "runs", ignore=shutil.ignore_patterns("checkpoints", "sagg-riac"))
    for run in (root / ENV / "random").iterdir():
        summary = json.loads((run / "summary.json").read_text())
        summary.pop("test_sequence_length")
        (run / "summary.json").write_text(json.dumps(summary))
    notes = []
    rep = build_report(root, notify=notes.append)
    e = "arm-pen-joysticks"
    assert set(rep.skipped) == {f"fig-{x}-{e}" for x in ("teacher", "seqlen", "hierarchy", "solutions")}
    assert rep.figures == [f"fig-curves-{e}", f"fig-strategy-{e}", f"fig-task-{e}"]
    assert any("no checkpoint" in n for n in notes)


def test_render_marks_the_goal_where_it_is(monkeypatch, tmp_path):
    """The goal is drawn where it asks things to be: a relative goal from the robot's end, the drawing's two
    ends, the place where a sound is struck."""
    import sgim.report.episodes as draw
    from sgim.envs import make_env

    marked = []
    monkeypatch.setattr(draw, "mark_goal", lambda ax, points, label="goal": marked.append(np.asarray(points, float)))
    push = make_env("mobile-push")
    actions = np.array([[0.5, 0.2], [-0.3, 0.4]])
    render(push, actions, tmp_path / "p.png", goal=("cylinder1_rel", np.array([30.0, -20.0])))
    np.testing.assert_allclose(marked[-1], [push.world.robot + [30.0, -20.0]])
    arm = make_env("arm-pen-joysticks")
    render(arm, np.zeros((1, arm.action_space.dim)), tmp_path / "a.png", goal=("drawing", np.array([0.1, 0.4, 0.2, 0.6])))
    np.testing.assert_allclose(marked[-1], [[0.1, 0.4], [0.2, 0.6]])
    sounds = make_env("arm-sounds")
    render(sounds, np.zeros((1, sounds.action_space.dim)), tmp_path / "s.png", goal=("blue_sound", np.array([60.0, -12.0])))
    np.testing.assert_allclose(marked[-1], [sounds.placement_of("blue", [60.0, -12.0])])
    assert all((tmp_path / f).stat().st_size > 0 for f in ("p.png", "a.png", "s.png"))
