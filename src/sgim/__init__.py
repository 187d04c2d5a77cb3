"""sgim: robots that learn many control tasks of increasing complexity by intrinsic motivation.

The SGIM-SAHT framework (Nguyen, Duminy, Manoury, Duhaut, Buche, KI 2021): one
learner loop (:class:`Learner`) whose strategies, task set and hierarchy make
the algorithms (``sgim.algorithms``), on named environments (``sgim.envs``).

    >>> import sgim
    >>> learner = sgim.make_learner("sagg-riac", "arm-pen-joysticks", seed=0)
    >>> learner.run(500)                                    # doctest: +SKIP
    >>> scores = sgim.evaluate(learner, sgim.load_test_goals("arm-pen-joysticks"))
"""

from .algorithms import ALGORITHMS, make_learner, resolve_config
from .config import ConfigError
from .envs import ENVIRONMENTS, Environment, UnknownNameError, make_env
from .evaluation import evaluate
from .evaluation import load as load_test_goals
from .experiments.run import RunFolderError, run_experiment
from .learner import Learner

__version__ = "0.1.0"

__all__ = [
    "ALGORITHMS", "ENVIRONMENTS", "ConfigError", "Environment", "Learner", "RunFolderError", "UnknownNameError",
    "evaluate", "load_test_goals", "make_env", "make_learner", "resolve_config", "run_experiment",
]
