"""Bad input and faults (issue 13): nothing lost, nothing mixed, one line naming the problem, exit 2, no traceback.

The table runs the CLI in this process (``CliRunner``) on tiny runs of simple-arm; each case states the
command, the exit code, a phrase of the message and, for a refusal, that nothing under the case's folder
changed.  Concurrency, kills, hangs, full disks and read-only folders are separate tests with bounded
timeouts; network cases talk only to 127.0.0.1.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sgim import make_learner
from sgim.cli import app
from sgim.config import ConfigError
from sgim.experiments.folder import LOCK, folder_lock
from sgim.experiments.run import run_experiment
from sgim.files import DamagedFileError, write_json
from sgim.store import checkpoint as ck
from sgim.store.results import is_finished
from test_checkpoint import assert_same_run

ENV = "simple-arm"
TINY = {"episodes": 30, "eval_every": 30, "checkpoint_every": 10}
RUN = ["run", "--env", ENV, "--algo", "sagg-riac", "--quiet", "--seed", "0",
       *[x for k, v in TINY.items() for x in (f"--{k.replace('_', '-')}", str(v))]]


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def one_line(r, code: int, phrase: str) -> str:
    """Assert exit ``code`` with one stderr line holding ``phrase`` (for code 0: no error line) and no traceback."""
    assert r.exit_code == code, (r.exit_code, r.output, r.exception)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    lines = r.stderr.strip().splitlines()
    if code:
        assert len(lines) == 1 and lines[0].startswith("error: ") and phrase in lines[0], r.stderr
    else:
        assert phrase in r.output, r.output
    return r.stderr


def snapshot(folder: Path) -> list:
    """Every entry under ``folder`` (not following symlinks) with its size and modification time (for a run
    folder's lock file, only that it exists: it records the pid of its last holder)."""
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in sorted(dirnames + filenames):
            p = Path(dirpath) / name
            st = p.lstat()
            out.append((str(p.relative_to(folder)),) + ((st.st_size, st.st_mtime_ns) if name != LOCK else ()))
    return sorted(out)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished tiny run (30 episodes, checkpoints at 20 and 30 kept)."""
    out = tmp_path_factory.mktemp("finished") / "run"
    run_experiment(ENV, "sagg-riac", out=out, seed=0, **TINY)
    return out


@pytest.fixture(scope="module")
def other_seed(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("other") / "run"
    run_experiment(ENV, "sagg-riac", out=out, seed=1, **TINY)
    return out


def unfinished(finished: Path, dst: Path, keep_newest: bool = True) -> Path:
    """A copy of ``finished`` as if killed after its last checkpoint (only config.toml and checkpoints)."""
    shutil.copytree(finished, dst, ignore=shutil.ignore_patterns("*.parquet", "*.json", "*.png"))
    if not keep_newest:
        (dst / "checkpoints" / "ckpt-000000030.npz").unlink()
    return dst


# ------------------------------------------------------------------ the table
def _file(rel: str, data: bytes = b"mine"):
    def make(tmp: Path) -> None:
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp / rel).write_bytes(data)
    return make


def _files(contents: dict):
    def make(tmp: Path) -> None:
        for rel, data in contents.items():
            _file(rel, data)(tmp)
    return make


def _npy(rel: str):
    def make(tmp: Path) -> None:
        np.save(tmp / rel, np.zeros((1, 2)))
    return make


def _symlink(rel: str, target: str):
    def make(tmp: Path) -> None:
        os.symlink(tmp / target, tmp / rel)
    return make


def _folder(rel: str):
    def make(tmp: Path) -> None:
        (tmp / rel).mkdir(parents=True)
    return make


SPACES = "x" * 300
CASES = [
    # (9) sizes with no bound, (18) usage errors: one line naming the option, nothing written
    ("episodes-huge", None, [*RUN, "--episodes", 10 ** 23, "--out", "{tmp}/o"], 2, "episodes must be in [1, 100000000]"),
    ("episodes-evals", None, [*RUN, "--episodes", 10 ** 12, "--eval-every", 1, "--out", "{tmp}/o"], 2,
     "episodes must be in [1, 100000000]"),
    ("eval-every-0", None, [*RUN, "--eval-every", 0, "--out", "{tmp}/o"], 2, "eval_every must be in"),
    ("seed-negative", None, [*RUN, "--seed", -1, "--out", "{tmp}/o"], 2, "seed must be in"),
    ("candidate-cuts", None, [*RUN, "--set", "interest.candidate_cuts=1000000000", "--out", "{tmp}/o"], 2,
     "interest.candidate_cuts must be in [1, 1000]"),
    ("max-primitives", None, [*RUN, "--set", "explore.max_primitives=1000000000", "--out", "{tmp}/o"], 2,
     "explore.max_primitives must be in [1, 100]"),
    ("int-beyond-64-bits", None, [*RUN, "--set", f"interest.window={10 ** 30}", "--out", "{tmp}/o"], 2,
     "interest.window: expected an integer of at most 64 bits"),
    ("episodes-nan", None, [*RUN, "--episodes", "nan", "--out", "{tmp}/o"], 2, "'--episodes'"),
    ("episodes-fraction", None, [*RUN, "--episodes", "50.5", "--out", "{tmp}/o"], 2, "'--episodes'"),
    ("episodes-empty", None, [*RUN, "--episodes", "", "--out", "{tmp}/o"], 2, "'--episodes'"),
    ("episodes-5000-digits", None, [*RUN, "--episodes", "9" * 5000, "--out", "{tmp}/o"], 2, "'--episodes'"),
    ("seed-float", None, [*RUN, "--seed", "1e3", "--out", "{tmp}/o"], 2, "'--seed'"),
    ("out-missing", None, RUN, 2, "missing option --out"),
    ("unknown-command", None, ["bogus"], 2, "No such command 'bogus'"),
    ("unknown-option", None, [*RUN, "--bogus", "--out", "{tmp}/o"], 2, "No such option: --bogus"),
    # already handled before issue 13
    ("unknown-env", None, ["run", "--env", "nope", "--algo", "sagg-riac", "--out", "{tmp}/o"], 2,
     "unknown environment 'nope'; choose one of: arm-pen-joysticks"),
    ("unknown-algo", None, ["run", "--env", ENV, "--algo", "nope", "--out", "{tmp}/o"], 2,
     "unknown algorithm 'nope'; choose one of: random, sagg-riac"),
    ("unknown-key", None, [*RUN, "--set", "bogus.key=1", "--out", "{tmp}/o"], 2, "unknown parameter 'bogus.key'"),
    ("not-a-float", None, [*RUN, "--set", "explore.noise=loud", "--out", "{tmp}/o"], 2, "explore.noise: expected a float"),
    ("out-of-range", None, [*RUN, "--set", "explore.noise=-1", "--out", "{tmp}/o"], 2, "explore.noise must be >= 0"),
    ("env-out-of-range", None, ["run", "--env", "arm-pen-joysticks", "--algo", "sagg-riac", "--set", "env.grab_radius=0",
                                "--out", "{tmp}/o"], 2, "env.grab_radius must be in"),
    ("set-no-equals", None, [*RUN, "--set", "explore.noise", "--out", "{tmp}/o"], 2, "--set expects key=value"),
    # (9, 16, 19, 20) environment parameters: declared ranges, construction errors naming the key
    ("env-steps-huge", None, ["run", "--env", "arm-pen-joysticks", "--algo", "random", "--set", "env.steps=1000000000",
                              "--out", "{tmp}/o"], 2, "env.steps must be in [2, 10000]"),
    ("env-cylinders-1000", None, ["run", "--env", "mobile-push", "--algo", "random", "--set", "env.cylinders=1000",
                                  "--out", "{tmp}/o"], 2, "env.cylinders must be in [1, 16]"),
    ("env-crowded-world", None, ["run", "--env", "mobile-push", "--algo", "random", "--set", "env.cylinders=16",
                                 "--set", "env.obstacles=16", "--set", "env.width=100", "--set", "env.height=100",
                                 "--set", "env.robot_start=[50,50]", "--set", "env.button=[70,70]", "--out", "{tmp}/o"], 2,
     "env.cylinders, env.obstacles: cannot place"),
    ("env-lengths-negative", None, ["run", "--env", "arm-pen-joysticks", "--algo", "random", "--set",
                                    "env.lengths=[-0.4,-0.35,-0.25]", "--out", "{tmp}/o"], 2, "env.lengths must be each in"),
    ("env-lengths-zero", None, ["run", "--env", "arm-pen-joysticks", "--algo", "random", "--set", "env.lengths=[0,0,0]",
                                "--out", "{tmp}/o"], 2, "env.lengths must be each in"),
    ("env-pen-far", None, ["run", "--env", "arm-pen-joysticks", "--algo", "random", "--set", "env.pen=[1e308,1e308]",
                           "--out", "{tmp}/o"], 2, "env.pen must lie within the arm's reach"),
    ("env-pen-inf", None, ["run", "--env", "arm-pen-joysticks", "--algo", "random", "--set", "env.pen=[inf,0]",
                           "--out", "{tmp}/o"], 2, "env.pen[0]: expected a finite number"),
    ("env-paper-inverted", None, ["run", "--env", "arm-pen-joysticks", "--algo", "random", "--set",
                                  "env.paper=[0.3,0.75,-0.3,0.35]", "--out", "{tmp}/o"], 2,
     "env.paper must be (x0, y0, x1, y1) with x1 > x0 and y1 > y0"),
    ("env-unknown-key", None, [*RUN, "--set", "env.radius=1", "--out", "{tmp}/o"], 2, "unknown parameter 'env.radius'"),
    # (20) non-finite refused on input, multi-line values, duplicate names
    ("nan", None, [*RUN, "--set", "explore.noise=nan", "--out", "{tmp}/o"], 2, "explore.noise: expected a finite number"),
    ("inf", None, [*RUN, "--set", "competence.scale=inf", "--out", "{tmp}/o"], 2, "competence.scale: expected a finite"),
    ("multi-line-set", None, [*RUN, "--set", "explore.noise=0.1\ninterest.window=3", "--out", "{tmp}/o"], 2,
     "--set takes one key=value on one line"),
    ("duplicate-observables", None, ["run", "--env", "mobile-push", "--algo", "chime", "--set",
                                     'chime.observables=["robot","robot"]', "--out", "{tmp}/o"], 2,
     "chime.observables: 'robot' given more than once"),
    ("pair-without-teachers", None, ["run", "--env", "mobile-push", "--algo", "sgim-pb", "--episodes", 10,
                                     "--out", "{tmp}/a/b"], 2, "mobile-push has no action or procedure teacher"),
    ("pair-one-space", None, ["run", "--env", "simple-arm", "--algo", "im-pb", "--episodes", 10, "--out", "{tmp}/a/b"],
     2, "procedures decompose a goal into subgoals of other outcome spaces"),
    ("success-unknown-space", None, [*RUN, "--success", "ink=0.1", "--out", "{tmp}/o"], 2,
     "--success: unknown outcome space 'ink' (the spaces of"),
    ("success-twice", None, [*RUN, "--success", "hand=0.1", "--success", "hand=0.2", "--out", "{tmp}/o"], 2,
     "--success: 'hand' given more than once"),
    # (10) output locations, checked before any work
    ("out-under-a-file", _file("f"), [*RUN, "--out", "{tmp}/f/run"], 2, "is a file, not a folder"),
    ("out-is-a-file", _file("f"), [*RUN, "--out", "{tmp}/f"], 2, "is a file, not a folder"),
    ("out-name-too-long", None, [*RUN, "--out", "{tmp}/" + SPACES], 2, "longer than the file system allows"),
    ("out-dangling-symlink", _symlink("link", "missing"), [*RUN, "--out", "{tmp}/link"], 2, "a symlink to a missing target"),
    ("out-symlink-loop", _symlink("loop", "loop"), [*RUN, "--out", "{tmp}/loop"], 2, "a symlink loop"),
    ("out-not-empty", _file("o/notes.txt"), [*RUN, "--out", "{tmp}/o"], 2, "exists and is not empty"),
    ("resume-not-a-run-folder", _file("o/notes.txt"), [*RUN, "--resume", "--out", "{tmp}/o"], 2, "is not a run folder"),
    ("render-out-a-folder", _folder("d"), ["render", "--env", ENV, "--demo", "hand", "--out", "{tmp}/d"], 2,
     "output file {tmp}/d is a folder"),
    ("render-out-under-a-file", _file("f"), ["render", "--env", ENV, "--demo", "hand", "--out", "{tmp}/f/x.png"], 2,
     "is a file, not a folder"),
    ("render-out-too-long", None, ["render", "--env", ENV, "--demo", "hand", "--out", "{tmp}/" + SPACES + ".png"], 2,
     "longer than the file system allows"),
    ("render-over-notes", _file("notes.png", b"my notes"), ["render", "--env", ENV, "--demo", "hand",
                                                           "--out", "{tmp}/notes.png"], 2, "is not a PNG file"),
    ("render-wav-over-notes", _file("n.wav", b"my notes"), ["render", "--env", "arm-sounds", "--demo", "tune",
                                                           "--out", "{tmp}/t.png", "--wav", "{tmp}/n.wav"], 2,
     "is not a WAV file"),
    ("report-out-a-file", _file("runs/f"), ["report", "{tmp}/runs", "--out", "{tmp}/runs/f"], 2, "is a file, not a folder"),
    ("report-over-my-index", _files({"mine/index.html": b"<html>mine</html>", "runs/notes.txt": b"mine"}), ["report", "{tmp}/runs", "--out", "{tmp}/mine"],
     2, "{tmp}/mine/index.html exists and is not an sgim report: not overwritten"),
    ("report-into-a-run-folder", _file("runs/r/config.toml", b"[run]\n"), ["report", "{tmp}/runs", "--out", "{tmp}/runs/r"],
     2, "output folder {tmp}/runs/r is a run folder (it holds config.toml)"),
    # (19) render's own options
    ("actions-not-numbers", None, ["render", "--env", ENV, "--actions", "a,b,c", "--out", "{tmp}/x.png"], 2,
     "--actions: expected numbers"),
    ("actions-ragged", None, ["render", "--env", ENV, "--actions", "0,0,0;0,0", "--out", "{tmp}/x.png"], 2,
     "--actions: expected primitives of 3 numbers"),
    ("actions-shape", None, ["render", "--env", ENV, "--actions", "0,0", "--out", "{tmp}/x.png"], 2,
     "--actions: a compound action must have shape (n, 3)"),
    ("actions-out-of-bounds", None, ["render", "--env", ENV, "--actions", "5,0,0", "--out", "{tmp}/x.png"], 2,
     "--actions: a compound action is outside the action bounds"),
    ("demo-unknown-space", None, ["render", "--env", ENV, "--demo", "ink", "--out", "{tmp}/x.png"], 2,
     "--demo: unknown outcome space 'ink'"),
    ("render-demo-and-actions", None, ["render", "--env", ENV, "--demo", "hand", "--actions", "0,0,0", "--out",
                                       "{tmp}/x.png"], 2, "--demo and --actions both say what to draw"),
    ("render-seed-negative", None, ["render", "--env", ENV, "--demo", "hand", "--seed", -3, "--out", "{tmp}/x.png"], 2,
     "--seed must be >= 0, got -3"),
    ("render-goal-without-run", None, ["render", "--env", ENV, "--goal", "0,0", "--out", "{tmp}/x.png"], 2,
     "--goal-space and --goal go with --run"),
    ("goals-npy", _npy("g.npy"),
     [*RUN, "--goals", "{tmp}/g.npy", "--out", "{tmp}/o"], 2,
     "a single .npy array, not a .npz of goal arrays named by outcome space"),
    ("goals-folder", _folder("gd"), [*RUN, "--goals", "{tmp}/gd", "--out", "{tmp}/o"], 2, "gd: not a regular file"),
    # (14) sweep files
    ("sweep-not-utf8", _file("s.toml", b"[sweep]\nenvs = [\"\xff\"]\n"), ["sweep", "{tmp}/s.toml"], 2, "is not UTF-8"),
    ("sweep-missing-file", None, ["sweep", "{tmp}/none.toml"], 2, "cannot read"),
    ("sweep-out-a-file", _files({"f": b"mine", "s.toml": b'[sweep]\nenvs = ["simple-arm"]\nalgorithms = ["random"]\nseeds = [0]\n'
                                          b'episodes = 10\nout = "f"\n'}), ["sweep", "{tmp}/s.toml", "--jobs", 1], 2,
     "is a file, not a folder"),
    ("sweep-pair-cannot-run", _file("s.toml", b'[sweep]\nenvs = ["simple-arm"]\nalgorithms = ["random", "im-pb"]\n'
                                               b'seeds = [0]\nepisodes = 10\nout = "runs"\n'), ["sweep", "{tmp}/s.toml"], 2,
     "procedures decompose a goal into subgoals of other outcome spaces; simple-arm has one"),
    # (15) clusters: checked before any connection
    ("cluster-garbage", None, ["sweep", "{tmp}/s.toml", "--cluster", "garbage"], 2,
     "--cluster: expected a Dask scheduler address like tcp://HOST:PORT, got 'garbage'"),
    ("cluster-empty", None, ["sweep", "{tmp}/s.toml", "--cluster", ""], 2, "--cluster: expected a Dask scheduler address"),
    ("cluster-bad-port", None, ["sweep", "{tmp}/s.toml", "--cluster", "tcp://127.0.0.1:99999"], 2,
     "--cluster: expected a Dask scheduler address"),
    ("cluster-timeout-negative", None, ["sweep", "{tmp}/s.toml", "--cluster", "tcp://127.0.0.1:1", "--cluster-timeout", -1],
     2, "--cluster-timeout must be a number of seconds in (0, 3600]"),
    ("cluster-timeout-nan", None, ["sweep", "{tmp}/s.toml", "--cluster", "tcp://127.0.0.1:1", "--cluster-timeout", "nan"],
     2, "--cluster-timeout must be a number of seconds"),
]


@pytest.mark.parametrize("prepare, args, code, phrase", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_table(tmp_path, prepare, args, code, phrase):
    if prepare is not None:
        prepare(tmp_path)
    before = snapshot(tmp_path)
    r = cli(*[str(a).replace("{tmp}", str(tmp_path)) for a in args])
    one_line(r, code, phrase.replace("{tmp}", str(tmp_path)))
    assert snapshot(tmp_path) == before, "something was written"


def test_a_key_of_another_algorithm_is_warned_about_in_one_line(tmp_path):
    r = cli(*RUN, "--set", "procedure.length=3", "--episodes", 10, "--eval-every", 10, "--out", tmp_path / "o")
    assert r.exit_code == 0, r.output
    warnings = [line for line in r.stderr.splitlines() if line.startswith("warning: ")]
    assert warnings == ["warning: procedure.length is not used by sagg-riac; it is recorded in config.toml but "
                        "changes nothing"]


# ------------------------------------------------------------------ run folders
def test_a_folder_holding_only_sgims_temporaries_is_empty(tmp_path):
    """(2) SIGKILL while only .config.toml.*.tmp existed: a new run, and --resume, use the folder."""
    for flag in ([], ["--resume"]):
        out = tmp_path / f"o{len(flag)}"
        out.mkdir()
        (out / ".config.toml.abc123.tmp").write_text("[run]\nenv = ")
        (out / LOCK).write_text("12345")                      # the stale lock of the killed run
        r = cli(*RUN, "--episodes", 10, "--eval-every", 10, "--out", out, *flag)
        assert r.exit_code == 0, r.output
        assert (out / "summary.json").is_file() and not list(out.glob(".*.tmp"))


def test_a_locked_folder_is_refused_by_run_resume_and_sweep(finished, tmp_path):
    """(1) A run owns its folder: a second run, a resume or a sweep job on it refuses in one line."""
    out = tmp_path / "o"
    out.mkdir()
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nenvs = ["{ENV}"]\nalgorithms = ["sagg-riac"]\nseeds = [0]\nepisodes = 30\n'
                     f'eval_every = 30\ncheckpoint_every = 10\nout = "{tmp_path / "sw"}"\n')
    job = tmp_path / "sw" / ENV / "sagg-riac" / "seed-0"
    job.mkdir(parents=True)
    with folder_lock(out), folder_lock(job):
        one_line(cli(*RUN, "--out", out), 2, f"run folder {out} is in use by another sgim process (pid {os.getpid()})")
        one_line(cli(*RUN, "--out", out, "--resume"), 2, "is in use by another sgim process")
        one_line(cli("sweep", sweep, "--jobs", 1), 2, f"run folder {job} is in use by another sgim process")
    assert sorted(p.name for p in out.iterdir()) == [LOCK] and sorted(p.name for p in job.iterdir()) == [LOCK]


def test_a_checkpoint_of_another_run_is_refused(finished, other_seed, tmp_path):
    """(3) A checkpoint copied from a run of another seed or configuration is refused, nothing is mixed."""
    out = unfinished(finished, tmp_path / "seed", keep_newest=False)
    shutil.copy(other_seed / "checkpoints" / "ckpt-000000030.npz", out / "checkpoints")
    before = snapshot(out)
    one_line(cli(*RUN, "--out", out, "--resume"), 2, "ckpt-000000030.npz belongs to another run (seed = 1, not 0)")
    assert snapshot(out) == before
    varied = tmp_path / "varied"
    run_experiment(ENV, "sagg-riac", out=varied, seed=0, overrides={"explore.noise": 0.2}, **TINY)
    out = unfinished(finished, tmp_path / "config", keep_newest=False)
    shutil.copy(varied / "checkpoints" / "ckpt-000000030.npz", out / "checkpoints")
    one_line(cli(*RUN, "--out", out, "--resume"), 2, "belongs to another run (its configuration is not the one in")


def test_a_finished_run_without_its_episodes_is_unfinished(finished, tmp_path):
    """(4) --resume writes the missing outputs again (identically); `sgim results` does not count it."""
    out = tmp_path / "runs" / "r"
    shutil.copytree(finished, out)
    (out / "episodes.parquet").unlink()
    r = cli("results", tmp_path / "runs")
    one_line(r, 2, "no finished run folder under")
    assert "(1 unfinished)" in r.stderr
    r = cli(*RUN, "--out", out, "--resume")
    assert r.exit_code == 0 and "resumed from the checkpoint of episode 30" in r.stdout, r.output
    assert_same_run(finished, out)


DAMAGES = {
    "summary-garbage": ("summary.json", b"\x00garbage{", "summary.json is not valid JSON"),
    "summary-empty": ("summary.json", b"", "summary.json is empty"),
    "summary-list": ("summary.json", b"[1, 2]", "summary.json holds a JSON list, not an object"),
    "metrics-not-parquet": ("metrics.parquet", b"PAR1 not really", "metrics.parquet is not a readable Parquet file"),
    "config-not-utf8": ("config.toml", b"[run]\nenv = \"\xff\"\n", "config.toml is not UTF-8 text"),
    "config-not-toml": ("config.toml", b"[run\n", "config.toml is not valid TOML"),
    "config-run-5": ("config.toml", b"run = 5\n", "config.toml has no [run] table"),
    "summary-empty-object": ("summary.json", b"{}", "summary.json: episodes is missing or not a number"),
    "summary-speed-text": ("summary.json", b'{"episodes": 30, "episodes_per_s": "abc"}',
                           "summary.json: episodes_per_s is not a number"),
    "summary-hierarchy-list": ("summary.json", b'{"episodes": 30, "hierarchy": {"pen": [1]}}',
                               "summary.json: hierarchy is not an object of objects of numbers"),
    "goal-distances-truncated": ("goal_distances.parquet", b"PAR1", "goal_distances.parquet is not a readable Parquet"),
}


def damage(folder: Path, name: str, data: bytes) -> None:
    (folder / name).write_bytes(data)


@pytest.mark.parametrize("kind", DAMAGES)
def test_a_damaged_run_is_skipped_by_results_and_refused_by_resume(finished, tmp_path, kind):
    """(11) `sgim results` reports the other runs and warns in one line naming the file; --resume refuses."""
    name, data, phrase = DAMAGES[kind]
    root = tmp_path / "runs"
    shutil.copytree(finished, root / "good")
    bad = shutil.copytree(finished, root / "bad")
    damage(bad, name, data)
    r = cli("results", root, "--format", "json")
    assert r.exit_code == 0, r.output
    assert {rec["run"] for rec in json.loads(r.stdout)} == {"good"}
    assert len(r.stderr.strip().splitlines()) == 1 and str(bad / name) in r.stderr and phrase in r.stderr
    before = snapshot(bad)
    one_line(cli(*RUN, "--out", bad, "--resume"), 2, phrase)
    assert snapshot(bad) == before


def test_report_skips_a_damaged_run(finished, tmp_path):
    from sgim.report.page import build_report

    root = tmp_path / "runs"
    shutil.copytree(finished, root / "good", ignore=shutil.ignore_patterns("checkpoints"))
    bad = shutil.copytree(finished, root / "bad", ignore=shutil.ignore_patterns("checkpoints"))
    damage(bad, "summary.json", b"[]")
    notes = []
    rep = build_report(root, notify=notes.append)
    assert rep.index.is_file()
    assert [n for n in notes if "skipped the run" in n] == [f"skipped the run {bad}: {bad / 'summary.json'} holds a "
                                                            "JSON list, not an object"]


# ------------------------------------------------------------------ checkpoints
def _recompute(path: Path, dst: Path, tree=None, members=None) -> None:
    """Rewrite the checkpoint ``path`` to ``dst`` with another tree or members and a recomputed sha256."""
    with np.load(path) as z:
        old = {k: z[k].copy() for k in z.files}
    manifest = json.loads(old.pop("__manifest__").tobytes())
    original = old.pop("__tree__").tobytes()
    tree_bytes = original if tree is None else tree
    members = old if members is None else members
    manifest["sha256"] = ck._digest(tree_bytes, members)
    with open(dst, "wb") as f:
        np.savez(f, __manifest__=np.frombuffer(json.dumps(manifest).encode(), np.uint8),
                 __tree__=np.frombuffer(tree_bytes, np.uint8), **members)


def _tree(path: Path) -> dict:
    with np.load(path) as z:
        return json.loads(z["__tree__"].tobytes())


def _without_learner_attributes(tree: dict) -> bytes:
    tree["$dict"]["learner"]["attrs"] = {}
    return json.dumps(tree).encode()




CRAFTED = {   # a new tree, or (tree, members) with one member changed
    "bad-dtype": lambda path: (None, {"learner/memory/actions": lambda a: a.astype(np.int32)}),
    "bad-shape": lambda path: (None, {"learner/memory/goal": lambda a: a[:, :1].copy()}),
    "list-root": lambda path: b"[1, 2, 3]",
    "nested-200000-deep": lambda path: b"[" * 200_000 + b"]" * 200_000,
    "object-without-attributes": lambda path: _without_learner_attributes(_tree(path)),
    "unknown-kind": lambda path: json.dumps({"$dict": {"learner": {"$nope": 1}}}).encode(),
    "bad-pool-reference": lambda path: json.dumps(_tree(path)).replace('"$pool": [0, 0', '"$pool": [0, 999999999', 1).encode(),
}


@pytest.mark.parametrize("kind", CRAFTED)
def test_a_crafted_checkpoint_is_corrupted_and_the_previous_one_used(finished, tmp_path, kind):
    """(12) Checkpoints whose sha256 was recomputed: one line, the previous checkpoint, the same results."""
    out = unfinished(finished, tmp_path / "run")
    newest = out / "checkpoints" / "ckpt-000000030.npz"
    craft = CRAFTED[kind](newest)
    tree, change = craft if isinstance(craft, tuple) else (craft, {})
    with np.load(newest) as z:
        members = {k: change.get(k, lambda a: a)(z[k].copy()) for k in z.files if k not in ("__manifest__", "__tree__")}
    _recompute(newest, newest, tree=tree, members=members)
    said = []
    result = run_experiment(ENV, "sagg-riac", out=out, seed=0, resume=True, notify=said.append, **TINY)
    assert result.resumed_from == 20
    assert len(said) == 1 and "ckpt-000000030.npz is corrupted" in said[0] and "\n" not in said[0], said
    assert_same_run(finished, out)


def test_a_plain_npy_fifo_or_folder_in_place_of_a_checkpoint(finished, tmp_path):
    """(8, 12) A plain .npy and a FIFO are skipped (a FIFO is never opened); a folder, or a `checkpoints`
    that is a file, is refused in one line before any work."""
    out = unfinished(finished, tmp_path / "npy")
    newest = out / "checkpoints" / "ckpt-000000030.npz"
    with open(newest, "wb") as f:
        np.save(f, np.arange(3))
    with pytest.raises(ck.CorruptCheckpointError, match="a single .npy array, not a checkpoint"):
        ck.load(newest)
    out = unfinished(finished, tmp_path / "fifo")
    newest = out / "checkpoints" / "ckpt-000000030.npz"
    newest.unlink()
    os.mkfifo(newest)
    unblock = threading.Timer(10, lambda: os.close(os.open(newest, os.O_WRONLY | os.O_NONBLOCK)))
    t0 = time.monotonic()
    r = cli(*RUN, "--out", out, "--resume")
    unblock.cancel()
    assert time.monotonic() - t0 < 10 and r.exit_code == 0, r.output
    assert "ckpt-000000030.npz is corrupted (not a regular file); falling back" in r.stderr
    assert_same_run(finished, out)
    out = unfinished(finished, tmp_path / "folder")
    newest = out / "checkpoints" / "ckpt-000000030.npz"
    newest.unlink()
    newest.mkdir()
    one_line(cli(*RUN, "--out", out, "--resume"), 2, f"checkpoint {newest} is a folder; move it away")
    out = unfinished(finished, tmp_path / "file")
    shutil.rmtree(out / "checkpoints")
    (out / "checkpoints").write_text("mine")
    one_line(cli(*RUN, "--out", out, "--resume"), 2, f"{out / 'checkpoints'} is not a folder")
    assert not (out / "summary.json").exists()


def test_a_checkpoint_another_sgim_wrote_that_this_one_cannot_read(finished, tmp_path):
    """(issue 14) The sgim version stored in a checkpoint is compared when it cannot be restored."""
    path = tmp_path / "c.npz"
    shutil.copy(finished / "checkpoints" / "ckpt-000000030.npz", path)
    assert ck.read_manifest(path)["sgim"] == ck.sgim_version()
    with np.load(path) as z:
        members = {k: z[k].copy() for k in z.files}
    manifest = json.loads(members.pop("__manifest__").tobytes())
    tree = members.pop("__tree__").tobytes()
    manifest["sgim"] = "0.0.1"
    _recompute_with(path, manifest, tree, members)
    assert ck.load(path)[1]["episode"] == 30               # another version, but readable: restored
    tree = tree.replace(b'"$obj":"sgim.learner:Learner"', b'"$obj":"sgim.learner:Learner2"')
    _recompute_with(path, manifest, tree, members)
    with pytest.raises(ck.CheckpointVersionError, match=r"was written by sgim 0.0.1 and this sgim .* cannot restore it"):
        ck.load(path)


def _recompute_with(path: Path, manifest: dict, tree: bytes, members: dict) -> None:
    manifest["sha256"] = ck._digest(tree, members)
    with open(path, "wb") as f:
        np.savez(f, __manifest__=np.frombuffer(json.dumps(manifest).encode(), np.uint8),
                 __tree__=np.frombuffer(tree, np.uint8), **members)


# ------------------------------------------------------------------ outputs
def test_render_replaces_only_its_own_kind_of_file(tmp_path):
    """(5) An existing PNG is replaced; a user's other file only with --force."""
    png = tmp_path / "a.png"
    assert cli("render", "--env", ENV, "--demo", "hand", "--out", png).exit_code == 0
    r = cli("render", "--env", ENV, "--demo", "hand", "--seed", 1, "--out", png)
    assert r.exit_code == 0 and png.read_bytes()[:4] == b"\x89PNG"
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    one_line(cli("render", "--env", ENV, "--demo", "hand", "--out", notes), 2, "is not a PNG file")
    assert notes.read_text() == "mine"
    assert cli("render", "--env", ENV, "--demo", "hand", "--out", notes, "--force").exit_code == 0
    assert notes.read_bytes()[:4] == b"\x89PNG"


def test_render_goal_must_be_finite_and_in_the_space(finished, tmp_path):
    """(19) --goal 1e308,-1e308 names the space's bounds instead of 'knows no means'."""
    for goal, phrase in (("1e308,-1e308", "--goal: 'hand' spans [-0.5, -1] to [1, 1], got 1e308,-1e308"),
                         ("inf,0", "--goal: the numbers must be finite"),
                         ("0.1", "--goal: 'hand' has 2 coordinates, got 1")):
        one_line(cli("render", "--run", finished, "--goal-space", "hand", "--goal", goal, "--out", tmp_path / "g.png"),
                 2, phrase)
    assert not (tmp_path / "g.png").exists()


def test_json_outputs_are_strict(finished, tmp_path):
    """(20) A non-finite number is written as null in summary.json and in `sgim results --format json`."""
    write_json(tmp_path / "s.json", {"a": math.nan, "b": [math.inf, 1.5], "c": {"d": -math.inf}})
    strict = json.loads((tmp_path / "s.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert strict == {"a": None, "b": [None, 1.5], "c": {"d": None}}
    run = shutil.copytree(finished, tmp_path / "runs" / "r")
    metrics = pq.read_table(run / "metrics.parquet")
    errors = np.asarray(metrics.column("error")).copy()
    errors[-1] = np.nan
    pq.write_table(metrics.set_column(metrics.column_names.index("error"), "error", pa.array(errors)),
                   run / "metrics.parquet")
    r = cli("results", tmp_path / "runs", "--format", "json")
    assert r.exit_code == 0, r.output
    records = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(c))
    assert records[-1]["error"] is None and all(rec["error"] is not None for rec in records[:-1])


def test_long_grid_folder_names_are_short_and_unique(tmp_path, monkeypatch):
    """(14) A grid point whose folder name would be too long gets a readable prefix and a hash; its
    folder holds the full point."""
    import sgim.experiments.sweep as sweep

    values = ", ".join(f'"{k}"' for k in ("robot", "cylinder1", "cylinder1_rel", "cylinder2", "cylinder2_rel", "button",
                                          "cylinder1_rel_cylinder2", "cylinder1_rel_button", "cylinder2_rel_button"))
    file = tmp_path / "s.toml"
    file.write_text(f'[sweep]\nenvs = ["mobile-push"]\nalgorithms = ["chime"]\nseeds = [0]\nepisodes = 10\nout = "o"\n'
                    f'[sweep.set]\n"chime.observables" = [[{values}], ["robot"]]\n')
    sw = sweep.load_sweep(file)
    labels = [r.label.split("/")[2] for r in sw.runs]
    assert labels[1] == 'chime.observables=["robot"]'
    assert labels[0].startswith("chime.observables=") and "~" in labels[0] and len(labels[0].encode()) <= 100
    monkeypatch.setattr(sweep, "run_local", lambda specs, jobs, display, outcome: None)
    monkeypatch.setattr(sweep, "run_state", lambda spec: "new")
    sweep.run_sweep(sw, jobs=1)
    mapping = (sw.runs[0].out.parent / "variant.toml").read_text()
    assert '"cylinder2_rel_button"' in mapping and not (sw.runs[1].out.parent / "variant.toml").exists()


# ------------------------------------------------------------------ the Python API
def test_python_api_integers_are_integers(tmp_path):
    """(21) Integers are integers (numpy's too); anything else is a TypeError naming the argument, before
    anything is written."""
    learner = make_learner("random", ENV, seed=np.int64(3))
    assert learner.seed == 3
    for bad, error, phrase in ((-1, ConfigError, "episodes must be >= 0"), (2.7, TypeError, "episodes must be an integer"),
                               ("5", TypeError, "episodes must be an integer"), (True, TypeError, "must be an integer")):
        with pytest.raises(error, match=phrase):
            learner.run(bad)
    assert learner.run(np.int32(2)).episode == 2
    with pytest.raises(TypeError, match="seed must be an integer"):
        make_learner("random", ENV, seed="0")
    with pytest.raises(TypeError, match="seed must be an integer, got 0.5"):
        run_experiment(ENV, "random", 10, tmp_path / "a", seed=0.5)
    with pytest.raises(TypeError, match="episodes must be an integer, got '50'"):
        run_experiment(ENV, "random", "50", tmp_path / "b")
    with pytest.raises(TypeError, match="overrides must be a dict"):
        run_experiment(ENV, "random", 10, tmp_path / "c", overrides=["explore.noise=0.1"])
    assert list(tmp_path.iterdir()) == []
    assert run_experiment(ENV, "random", np.int64(10), tmp_path / "d", seed=np.uint8(1), eval_every=10).summary["seed"] == 1


def test_damaged_files_name_the_file(tmp_path):
    from sgim.files import read_json_object, read_toml

    (tmp_path / "a.json").write_text("")
    with pytest.raises(DamagedFileError, match=f"{tmp_path / 'a.json'} is empty"):
        read_json_object(tmp_path / "a.json")
    (tmp_path / "b.toml").write_bytes(b"\xff")
    with pytest.raises(DamagedFileError, match="b.toml is not UTF-8 text"):
        read_toml(tmp_path / "b.toml")



# ------------------------------------------------------------------ processes: concurrency, kills, hangs, limits
def sgim_process(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sgim", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def finish(proc: subprocess.Popen, timeout: float = 60) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def test_runs_started_together_on_one_folder(tmp_path):
    """(1) Three runs (seeds 0, 1, 2) started together on one --out: one runs, the others refuse in one line,
    and the folder holds one run's files only."""
    out = tmp_path / "o"
    procs = {seed: sgim_process(*[a if a != "0" or RUN[i - 1] != "--seed" else str(seed) for i, a in enumerate(RUN)],
                                "--out", out) for seed in (0, 1, 2)}
    done = {seed: finish(p) for seed, p in procs.items()}
    winners = [seed for seed, (rc, _, _) in done.items() if rc == 0]
    assert len(winners) == 1, done
    for seed, (rc, _, err) in done.items():
        if seed not in winners:
            assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
            assert "is in use by another sgim process" in err or "exists and is not empty" in err, err
    seed = winners[0]
    reference = tmp_path / "reference"
    run_experiment(ENV, "sagg-riac", out=reference, seed=seed, **TINY)
    assert_same_run(reference, out)
    assert f"seed = {seed}" in (out / "config.toml").read_text()


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_an_interrupted_run_ends_with_130_and_resumes_identically(tmp_path, sig):
    """(17) SIGINT (Ctrl-C) or SIGTERM at a random moment of a run: exit 130, one line, no traceback; the last
    checkpoint is intact and resuming gives the files of the run left alone."""
    import signal

    args = ["run", "--env", ENV, "--algo", "sagg-riac", "--quiet", "--episodes", 600, "--eval-every", 200,
            "--checkpoint-every", 50, "--out", tmp_path / "killed"]
    proc = sgim_process(*args)
    deadline = time.monotonic() + 60
    while not list((tmp_path / "killed" / "checkpoints").glob("ckpt-*.npz")) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(float(np.random.default_rng().uniform(0, 0.3)))
    proc.send_signal(getattr(signal, sig))
    rc, _, err = finish(proc)
    assert rc == 130, (rc, err)
    finished = f"interrupted after the run finished: its files in {tmp_path / 'killed'} are complete"
    assert "Traceback" not in err and "Exception ignored" not in err and (err.strip().splitlines() == [
        "interrupted: run the same command with --resume to continue from the last checkpoint"] or (
        err.strip().splitlines() == [finished] and is_finished(tmp_path / "killed"))), err
    assert cli(*args, "--resume").exit_code == 0
    reference = tmp_path / "reference"
    run_experiment(ENV, "sagg-riac", 600, reference, seed=0, eval_every=200, checkpoint_every=50)
    assert_same_run(reference, tmp_path / "killed")


def test_an_interrupt_during_the_final_writes_says_the_run_is_complete(tmp_path, monkeypatch):
    """A Ctrl-C that arrives once the last episode ran (the final evaluation and writes still finish): the
    files are complete and the message says so, not that the run should be resumed."""
    from sgim.cli.app import INTERRUPTS
    import sgim.experiments.run as runmod

    original = runmod.run_experiment

    def late(*a, **k):
        result = original(*a, **k)
        INTERRUPTS.requested = True          # as if SIGINT came during the final writes
        return result

    monkeypatch.setattr(runmod, "run_experiment", late)
    out = tmp_path / "done"
    r = cli(*RUN, "--episodes", 30, "--out", out)
    INTERRUPTS.requested = False
    assert r.exit_code == 130 and is_finished(out), r.output
    assert r.stderr.strip().splitlines()[-1] == f"interrupted after the run finished: its files in {out} are complete"
    assert "final test error" in r.stdout


def _descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (its children, theirs, ...), from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the sweep's processes")
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGKILL"])
def test_a_killed_sweep_leaves_no_process_behind(tmp_path, sig):
    """(6) SIGINT, SIGTERM or SIGKILL to `sgim sweep`: its forkserver and workers end too (SIGINT, SIGTERM: exit
    130, one line, no traceback, also with runs still waiting for a worker: the pool queues only jobs + 1)."""
    import signal

    file = tmp_path / "s.toml"
    file.write_text(f'[sweep]\nenvs = ["{ENV}"]\nalgorithms = ["sagg-riac"]\nseeds = [0, 1, 2, 3, 4]\nepisodes = 100000\n'
                    'eval_every = 100000\ncheckpoint_every = 100000\nout = "runs"\n')
    proc = sgim_process("sweep", file, "--jobs", 2)
    configs = [tmp_path / "runs" / ENV / "sagg-riac" / f"seed-{s}" / "config.toml" for s in (0, 1)]
    deadline = time.monotonic() + 60
    while not all(c.exists() for c in configs) and time.monotonic() < deadline:
        time.sleep(0.05)
    below = _descendants(proc.pid)
    assert len(below) >= 3, below                      # the forkserver and two workers (and a resource tracker)
    proc.send_signal(getattr(signal, sig))
    rc = proc.wait(timeout=30)
    deadline = time.monotonic() + 15
    while _alive(below) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = _alive(below)
    for pid in left:                                   # (only when the test fails)
        os.kill(pid, signal.SIGKILL)
    assert not left, f"left behind: {left}"
    _, err = proc.communicate(timeout=10)
    if sig != "SIGKILL":
        assert rc == 130 and err.strip().splitlines()[-1] == ("interrupted: run the same command again to resume "
                                                             "the unfinished runs") and "Traceback" not in err, err
    r = cli("sweep", file, "--list")
    assert r.exit_code == 0 and r.stdout.count("resume ") == 2, r.output


def test_a_cluster_that_accepts_and_never_answers(tmp_path):
    """(7) A loopback port that accepts TCP and never answers: --cluster-timeout bounds the whole connection."""
    pytest.importorskip("distributed")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    port = server.getsockname()[1]
    held = []
    threading.Thread(target=lambda: held.extend(server.accept() for _ in range(8)), daemon=True).start()
    file = tmp_path / "s.toml"
    file.write_text(f'[sweep]\nenvs = ["{ENV}"]\nalgorithms = ["random"]\nseeds = [0]\nepisodes = 10\nout = "runs"\n')
    t0 = time.monotonic()
    r = cli("sweep", file, "--cluster", f"tcp://127.0.0.1:{port}", "--cluster-timeout", 1)
    assert time.monotonic() - t0 < 10
    one_line(r, 2, f"no Dask scheduler answered at tcp://127.0.0.1:{port} within 1 s")
    assert not (tmp_path / "runs").exists()
    server.close()


def test_a_full_disk_stops_the_run_in_one_line_and_keeps_the_last_checkpoint(tmp_path):
    """(13) Files may not grow past 400 kB (``ulimit -f``, EFBIG): the checkpoint of episode 1100 cannot be
    written; one line, exit 2, the checkpoint of episode 1000 intact, and resuming later is identical."""
    import resource

    limit = 400_000
    args = ["run", "--env", ENV, "--algo", "random", "--quiet", "--episodes", 1100, "--eval-every", 1100,
            "--checkpoint-every", 500, "--out", tmp_path / "full"]
    rc, _, err = finish(sgim_process(*args, preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE,
                                                                                    (limit, limit))))
    assert rc == 2 and err.strip().splitlines() == [f"error: cannot write {tmp_path}/full/checkpoints/"
                                                    "ckpt-000001100.npz: File too large"], err
    assert sorted(p.name for p in (tmp_path / "full" / "checkpoints").iterdir()) == ["ckpt-000000500.npz",
                                                                                    "ckpt-000001000.npz"]
    assert cli(*args, "--resume").exit_code == 0
    run_experiment(ENV, "random", 1100, tmp_path / "reference", eval_every=1100, checkpoint_every=500)
    assert_same_run(tmp_path / "reference", tmp_path / "full")


def test_a_read_only_folder_is_refused_before_any_work(tmp_path):
    """(10) A read-only folder, the suite perhaps running as root: CAP_DAC_OVERRIDE dropped with setpriv."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    prefix = []
    if os.geteuid() == 0:
        if shutil.which("setpriv") is None:
            pytest.skip("running as root without setpriv: cannot drop CAP_DAC_OVERRIDE to make a folder read-only")
        prefix = ["setpriv", "--bounding-set=-dac_override"]
    script = ("import sys\nfrom typer.testing import CliRunner\nfrom sgim.cli import app\n"
              "for out in sys.argv[1:]:\n"
              f"    r = CliRunner().invoke(app, {RUN!r} + ['--out', out])\n"
              "    print(r.exit_code, r.stderr.strip())\n")
    r = subprocess.run([*prefix, sys.executable, "-c", script, str(ro / "run"), str(ro)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [f"2 error: output folder {ro / 'run'}: {ro} is not writable",
                                     f"2 error: output folder {ro}: {ro} is not writable"], r.stdout
    assert list(ro.iterdir()) == []


def test_checkpoint_trees_have_a_bounded_depth():
    """(12) The object graph is at most MAX_DEPTH levels deep, when saving and when loading."""
    deep: list = []
    node = deep
    for _ in range(ck.MAX_DEPTH + 5):
        node.append([])
        node = node[0]
    with pytest.raises(ck.CheckpointError, match=f"nested deeper than {ck.MAX_DEPTH} levels"):
        ck.encode(deep)
    tree = json.loads("[" * (ck.MAX_DEPTH + 5) + "]" * (ck.MAX_DEPTH + 5))
    with pytest.raises(ck.CorruptCheckpointError, match=f"nested deeper than {ck.MAX_DEPTH} levels"):
        ck.decode(tree, {})
    shallow = json.loads("[" * (ck.MAX_DEPTH - 5) + "]" * (ck.MAX_DEPTH - 5))
    assert ck.encode(ck.decode(shallow, {}))[0] == shallow


@pytest.mark.parametrize("goals, phrase", [
    ({"hand": np.zeros((3, 5))}, "goals: 'hand' must be an (n, 2) array of numbers"),
    ({"ink": np.zeros((3, 2))}, "goals: simple-arm has no outcome space 'ink'"),
    ([np.zeros((3, 2))], "goals: expected a dict of {space: (n, dim) array}, got list"),
    ({"hand": np.full((2, 2), np.nan)}, "goals: 'hand' holds a non-finite goal"),
])
def test_the_library_s_evaluate_names_what_is_wrong_with_its_goals(goals, phrase):
    """sgim.evaluate checks its goals as --goals does: a ConfigError naming the space, shape or value."""
    from sgim import evaluate

    learner = make_learner("sagg-riac", ENV, seed=0).run(10)
    with pytest.raises(ConfigError) as e:
        evaluate(learner, goals)
    assert str(e.value).startswith(phrase)
    with pytest.raises(ConfigError, match="success: simple-arm has no outcome space 'ink'"):
        evaluate(learner, {"hand": np.zeros((1, 2))}, success={"ink": 0.1})


def test_a_run_resumed_before_its_first_checkpoint_keeps_the_goals_it_was_given(tmp_path):
    """Interrupted before any checkpoint, a run given its own test goals resumes from episode 0 scored on
    those goals: its test_goals.npz is not replaced by the environment's."""
    from sgim.evaluation import goals_for
    from sgim.envs import make_env

    mine = {"hand": goals_for(make_env(ENV))["hand"][:5]}

    def stop(done, total):
        if done == 3:
            raise KeyboardInterrupt

    out = tmp_path / "r"
    with pytest.raises(KeyboardInterrupt):
        run_experiment(ENV, "random", 30, out, checkpoint_every=10, eval_every=10, test_goals=mine, progress=stop)
    assert not list((out / "checkpoints").glob("ckpt-*.npz"))
    result = run_experiment(ENV, "random", 30, out, checkpoint_every=10, eval_every=10, resume=True)
    assert result.status == "finished" and list(result.summary["final_error"]) == ["hand"]
    with np.load(out / "test_goals.npz") as saved:
        assert list(saved.keys()) == ["hand"] and np.array_equal(saved["hand"], mine["hand"])


def test_a_fifo_in_place_of_goal_distances_is_named_not_read(finished, tmp_path):
    """A FIFO named goal_distances.parquet would block a read: the run is skipped with a warning naming it."""
    root = tmp_path / "runs"
    shutil.copytree(finished, root / "good")
    bad = shutil.copytree(finished, root / "bad")
    (bad / "goal_distances.parquet").unlink()
    os.mkfifo(bad / "goal_distances.parquet")
    r = cli("results", root, "--format", "json")
    assert r.exit_code == 0 and {rec["run"] for rec in json.loads(r.stdout)} == {"good"}, r.output
    assert "goal_distances.parquet is not a regular file" in r.stderr


def test_evaluate_takes_an_opened_npz_and_a_goal_set_with_a_space_removed(tmp_path):
    """Mappings other than dicts (np.load of a .npz) are goal sets too; a Goals without one of its spaces keeps
    the start seeds of the others."""
    from sgim import evaluate
    from sgim.evaluation import goals_for
    from sgim.envs import make_env

    learner = make_learner("sagg-riac", "mobile-push", seed=0).run(10)
    goals = goals_for(make_env("mobile-push"))
    np.savez(tmp_path / "g.npz", **{k: v for k, v in goals.items()})
    with np.load(tmp_path / "g.npz") as opened:
        assert set(evaluate(learner, opened)) == set(goals)
    del goals["robot"]
    assert set(evaluate(learner, goals)) == set(goals)


def test_the_python_api_names_a_wrong_argument_before_any_work(tmp_path):
    """An env class instead of an object, a non-string override key, a non-bool resume, a progress or callback
    that cannot be called: a TypeError naming the argument, and no folder written."""
    from sgim.envs import env_class

    with pytest.raises(TypeError, match="got the class SimpleArm: give SimpleArm()"):
        make_learner("random", env_class(ENV))
    with pytest.raises(TypeError, match="env must be an environment object or a registered name, got None"):
        make_learner("random", None)
    with pytest.raises(TypeError, match="parameter names are dotted strings"):
        make_learner("random", ENV, overrides={1: 2})
    with pytest.raises(TypeError, match="callback must be a function"):
        make_learner("random", ENV).run(2, callback=5)
    out = tmp_path / "r"
    with pytest.raises(TypeError, match="resume must be True or False, got 'no'"):
        run_experiment(ENV, "random", 10, out, resume="no")
    with pytest.raises(TypeError, match="progress must be a function"):
        run_experiment(ENV, "random", 10, out, progress=5)
    assert not out.exists()
