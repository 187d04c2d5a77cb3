"""Sweeps: expansion, bad files, local processes with skip and resume, a real Dask cluster, an absent one."""

import shutil
import socket
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sgim.cli import app
from sgim.experiments.sweep import load_sweep

ENV = "arm-pen-joysticks"
OUTPUTS = ("episodes.parquet", "metrics.parquet")


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def write(folder: Path, text: str) -> Path:
    path = folder / "s.toml"
    path.write_text(text)
    return path


GRID = """[sweep]
envs = ["arm-pen-joysticks"]
algorithms = ["random", "sagg-riac"]
seeds = [0, 1, 2]
episodes = 500
out = "results/grid"
[sweep.set]
"interest.split_threshold" = [50, 100]
"explore.noise" = [0.05, 0.1]
"""


def test_expansion_and_folder_names(tmp_path, monkeypatch):
    sw = load_sweep(write(tmp_path, GRID))
    assert len(sw.runs) == 2 * 4 * 3 and sw.out == (tmp_path / "results" / "grid").resolve()
    labels = [r.label for r in sw.runs]
    assert labels[0] == "arm-pen-joysticks/random/interest.split_threshold=50,explore.noise=0.05/seed-0"
    assert labels[-1] == "arm-pen-joysticks/sagg-riac/interest.split_threshold=100,explore.noise=0.1/seed-2"
    assert len(set(labels)) == len(labels)
    first = sw.runs[0]
    assert (first.episodes, first.eval_every, first.checkpoint_every) == (500, 1000, 1000)
    assert first.overrides == {"interest.split_threshold": 50, "explore.noise": 0.05}
    assert first.out == sw.out / first.label
    plain = load_sweep(write(tmp_path, GRID.split("[sweep.set]")[0]))
    assert [r.label for r in plain.runs][:2] == ["arm-pen-joysticks/random/seed-0", "arm-pen-joysticks/random/seed-1"]
    monkeypatch.chdir(tmp_path)
    assert load_sweep(tmp_path / "s.toml", out="elsewhere").out == (tmp_path / "elsewhere").resolve()


def test_shipped_sweep_file_parses():
    sw = load_sweep(Path(__file__).resolve().parent.parent / "sweeps" / "setup1.toml")
    assert {r.algorithm for r in sw.runs} == {"random", "sagg-riac", "sgim-acts", "im-pb", "sgim-pb"}
    assert len(sw.runs) == 25
    assert {r.episodes for r in sw.runs} == {25000} and sw.out.name == "setup1"


BASE = '[sweep]\nenvs = ["arm-pen-joysticks"]\nalgorithms = ["random"]\nseeds = [0]\nepisodes = 10\nout = "o"\n'


@pytest.mark.parametrize("text, message", [
    (BASE + "speed = 3\n", "unknown key 'sweep.speed'"),
    (BASE.replace('["arm-pen-joysticks"]', '["nope"]'), "sweep.envs: unknown environment 'nope'"),
    (BASE.replace('["random"]', '["random", "nope"]'), "sweep.algorithms: unknown algorithm 'nope'"),
    (BASE.replace("[0]", "[0, 1, 0]"), "sweep.seeds has duplicates: 0"),
    (BASE.replace("[0]", "[]"), "sweep.seeds is empty"),
    (BASE + "[sweep.set]\n", "sweep.set is an empty grid"),
    (BASE + '[sweep.set]\n"explore.noise" = []\n', "sweep.set.'explore.noise' is an empty list"),
    (BASE + '[sweep.set]\n"explore.noise" = 0.1\n', "must be a list of values"),
    (BASE + '[sweep.set]\n"bogus.key" = [1]\n', "unknown parameter 'bogus.key'"),
    (BASE + '[sweep.set]\n"explore.noise" = [-1.0]\n', "explore.noise must be >= 0"),
    (BASE.replace("episodes = 10", "episodes = 0"), "sweep.episodes must be an integer >= 1"),
    (BASE.replace('out = "o"\n', ""), "missing key 'sweep.out'"),
    (BASE + "[other]\n", "unknown table or key 'other'"),
    ("[sweep\n", "is not valid TOML"),
])
def test_bad_sweep_files_are_one_line_and_start_nothing(tmp_path, text, message):
    r = cli("sweep", write(tmp_path, text))
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], r.stderr
    assert not (tmp_path / "o").exists()


def test_local_sweep_runs_every_folder(small_sweep):
    file, root, r = small_sweep
    folders = sorted(str(p.parent.relative_to(root)) for p in root.rglob("summary.json"))
    assert folders == [f"{ENV}/{a}/seed-{s}" for a in ("random", "sagg-riac") for s in (0, 1)]
    assert "sweep: 4 runs: 0 finished already, 0 to resume, 4 to start" in r.stdout
    assert r.stdout.count("done     ") == 4 and "\x1b[" not in r.stdout   # plain lines when not a terminal


def test_rerun_skips_finished_and_resumes_unfinished(small_sweep, tmp_path):
    file, root, _ = small_sweep
    copy = tmp_path / "runs"
    shutil.copytree(root, copy)
    resumed = copy / ENV / "sagg-riac" / "seed-1"
    for name in ("summary.json", *OUTPUTS, "learning_curves.png"):
        (resumed / name).unlink()
    (resumed / "checkpoints" / "ckpt-000000060.npz").unlink()          # as if killed after episode 40
    shutil.rmtree(copy / ENV / "random" / "seed-0")                    # as if never started
    r = cli("sweep", file, "--out", copy, "--jobs", "2")
    assert r.exit_code == 0, r.output
    assert "4 runs: 2 finished already, 1 to resume, 1 to start" in r.stdout
    assert "resumed from episode 40" in r.stdout
    for run in (resumed, copy / ENV / "random" / "seed-0"):
        original = root / run.relative_to(copy)
        for name in OUTPUTS:
            assert (run / name).read_bytes() == (original / name).read_bytes()
    r = cli("sweep", file, "--out", copy)
    assert r.exit_code == 0 and "4 finished already" in r.stdout


def test_changed_sweep_file_is_refused(small_sweep, tmp_path):
    file, root, _ = small_sweep
    changed = write(tmp_path, file.read_text().replace("episodes = 60", "episodes = 80"))
    r = cli("sweep", changed, "--out", root)
    assert r.exit_code == 2 and "was made with episodes = 60, not 80" in r.stderr


def test_sweep_on_a_dask_cluster(small_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    file, root, _ = small_sweep
    only_random = write(tmp_path, file.read_text().replace('["random", "sagg-riac"]', '["random"]')
                        .replace("seeds = [0, 1]", "seeds = [1]"))
    out = tmp_path / "cluster"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        r = cli("sweep", only_random, "--out", out, "--cluster", cluster.scheduler_address)
    assert r.exit_code == 0, r.output
    assert "on the Dask cluster tcp://127.0.0.1:" in r.stdout and r.stdout.count("done     ") == 1
    for name in OUTPUTS:
        rel = Path(ENV) / "random" / "seed-1" / name
        assert (out / rel).read_bytes() == (root / rel).read_bytes()


def test_a_cluster_that_does_not_answer_fails_fast(small_sweep, tmp_path):
    pytest.importorskip("distributed")
    file, _, _ = small_sweep
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    r = cli("sweep", file, "--out", tmp_path / "none", "--cluster", f"tcp://127.0.0.1:{port}", "--cluster-timeout", 1)
    assert time.monotonic() - t0 < 10
    assert r.exit_code == 2 and f"no Dask scheduler answered at tcp://127.0.0.1:{port} within 1 s" in r.stderr
    assert not (tmp_path / "none").exists()
