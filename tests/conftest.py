import numpy as np
import pytest

from sgim.envs import make_env


@pytest.fixture
def env():
    return make_env("arm-pen-joysticks")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


SMALL_SWEEP = """[sweep]
envs = ["arm-pen-joysticks"]
algorithms = ["random", "sagg-riac"]
seeds = [0, 1]
episodes = 60
eval_every = 60
checkpoint_every = 20
out = "runs"
"""


@pytest.fixture(scope="session")
def small_sweep(tmp_path_factory):
    """A finished 4-run sweep (2 algorithms x 2 seeds, 60 episodes) run by `sgim sweep --jobs 2`: (file, root, result)."""
    import subprocess
    import sys

    folder = tmp_path_factory.mktemp("sweep")
    file = folder / "small.toml"
    file.write_text(SMALL_SWEEP)
    r = subprocess.run([sys.executable, "-m", "sgim", "sweep", str(file), "--jobs", "2"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    return file, folder / "runs", r
