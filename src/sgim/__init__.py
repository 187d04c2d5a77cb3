"""sgim: robots that learn many control tasks of increasing complexity by intrinsic motivation.

The SGIM-SAHT framework (Nguyen, Duminy, Manoury, Duhaut, Buche, KI 2021): one
learner loop (:class:`Learner`) whose strategies, task set and hierarchy make
the algorithms (``sgim.algorithms``), on named environments (``sgim.envs``).

    >>> import sgim
    >>> learner = sgim.make_learner("sagg-riac", "arm-pen-joysticks", seed=0)
    >>> learner.run(500)                                    # doctest: +SKIP
    >>> scores = sgim.evaluate(learner, sgim.load_test_goals("arm-pen-joysticks"))

The public names are imported on first use (``import sgim`` itself loads
nothing heavy: the command line starts fast).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_PUBLIC = {
    "ALGORITHMS": "algorithms", "make_learner": "algorithms", "resolve_config": "algorithms",
    "ConfigError": "config",
    "ENVIRONMENTS": "envs", "Environment": "envs", "UnknownNameError": "envs", "make_env": "envs",
    "evaluate": "evaluation", "load_test_goals": ("evaluation", "load"),
    "RunFolderError": "experiments.run", "run_experiment": "experiments.run",
    "Learner": "learner",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    where = _PUBLIC.get(name)
    if where is None:
        raise AttributeError(f"module 'sgim' has no attribute {name!r}")
    module, attr = (where, name) if isinstance(where, str) else where
    value = getattr(importlib.import_module(f"sgim.{module}"), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
