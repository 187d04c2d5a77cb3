"""Spaces: the primitive action space A, the outcome spaces Omega_i and points of the procedural space.

A :class:`Box` is an axis-aligned box ``[low, high]`` of R^dim.  Outcomes are
compared after normalisation to the unit box, ``u = (x - low) / (high - low)``,
so that spaces of different units and sizes weigh alike.

A :class:`Procedure` (w_1, ..., w_L) is a point of the procedural space
Omega_i1 x ... x Omega_iL (paper section 3.1): subgoals in named outcome spaces.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def norms(v: np.ndarray, axis: int = -1) -> np.ndarray:
    """Euclidean norms along ``axis``, ``sqrt(sum v^2)``: the numbers of ``np.linalg.norm(v, axis=axis)`` without
    its checks (hot paths take thousands of norms of a few rows)."""
    return np.sqrt(np.add.reduce(v * v, axis=axis))


@dataclass(frozen=True)
class Box:
    """An axis-aligned box of R^dim with bounds ``low`` and ``high``."""

    low: np.ndarray
    high: np.ndarray

    _checkpoint_transient = ("_range",)   # derived: recomputed when a checkpoint is loaded

    def __post_init__(self) -> None:
        low = np.asarray(self.low, dtype=float).reshape(-1)
        high = np.asarray(self.high, dtype=float).reshape(-1)
        if low.shape != high.shape or low.size == 0:
            raise ValueError(f"box bounds must be two non-empty vectors of one length, got {low.shape} and {high.shape}")
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
            raise ValueError(f"box bounds must be finite with high > low, got low={low}, high={high}")
        range_ = high - low
        for a in (low, high, range_):
            a.flags.writeable = False
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "_range", range_)

    def _checkpoint_restore(self) -> None:
        range_ = self.high - self.low
        range_.flags.writeable = False
        object.__setattr__(self, "_range", range_)

    @property
    def dim(self) -> int:
        return int(self.low.size)

    @property
    def range(self) -> np.ndarray:
        """``high - low`` (computed once, read-only)."""
        return self._range

    def normalise(self, x: np.ndarray) -> np.ndarray:
        """Map a point (or rows of points) of the box to the unit box."""
        return (np.asarray(x, dtype=float) - self.low) / self.range

    def denormalise(self, u: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`normalise`."""
        return self.low + np.asarray(u, dtype=float) * self.range

    def clip(self, x: np.ndarray) -> np.ndarray:
        return np.clip(x, self.low, self.high)

    def contains(self, x: np.ndarray) -> bool:
        x = np.asarray(x, dtype=float)
        return bool(x.shape[-1:] == (self.dim,) and np.all(np.isfinite(x)) and np.all((x >= self.low) & (x <= self.high)))

    def sample(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform point(s) of the box drawn from ``rng``."""
        size = (self.dim,) if n is None else (n, self.dim)
        return self.low + rng.random(size) * self.range


@dataclass(frozen=True)
class OutcomeSpace(Box):
    """An outcome space Omega_i: one named observable the robot may learn to control.

    ``description`` says in words what a point of the space is.
    """

    name: str = ""
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.name:
            raise ValueError("an outcome space needs a name")

    @property
    def diagonal(self) -> float:
        """Largest normalised distance in the space: sqrt(dim), the unit box's diagonal."""
        return float(np.sqrt(self.dim))


@dataclass(frozen=True)
class ActionSpace(Box):
    """The primitive action space A of R^p; a compound action is an (n, p) array of primitives."""

    def check_compound(self, actions: np.ndarray) -> np.ndarray:
        """Validate a compound action: returns it as a float (n, p) array with n >= 1.

        Raises ``ValueError`` naming the problem (wrong shape, NaN/inf, out of bounds).
        A single primitive of shape (p,) is accepted as n = 1.
        """
        a = np.array(actions, dtype=float)   # a copy: the caller's array is never returned
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != self.dim or a.shape[0] < 1:
            raise ValueError(f"a compound action must have shape (n, {self.dim}) with n >= 1, got {np.shape(actions)}")
        if ((a >= self.low) & (a <= self.high)).all():   # the usual case, in one pass (NaN fails it)
            return a
        if not np.all(np.isfinite(a)):
            raise ValueError("a compound action contains NaN or infinite values")
        if np.any(a < self.low - 1e-9) or np.any(a > self.high + 1e-9):
            raise ValueError(f"a compound action is outside the action bounds [{self.low.min()}, {self.high.max()}]")
        return np.clip(a, self.low, self.high)


@dataclass(frozen=True)
class Procedure:
    """Subgoals ``goals[i]`` (raw coordinates) in the outcome spaces ``spaces[i]``."""

    spaces: tuple[str, ...]
    goals: tuple[np.ndarray, ...]

    def __post_init__(self) -> None:
        if len(self.spaces) != len(self.goals):
            raise ValueError("a procedure needs one subgoal per space")
        if len(self.spaces) < 2:
            raise ValueError(f"a procedure has at least 2 subgoals, got {len(self.spaces)}")

    def check(self, spaces: dict) -> "Procedure":
        """Raise ValueError naming the first unknown space or misshapen subgoal."""
        for name, goal in zip(self.spaces, self.goals):
            if name not in spaces:
                raise ValueError(f"procedure: unknown outcome space {name!r}; spaces: {', '.join(spaces)}")
            if np.shape(goal) != (spaces[name].dim,):
                raise ValueError(f"procedure: a subgoal of {name!r} has {spaces[name].dim} coordinates, got {np.shape(goal)}")
        return self

    def __len__(self) -> int:
        return len(self.spaces)

    def label(self) -> str:
        """The spaces it uses, e.g. ``"pen,pen"`` (the key of the learned hierarchy)."""
        return ",".join(self.spaces)


def perturb_procedure(procedure: Procedure, spaces: dict, noise: float, rng: np.random.Generator) -> Procedure:
    """The same spaces, each subgoal moved by N(0, noise^2) in normalised units and clipped to the box."""
    goals = tuple(spaces[n].denormalise(np.clip(spaces[n].normalise(g) + rng.normal(0.0, noise, g.size), 0.0, 1.0))
                  for n, g in zip(procedure.spaces, procedure.goals))
    return Procedure(procedure.spaces, goals)
