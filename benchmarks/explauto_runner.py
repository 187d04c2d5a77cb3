"""Run explauto 1.4.0 on simple_arm 'low_dimensional' and print one JSON result (for benchmarks/vs_explauto.py).

Executed by the explauto venv's python, never imported by sgim (explauto is GPL):

    python explauto_runner.py --interest tree --seed 0 --goals goals.txt --checkpoints 100,500,1000,2000,10000

Goal babbling through explauto's own ``Experiment`` (agent produce, environment
update, agent perceive, with its logs), sensorimotor model
``nearest_neighbor`` 'default' (1-NN inverse model, explore noise
``sigma_explo_ratio = 0.1``: std 0.1 of each motor range), interest model
``tree`` or ``random`` 'default'.  explauto draws from numpy's global
generator, seeded here with ``numpy.random.seed(seed)``.  At each checkpoint
the 1-NN inverse model is tested without noise on every goal (explauto's
``Evaluation``, mode 'inverse': Euclidean distance between goal and the
environment's noisy hand); training time (wall clock and this process's
CPU time) excludes the evaluations.
"""

import argparse
import collections
import collections.abc
import json
import logging
import random
import sys

# explauto 1.4.0 predates Python 3.10, where these aliases left the collections module
for _name in ("MutableMapping", "Mapping", "MutableSequence", "Sequence", "Iterable", "Callable"):
    if not hasattr(collections, _name):
        setattr(collections, _name, getattr(collections.abc, _name))

import numpy as np  # noqa: E402

from checkpoints import timed_checkpoints  # noqa: E402  (beside this file)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--interest", choices=("tree", "random"), required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--goals", required=True, help="text file of test goals, one 'x y' a line")
    p.add_argument("--checkpoints", required=True, help="comma-separated iteration counts, increasing")
    args = p.parse_args()
    checkpoints = [int(c) for c in args.checkpoints.split(",")]
    goals = np.loadtxt(args.goals, ndmin=2)

    logging.disable(logging.WARNING)          # 'not bootstrapped yet' warnings of the first iterations
    import explauto
    from explauto.evaluation import Evaluation
    from explauto.experiment import Experiment, make_settings

    random.seed(args.seed)
    np.random.seed(args.seed)
    settings = make_settings(environment="simple_arm", environment_config="low_dimensional", babbling_mode="goal",
                             interest_model=args.interest, sensorimotor_model="nearest_neighbor")
    expe = Experiment.from_settings(settings)
    evaluation = Evaluation(expe.ag, expe.env, goals, mode="inverse")
    out = timed_checkpoints(expe.run, lambda: np.mean(evaluation.evaluate()), checkpoints)
    json.dump({"library": "explauto", "version": explauto.__version__, "interest": args.interest,
               "seed": args.seed, "checkpoints": out,
               "python": sys.version.split()[0], "numpy": np.__version__}, sys.stdout)
    print()


if __name__ == "__main__":
    main()
