"""Checkpoints: strict round trips of the learner, safe loading, corruption, and runs killed with SIGKILL."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from sgim import make_learner
from sgim.store import checkpoint as ck
from sgim.experiments.run import TIMINGS, run_experiment
from sgim.interest import Region

ENV = "arm-pen-joysticks"
RUN = dict(episodes=300, seed=1, eval_every=150, checkpoint_every=50)
OUTPUTS = ("episodes.parquet", "metrics.parquet")


def sgim(*args):
    return subprocess.run([sys.executable, "-m", "sgim", *map(str, args)], capture_output=True, text=True)


def killed_after_first_checkpoint(args, out: Path, jitter: float) -> subprocess.Popen:
    """``python -m sgim *args`` SIGKILLed at a random moment up to ``jitter`` s after its first checkpoint in
    ``out`` appears (waited for up to 60 s): the ended process."""
    proc = subprocess.Popen([sys.executable, "-m", "sgim", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not list((out / "checkpoints").glob("ckpt-*.npz")) and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(float(np.random.default_rng().uniform(0, jitter)))
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return proc


def sgim_here(*args):
    """The CLI in this process (no interpreter start-up): exit_code, stdout, stderr."""
    from typer.testing import CliRunner

    from sgim.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


def memory_columns(learner):
    m = learner.memory
    n = m.n
    cols = {name: getattr(m, name)[:n] for name in ("actions", "n_primitives", "strategy", "teacher", "task",
                                                    "goal", "competence")}
    for k in m.names:
        cols[f"outcome/{k}"] = m.outcomes[k][:n]
        cols[f"changed/{k}"] = m.changed[k][:n]
        idx = m.index[k]
        cols[f"index/{k}/points"] = idx.points[: idx.n]
        cols[f"index/{k}/ids"] = idx.ids[: idx.n]
        cols[f"index/{k}/n_tree"] = np.array([idx.n_tree])
    return cols


def assert_same_learner(a, b):
    assert a.episode == b.episode
    ca, cb = memory_columns(a), memory_columns(b)
    assert ca.keys() == cb.keys()
    for k in ca:
        assert np.array_equal(ca[k], cb[k], equal_nan=True), k
    assert_same_structure(a.interest, b.interest)
    for name in ("rng_select", "rng_explore"):
        assert getattr(a, name).bit_generator.state == getattr(b, name).bit_generator.state
    assert_same_structure(a.env.get_state(), b.env.get_state())


def assert_same_structure(x, y):
    """Equal object graphs: the same checkpoint tree and the same arrays."""
    tx, ax = ck.encode(x)
    ty, ay = ck.encode(y)
    assert tx == ty and ax.keys() == ay.keys()
    assert all(np.array_equal(ax[k], ay[k], equal_nan=True) for k in ax)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    path = tmp_path_factory.mktemp("ck") / "learner.npz"
    learner = make_learner("sagg-riac", ENV, seed=4).run(400)
    ck.save(path, {"learner": learner})
    return path


def test_round_trip_continues_exactly(saved):
    """N episodes, checkpoint, restore, M more == N + M uninterrupted: memory, interest map, next draws."""
    straight = make_learner("sagg-riac", ENV, seed=4).run(600)
    restored = ck.load(saved)[0]["learner"]
    assert restored.episode == 400
    restored.run(200)
    assert_same_learner(straight, restored)
    assert straight.rng_select.random(5).tolist() == restored.rng_select.random(5).tolist()
    assert straight.rng_explore.normal(size=3).tolist() == restored.rng_explore.normal(size=3).tolist()
    goals = np.random.default_rng(0).random((20, 2))
    assert np.array_equal(straight.memory.best_means("pen", goals, 8, 1.2)[0],
                          restored.memory.best_means("pen", goals, 8, 1.2)[0])


@pytest.mark.parametrize("algo, env", [(a, ENV) for a in ("random", "sgim-acts", "im-pb", "sgim-pb")]
                         + [("im-pb", "arm-sounds"), ("im-pb", "mobile-push")])
def test_every_algorithm_and_environment_round_trips(algo, env):
    """The generic serializer covers every learner the algorithms build (teachers, procedures, physics worlds)."""
    few = ("hand", "pen", "joystick", "drawing", "character") if algo in ("sgim-acts", "sgim-pb") else ()
    overrides = {f"teacher.{n}_teacher.demos": 10 for n in few}
    straight = make_learner(algo, env, seed=2, overrides=overrides).run(50)
    restored = ck.decode(*ck.encode(make_learner(algo, env, seed=2, overrides=overrides).run(30)))
    restored.run(20)
    assert_same_learner(straight, restored)


def test_chime_round_trip_past_its_models_trees():
    """CHIME's model data search an NNIndex (a k-d tree over the first points and a buffer of the newest): a
    checkpoint keeps the points the tree was built on, so the restored learner asks the same tree, and its
    cached local fits (were the tree rebuilt over other rows, the runs would part)."""
    straight = make_learner("chime", "mobile-push", seed=5).run(200)
    cut = make_learner("chime", "mobile-push", seed=5).run(130)
    assert any(0 < m.data.index.n_tree < m.data.index.n for m in cut.models.models)
    restored = ck.decode(*ck.encode(cut))
    restored.run(70)
    assert np.array_equal(straight.memory.actions[:200], restored.memory.actions[:200])
    assert_same_learner(straight, restored)


def test_round_trip_in_a_fresh_process(saved, tmp_path):
    code = ("import sys, numpy as np; from sgim.store import checkpoint as ck; "
            "l = ck.load(sys.argv[1])[0]['learner'].run(200); m = l.memory; "
            "np.savez(sys.argv[2], actions=m.actions[:m.n], goal=m.goal[:m.n], draw=l.rng_select.random(4))")
    r = subprocess.run([sys.executable, "-c", code, saved, tmp_path / "o.npz"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    here = ck.load(saved)[0]["learner"].run(200)
    with np.load(tmp_path / "o.npz") as o:
        assert np.array_equal(o["actions"], here.memory.actions[:600])
        assert np.array_equal(o["goal"], here.memory.goal[:600], equal_nan=True)
        assert np.array_equal(o["draw"], here.rng_select.random(4))


def test_shared_references_stay_shared(saved):
    learner = ck.load(saved)[0]["learner"]
    assert learner.interest.rng is learner.rng_select
    assert learner._goalless == [] and next(iter(learner.strategies.values())) is not None
    assert max(len(part.leaves) for part in learner.interest.tasks.values()) > 1
    weights = learner.interest.weights
    for task, part in learner.interest.tasks.items():
        for leaf in part.leaves:
            assert part.root.leaf_for(leaf.lo + 1e-9) is leaf
            assert weights.owner[leaf.slot] == (task, leaf, 0)
    # an index rebuilt its cKDTree over the same points
    idx = learner.memory.index["hand"]
    assert idx.tree is not None and idx.tree.n == idx.n_tree


def test_every_structural_kind_round_trips():
    lst = [1, 2]
    rng = np.random.Generator(np.random.MT19937(3))
    ro = np.arange(4.0)
    ro.flags.writeable = False
    region = Region(np.zeros(2), np.ones(2), 1)
    root = {
        "tuple_keys": {("a", "b"): 1, ("c", "d"): [lst, lst]},
        "floats": [float("nan"), float("inf"), -0.0, 1e-300, 0.1],
        "np_scalars": [np.float64(0.5), np.int16(-3), np.bool_(True), np.float32(1.25)],
        "sets": ({"x", "y"}, frozenset({1, 2})),
        "ro": ro, "fortran": np.asfortranarray(np.arange(600.0).reshape(20, 30)), "empty": np.zeros((0, 3)),
        "big": np.arange(1000, dtype=np.int32), "rng": rng, "rng_again": rng, "seq": np.random.SeedSequence(5).spawn(2)[1],
        "path": Path("/tmp/x"), "bytes": b"\x00\x01", "dtype": np.dtype("int16"), "region": region, "lo": region.lo,
    }
    cyc: list = []
    cyc.append(cyc)
    root["cycle"] = cyc
    x, y = np.ones(2), np.zeros(2)
    root["packed"], root["x_after"] = [x, y, np.full(2, 7.0)], x          # a list of small arrays: one block
    root["x_before"], root["unpacked"] = y, [np.ones(3), y]
    back = ck.decode(*ck.encode(root))
    assert back["tuple_keys"][("c", "d")][0] is back["tuple_keys"][("c", "d")][1]
    f = back["floats"]
    assert np.isnan(f[0]) and f[1] == float("inf") and str(f[2]) == "-0.0" and f[3:] == [1e-300, 0.1]
    assert [type(x) for x in back["np_scalars"]] == [np.float64, np.int16, np.bool_, np.float32]
    assert back["np_scalars"][3] == np.float32(1.25)
    assert back["sets"] == ({"x", "y"}, frozenset({1, 2}))
    assert not back["ro"].flags.writeable and back["fortran"].flags.f_contiguous
    assert np.array_equal(back["fortran"], root["fortran"]) and back["empty"].shape == (0, 3)
    assert back["big"].dtype == np.int32 and np.array_equal(back["big"], root["big"])
    assert back["rng"] is back["rng_again"] and back["rng"].random() == rng.random()
    assert back["seq"].generate_state(2).tolist() == root["seq"].generate_state(2).tolist()
    assert back["path"] == Path("/tmp/x") and back["bytes"] == b"\x00\x01" and back["dtype"] == np.int16
    assert back["lo"] is back["region"].lo and isinstance(back["region"], Region)
    assert back["cycle"][0] is back["cycle"]
    assert back["x_after"] is back["packed"][0] and back["packed"][1] is back["x_before"] is back["unpacked"][1]
    assert [a.tolist() for a in back["packed"]] == [[1, 1], [0, 0], [7, 7]]
    back["packed"][0][0] = 5.0
    assert back["packed"][1][0] == 0.0                                        # independent arrays, not views
    tree, _ = ck.encode(root)
    assert "$arrays" in tree["$dict"]["packed"]


@pytest.mark.parametrize("node", [
    {"$obj": "os:system", "attrs": {}},
    {"$obj": "subprocess:Popen", "attrs": {}},
    {"$func": "builtins:eval"},
    {"$obj": "sgim.store.checkpoint:os", "attrs": {}},       # a module attribute that is not an sgim class
    {"$func": "sgim.__builtins__:eval"},
    {"$bitgen": "RandomState", "state": {}},
])
def test_loading_refuses_anything_but_sgim_classes(node):
    with pytest.raises(ck.CheckpointError, match="refusing|cannot restore"):
        ck.decode({"$dict": {"x": node}}, {})


def test_unstructural_objects_are_refused_with_their_path():
    learner = make_learner("random", ENV, seed=0)
    learner.hook = lambda: 1
    with pytest.raises(ck.CheckpointError, match="cannot checkpoint /learner/hook: a builtins.function|/learner/hook"):
        ck.encode({"learner": learner})
    with pytest.raises(ck.CheckpointError, match="array of Python objects"):
        ck.encode(np.array([object()]))


def _rewrite(path: Path, dst: Path, *, version=None, corrupt_array=False):
    with np.load(path) as z:
        members = {k: z[k].copy() for k in z.files}
    manifest = json.loads(members["__manifest__"].tobytes())
    if version is not None:
        manifest["version"] = version
    members["__manifest__"] = np.frombuffer(json.dumps(manifest).encode(), dtype=np.uint8)
    if corrupt_array:
        key = next(k for k in members if k.startswith("learner/memory/actions"))
        members[key].reshape(-1)[7] += 1.0
    with open(dst, "wb") as f:
        np.savez(f, **members)


def test_corruption_and_versions_are_detected(saved, tmp_path):
    truncated = tmp_path / "t.npz"
    truncated.write_bytes(saved.read_bytes()[: saved.stat().st_size // 2])
    with pytest.raises(ck.CorruptCheckpointError):
        ck.load(truncated)
    altered = tmp_path / "a.npz"
    _rewrite(saved, altered, corrupt_array=True)       # a valid zip whose content no longer matches its sha256
    with pytest.raises(ck.CorruptCheckpointError, match="checksum"):
        ck.load(altered)
    flipped = tmp_path / "f.npz"
    data = bytearray(saved.read_bytes())
    data[len(data) // 3] ^= 0xFF
    flipped.write_bytes(bytes(data))
    with pytest.raises(ck.CorruptCheckpointError):
        ck.load(flipped)
    future = tmp_path / "v.npz"
    _rewrite(saved, future, version=99)
    with pytest.raises(ck.CheckpointVersionError, match="version 99.*reads version 1 only"):
        ck.load(future)
    assert zipfile.is_zipfile(saved) and "__tree__.npy" in zipfile.ZipFile(saved).namelist()


# ------------------------------------------------------------------ whole runs
@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    run_experiment(ENV, "sagg-riac", out=out, **RUN)
    return out


def assert_same_run(a: Path, b: Path):
    for name in OUTPUTS:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    for s in (sa, sb):
        for k in TIMINGS:
            s.pop(k)
    assert sa == sb


def test_checkpoints_kept_and_readable(reference):
    files = sorted(p.name for p in (reference / "checkpoints").iterdir())
    assert files == ["ckpt-000000250.npz", "ckpt-000000300.npz"]
    meta = ck.read_manifest(reference / "checkpoints" / files[-1])["meta"]
    assert meta["episode"] == 300 and meta["algorithm"] == "sagg-riac"


def test_sigkill_at_a_random_moment_then_resume_is_identical(reference, tmp_path):
    out = tmp_path / "killed"
    args = ["run", "--env", ENV, "--algo", "sagg-riac", "--out", out, "--quiet",
            *[x for k, v in RUN.items() for x in (f"--{k.replace('_', '-')}", v)]]
    proc = killed_after_first_checkpoint(args, out, 0.8)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "summary.json").exists(), "the run finished before it was killed"
    r = sgim(*args, "--resume")
    assert r.returncode == 0, r.stderr
    assert "resumed from the checkpoint of episode" in r.stdout
    assert_same_run(reference, out)
    assert not list(out.rglob(".*.tmp"))
    r = sgim_here(*args, "--resume")
    assert r.exit_code == 0 and "already finished" in r.stdout


def _unfinished_copy(reference: Path, dst: Path) -> Path:
    shutil.copytree(reference, dst)
    for name in ("summary.json", *OUTPUTS, "learning_curves.png"):
        (dst / name).unlink()
    return dst


@pytest.mark.parametrize("damage", ["truncate", "checksum"])
def test_corrupted_newest_checkpoint_falls_back_to_the_previous(reference, tmp_path, damage):
    out = _unfinished_copy(reference, tmp_path / "run")
    newest = out / "checkpoints" / "ckpt-000000300.npz"
    if damage == "truncate":
        newest.write_bytes(newest.read_bytes()[:1000])
    else:
        _rewrite(newest, newest, corrupt_array=True)
    said = []
    result = run_experiment(ENV, "sagg-riac", out=out, resume=True, notify=said.append, **RUN)
    assert result.resumed_from == 250
    assert len(said) == 1 and "ckpt-000000300.npz is corrupted" in said[0] and "\n" not in said[0]
    assert_same_run(reference, out)


def test_resume_refusals(reference, tmp_path):
    base = ["run", "--env", ENV, "--algo", "sagg-riac", "--quiet", *[x for k, v in RUN.items()
                                                                     for x in (f"--{k.replace('_', '-')}", v)]]
    r = sgim_here(*base, "--out", reference)
    assert r.exit_code == 2 and "exists and is not empty" in r.stderr
    other = [x if x != "300" else "400" for x in map(str, base)]
    r = sgim_here(*other, "--out", reference, "--resume")
    assert r.exit_code == 2 and "was made with episodes = 300, not 400" in r.stderr
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    r = sgim_here(*base, "--out", tmp_path / "other", "--resume")
    assert r.exit_code == 2 and "is not a run folder" in r.stderr
    assert [p.name for p in (tmp_path / "other").iterdir()] == ["notes.txt"]
    out = _unfinished_copy(reference, tmp_path / "future")
    for p in (out / "checkpoints").iterdir():
        _rewrite(p, p, version=2)
    r = sgim_here(*base, "--out", out, "--resume")
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "checkpoint format version 2" in r.stderr and "refusing to resume" in r.stderr
    assert not (out / "summary.json").exists()


def test_a_checkpoint_of_an_older_layout_is_refused_in_one_line():
    """A learner saved before the interest map became one partition per task (no ``state_version``; regions
    with ``goals``) is refused with one CheckpointError line, not restored half-way."""
    tree, arrays = ck.encode(make_learner("sagg-riac", ENV, seed=1).run(30))
    del tree["attrs"]["state_version"]
    with pytest.raises(ck.CheckpointError, match="state layout 1, this sgim reads layout 4") as e:
        ck.decode(tree, arrays)
    assert "\n" not in str(e.value)
    tree["attrs"]["state_version"] = 2            # before H per task (a task set that grows keeps its H)
    with pytest.raises(ck.CheckpointError, match="state layout 2, this sgim reads layout 4"):
        ck.decode(tree, arrays)
    tree["attrs"]["state_version"] = 3            # before action-space exploration was chosen in the regions
    with pytest.raises(ck.CheckpointError, match="state layout 3, this sgim reads layout 4"):
        ck.decode(tree, arrays)
    from sgim.store import tree as layout

    layout._hook_for(None)
    hooks = list(layout.HOOKS)
    layout.HOOKS[:] = [h for h in hooks if h.name != "interest_partition"]   # regions as objects, as once saved
    try:
        tree, arrays = ck.encode(make_learner("sagg-riac", ENV, seed=1).run(30))
    finally:
        layout.HOOKS[:] = hooks
    assert _regions(ck.decode(tree, arrays).interest) == _regions(ck.decode(*ck.encode(ck.decode(tree, arrays))).interest)
    text = json.dumps(tree).replace('"rows":', '"goals":', 1)
    with pytest.raises(ck.CheckpointError, match="has no attribute 'goals' in this sgim") as e:
        ck.decode(json.loads(text), arrays)
    assert "\n" not in str(e.value)


def _regions(imap):
    """Every region of every partition, field by field, in pre-order; and each partition's leaves."""
    out = []
    for task, part in imap.tasks.items():
        stack = [part.root]
        while stack:
            r = stack.pop()
            out.append((task, r.lo.tolist(), r.hi.tolist(), r.volume, r.split_dim, r.slot, r.n,
                        None if r.rows is None else r.rows[: r.n].tolist(), None if r.recent is None else r.recent.tolist(),
                        r.counts, r.interest, r.split_value if r.split_dim >= 0 else None))
            stack.extend(r.children or ())
        out.append((task, part.strategies, part.active, [(r.lo.tolist(), r.hi.tolist()) for r in part.leaves]))
    return out


def test_an_interest_partition_is_saved_flat_and_restored_region_by_region():
    """A task's partition is one hook node of flat arrays (not 10^4 objects); restored, every region has the
    same box, cut, slot, points, windows and interests, and the list of leaves is the tree's own regions."""
    from sgim.store.tree import _hook_named

    learner = make_learner("sagg-riac", ENV, seed=1).run(600)
    assert sum(len(p.leaves) for p in learner.interest.tasks.values()) > 10
    tree, arrays = ck.encode(learner)
    assert json.dumps(tree).count('"$hook": "interest_partition"') == len(learner.interest.tasks)
    back = ck.decode(tree, arrays)
    assert _regions(back.interest) == _regions(learner.interest)
    for part in back.interest.tasks.values():
        stack, found = [part.root], set()
        while stack:
            r = stack.pop()
            stack.extend(r.children or ())
            found |= {id(r)} if r.children is None else set()
        assert {id(r) for r in part.leaves} == found
    part = next(p for p in learner.interest.tasks.values() if len(p.leaves) > 2)
    from sgim.interest.state import partition_state

    state = partition_state(part)
    for bad in (dict(state, leaves=state["leaves"][:-1]), dict(state, split=state["split"][:-1]),
                dict(state, leaves=[0] * len(state["leaves"])), dict(state, rows=state["rows"][1:])):
        with pytest.raises(ck.CorruptCheckpointError, match="interest map's partition") as e:
            _hook_named("interest_partition").load(bad)
        assert "\n" not in str(e.value)
