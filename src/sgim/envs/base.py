"""The environment contract.

An environment is non-rewarding and episodic (paper section 2.1).  It declares

* ``action_space``: the primitive action space A (an :class:`~sgim.spaces.ActionSpace` of R^p);
* ``outcome_spaces``: its named observable spaces Omega_i, in a fixed order;
* ``context_spaces``: named spaces of the context S observed at reset (e.g.
  object sizes), empty when the world always starts the same.

and implements

* ``reset(seed=None) -> context``: put the world in its initial state.  With a
  seed it (re)creates ``self.np_random``, the environment's only
  ``numpy.random.Generator``; the context ({name: array} over
  ``context_spaces``, empty when there are none) is what the robot observes
  before acting.
* ``execute(actions, record=False) -> Observation``: run a compound action
  ``[a_1 .. a_n]`` (an (n, p) array, any n >= 1) from the current state and
  observe every outcome space.  Invalid actions raise ``ValueError`` before
  anything moves.
* ``observe() -> Observation``: the outcomes of the current state without acting.
* ``execute_many(actions) -> (outcomes, changed)``: ``reset`` and ``execute`` each of a list of
  compound actions, as columns (a batch, ``learner.batch``); the default loops.
* ``record_episode(actions) -> Observation``: reset and execute with ``record=True``: the
  observation's ``trace`` holds what happened (paths, grabs, strokes, sounds, bodies), which
  :mod:`sgim.report.episodes` draws (an environment draws nothing).
* ``get_state() / set_state(state)``: what a checkpoint needs to continue
  identically (JSON-able values and numpy arrays).

Which observable spaces are tasks is the algorithm's business, not the
environment's.  Given the same seed and the same calls an environment returns
the same observations.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
import numpy as np

from ..spaces import ActionSpace, OutcomeSpace


@dataclass
class Observation:
    """What one episode produced.

    ``outcomes[name]``: the point reached in each outcome space (NaN where the
    space has no value this episode, e.g. no stroke was drawn).
    ``changed[name]``: whether that outcome differs from its value at reset;
    a learner only learns to control what it changed.
    ``trace``: environment-specific trajectories, filled when ``record=True``.
    """

    outcomes: dict[str, np.ndarray]
    changed: dict[str, bool]
    trace: dict = field(default_factory=dict)


def outcome_changed(value: np.ndarray, rest: np.ndarray) -> bool:
    """``changed`` of an outcome: it has a value (no NaN) that differs from its value at reset by more than 1e-9
    (any value differs from a NaN at reset).  Plain Python: outcomes are a few numbers, checked every episode."""
    changed = False
    for x, y in zip(np.ravel(value).tolist(), np.ravel(rest).tolist()):
        if x != x:
            return False
        if not abs(x - y) <= 1e-9:
            changed = True
    return changed


class Environment(ABC):
    """Base class of every sgim environment (see the module docstring for the contract)."""

    name: str = ""
    description: str = ""
    action_space: ActionSpace
    outcome_spaces: dict[str, OutcomeSpace]
    context_spaces: dict[str, OutcomeSpace] = {}

    def __init__(self) -> None:
        self.np_random = np.random.default_rng(0)

    @abstractmethod
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Return the world to its initial state and give the context {name: array}."""

    @abstractmethod
    def execute(self, actions: np.ndarray, record: bool = False) -> Observation:
        """Run a compound action from the current state and observe every outcome space."""

    @abstractmethod
    def observe(self) -> Observation:
        """The outcomes of the current state, as an empty compound action would leave them."""

    def execute_many(self, actions: list[np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``reset()`` then ``execute(a)`` for each compound action in turn (a batch of episodes,
        ``learner.batch``), as columns: ({space: (m, dim)}, {space: (m,) bool}).  An environment may do it
        in one vectorised pass with the same outcome distribution."""
        observations = []
        for a in actions:
            self.reset()
            observations.append(self.execute(a))
        outcomes = {k: np.array([o.outcomes[k] for o in observations], dtype=float).reshape(len(actions), s.dim)
                    for k, s in self.outcome_spaces.items()}
        return outcomes, {k: np.array([o.changed[k] for o in observations], dtype=bool) for k in self.outcome_spaces}

    def demonstrate(self, space: str, rng: np.random.Generator) -> np.ndarray:
        """A scripted compound action reaching a random reachable point of ``space`` (the
        environment's own solver: used for test goals and teachers)."""
        raise NotImplementedError(f"{type(self).__name__} has no scripted solver")

    def demonstrate_procedure(self, space: str, rng: np.random.Generator):
        """A scripted decomposition of a random reachable goal of ``space``: ``(Procedure, actions)``, the
        subgoals and the compound action that realises them (for procedure teachers).  ValueError for a
        space the environment does not decompose."""
        raise ValueError(f"{type(self).__name__} has no scripted procedure for {space!r}")

    def default_teachers(self) -> dict[str, dict]:
        """The teachers of this environment: {name: {"spaces": [...], "kinds": ["action"] or ["action",
        "procedure"] (where ``demonstrate_procedure`` decomposes the spaces), "demos": int, "cost": float}}
        (see :mod:`sgim.teachers`)."""
        return {}

    def record_episode(self, actions: np.ndarray) -> Observation:
        """``reset()`` then ``execute(actions, record=True)``: the episode with its trace (for drawing it)."""
        self.reset()
        return self.execute(actions, record=True)

    def get_state(self) -> dict:
        """Everything needed to continue identically after a checkpoint: JSON-able values and numpy arrays.

        The default holds the generator's state; an environment whose world
        persists across episodes (objects not put back at reset) adds it."""
        return {"np_random": self.np_random.bit_generator.state}

    def set_state(self, state: dict) -> None:
        """Inverse of :meth:`get_state`."""
        self.np_random.bit_generator.state = state["np_random"]

    # ------------------------------------------------------------------ helpers
    @property
    def space_names(self) -> list[str]:
        return list(self.outcome_spaces)

    def parameters(self) -> dict:
        """The environment's configurable parameters and their values (written to config.toml)."""
        return {}
