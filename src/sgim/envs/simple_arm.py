"""``simple-arm``: the planar arm of explauto's ``simple_arm`` environment, 'low_dimensional' setup.

The peer library's reference task, for side-by-side benchmarks (benchmarks/vs_explauto.py).

Geometry
    3 revolute joints with relative angles ``q in [-max_angle, max_angle]^3``
    (``max_angle = pi/3``); the base is at (0, 0) and ``q = 0`` is the arm
    stretched along +x.  Link i points at ``theta_i = q_0 + ... + q_i`` and
    the link lengths decrease in the ratio ``length_ratio`` (3) from the base,
    normalised to sum 1: ``l_i = r^-i / sum_j r^-j``, i.e. (9, 3, 1) / 13, the
    base link the longest.

Primitive (p = 3)
    The joint angles of a posture.  A compound action visits its postures in
    turn; only the last one is observed.

Outcome space ``hand`` (2-D, x in [-0.5, 1], y in [-1, 1])
    ``hand = sum_i l_i (cos theta_i, sin theta_i) + N(0, noise^2 I)``
    with ``noise = 0.02``, drawn from ``self.np_random`` once per
    ``execute``, then clipped to the space's bounds (explauto's agent clips
    its percepts to the same bounds; the clip only acts near x = 1).
"""

from __future__ import annotations

import math
import numpy as np

from ..spaces import ActionSpace, OutcomeSpace
from ..config import between
from .base import EnvParam, Environment, Observation
from .kinematics import PlanarArm

HAND_LOW, HAND_HIGH = (-0.5, -1.0), (1.0, 1.0)   # explauto's s_mins, s_maxs of 'low_dimensional'


def link_lengths(n_joints: int, ratio: float) -> np.ndarray:
    """l_i = ratio^-i normalised to sum 1 (the base link is the longest for ratio > 1)."""
    lengths = float(ratio) ** -np.arange(int(n_joints), dtype=float)
    return lengths / lengths.sum()


class SimpleArm(Environment):
    """explauto's simple arm, 'low_dimensional' (see the module docstring)."""

    name = "simple-arm"
    description = "explauto's simple_arm (low_dimensional): 3 joints in [-pi/3, pi/3], noisy hand position"

    PARAMETERS = {
        "noise": EnvParam("sigma of the Gaussian noise on the observed hand position", between(0.0, 1.0)),
        "length_ratio": EnvParam("ratio of successive link lengths from the base (>= 1: the hand then stays in "
                                 "x >= -1/3)", between(1.0, 1e6)),
        "max_angle": EnvParam("joint limit in radians (<= pi/3: the hand then stays in its bounds)",
                              between(1e-6, float(np.pi / 3 + 1e-12))),
    }

    def __init__(self, noise: float = 0.02, length_ratio: float = 3.0, max_angle: float = np.pi / 3) -> None:
        super().__init__()
        self.noise = noise
        self.length_ratio = length_ratio
        self.max_angle = max_angle
        self.arm = PlanarArm(link_lengths(3, self.length_ratio), offset=np.zeros(3), scale=1.0)
        self.action_space = ActionSpace(-self.max_angle * np.ones(3), self.max_angle * np.ones(3))
        self.outcome_spaces = {
            "hand": OutcomeSpace(HAND_LOW, HAND_HIGH, name="hand", description="hand position (noisy)"),
        }
        self._lengths = tuple(self.arm.lengths.tolist())
        self._rest = self.forward(np.zeros(3))
        self.reset()

    def forward(self, q: np.ndarray) -> np.ndarray:
        """Noiseless hand position(s) for joint angles q: (..., 2)."""
        return self.arm.hand(np.asarray(q, dtype=float))

    def _hand_xy(self, q0: float, q1: float, q2: float) -> tuple[float, float]:
        """:meth:`forward` of one posture on Python floats (the per-episode path: no small-array overhead)."""
        l0, l1, l2 = self._lengths
        t1 = q0 + q1
        t2 = t1 + q2
        return (l0 * math.cos(q0) + l1 * math.cos(t1) + l2 * math.cos(t2),
                l0 * math.sin(q0) + l1 * math.sin(t1) + l2 * math.sin(t2))

    # ----------------------------------------------------------------- contract
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        super().reset(seed=seed)
        self.q = np.zeros(3)
        self._hand = self._rest.copy()
        return {}

    def execute(self, actions: np.ndarray, record: bool = False) -> Observation:
        actions = self.action_space.check_compound(actions)
        self.q = actions[-1].copy()
        x, y = self._hand_xy(*self.q.tolist())
        nx, ny = self.np_random.standard_normal(2).tolist()
        (x0, y0), (x1, y1) = HAND_LOW, HAND_HIGH
        self._hand = np.array([min(max(x + self.noise * nx, x0), x1), min(max(y + self.noise * ny, y0), y1)])
        trace = {"postures": actions.copy()} if record else {}
        return Observation({"hand": self._hand.copy()}, {"hand": self.changed(self._hand, self._rest)}, trace)

    def execute_many(self, actions: list[np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """:meth:`execute` of each compound action from the reset posture, in one vectorised pass: the last
        postures' forward kinematics and one (m, 2) noise draw (the same distribution as m calls)."""
        try:
            rows = np.concatenate(actions)   # (n_1 + ... + n_m, 3) when every action is an (n, 3) array
            if rows.ndim != 2 or rows.shape[1] != 3:
                raise ValueError
            lengths = [len(a) for a in actions]
            if min(lengths) < 1:
                raise ValueError
            rows = self.action_space.check_compound(rows)
        except ValueError:   # a single primitive of shape (3,), or a wrong action: each on its own
            checked = [self.action_space.check_compound(a) for a in actions]
            lengths = [len(a) for a in checked]
            rows = np.concatenate(checked)
        last = rows[np.cumsum(lengths) - 1]
        hand = self.forward(last) + self.noise * self.np_random.standard_normal((len(actions), 2))
        hand = np.clip(hand, HAND_LOW, HAND_HIGH)
        self.q, self._hand = last[-1].copy(), hand[-1].copy()
        return {"hand": hand}, {"hand": np.abs(hand - self._rest).max(axis=1) > self.change_tolerance}

    def observe(self) -> Observation:
        return Observation({"hand": self._hand.copy()}, {"hand": self.changed(self._hand, self._rest)})

    def demonstrate(self, space: str, rng: np.random.Generator) -> np.ndarray:
        """One posture uniform in the joint box: the reachable set of ``hand`` is its image."""
        if space != "hand":
            raise ValueError(f"unknown outcome space {space!r}; spaces: hand")
        return self.action_space.sample(rng, 1)
