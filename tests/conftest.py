import numpy as np
import pytest

from sgim.envs import make_env


@pytest.fixture
def env():
    return make_env("arm-pen-joysticks")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
