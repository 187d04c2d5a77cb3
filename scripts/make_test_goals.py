"""Make the shipped test-goal sets: ``python scripts/make_test_goals.py [ENV ...]``.

For each environment (default: all built-in ones), ``sgim.evaluation.test_goals.make`` (the
scripted solver, or random exploration for an environment without one) with n = 100 goals
per space and seed 2024 at the default parameters, written to
``src/sgim/data/test_goals/<env>.npz``.  Rerunning it gives the same goals (to floating-point
rounding, 1e-15, when the kinematics code changes).
"""

import sys
from pathlib import Path

import numpy as np

from sgim.envs import ENVIRONMENTS, make_env
from sgim.evaluation.test_goals import DEFAULT_N, DEFAULT_SEED, make

out = Path(__file__).resolve().parent.parent / "src" / "sgim" / "data" / "test_goals"
for name in sys.argv[1:] or list(ENVIRONMENTS):
    goals = make(make_env(name), DEFAULT_N, DEFAULT_SEED)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / f"{name}.npz", **goals)
    print(name, {k: v.shape for k, v in goals.items()})
