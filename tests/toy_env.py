"""A toy environment whose task hierarchy is known: t <- (a, b) or (b, a); a, b <- primitives.

Two registers A and B, both 0.5 at reset.  A primitive (i, v) in [0, 1]^2
writes v into A when i < 0.5, into B otherwise.  Outcomes: a = A, b = B, and
t = (A, B) once both registers were written in the episode (NaN before).
So t needs two primitives, and only procedures writing both registers, (a, b)
or (b, a), decompose it; (a, a) and (b, b) never reach it.
"""

import numpy as np

from sgim.envs.base import Environment, Observation
from sgim.spaces import ActionSpace, OutcomeSpace


class Registers(Environment):
    name = "toy-registers"
    description = "toy: t = (a, b) needs both registers written"

    def __init__(self):
        super().__init__()
        self.action_space = ActionSpace(np.zeros(2), np.ones(2))
        self.outcome_spaces = {
            "a": OutcomeSpace([0.0], [1.0], name="a"),
            "b": OutcomeSpace([0.0], [1.0], name="b"),
            "t": OutcomeSpace([0.0, 0.0], [1.0, 1.0], name="t"),
        }
        self.reset()

    def reset(self, seed=None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.registers = np.array([0.5, 0.5])
        self.written = np.zeros(2, dtype=bool)
        return {}

    def execute(self, actions, record=False):
        for i, v in self.action_space.check_compound(actions):
            r = int(i >= 0.5)
            self.registers[r] = v
            self.written[r] = True
        return self.observe()

    def observe(self):
        out = {"a": self.registers[:1].copy(), "b": self.registers[1:].copy(),
               "t": self.registers.copy() if self.written.all() else np.full(2, np.nan)}
        return Observation(out, {"a": bool(self.written[0]), "b": bool(self.written[1]), "t": bool(self.written.all())})


class TaughtRegisters(Registers):
    """Registers with teachers: an action teacher for a and b, a procedure teacher for t."""

    def demonstrate(self, space, rng):
        v = rng.random()
        if space == "a":
            return np.array([[0.25, v]])
        if space == "b":
            return np.array([[0.75, v]])
        return self.demonstrate_procedure(space, rng)[1]

    def demonstrate_procedure(self, space, rng):
        from sgim.procedures import Procedure

        if space != "t":
            raise ValueError(f"no procedure for {space!r}")
        u, v = rng.random(2)
        return Procedure(("a", "b"), (np.array([u]), np.array([v]))), np.array([[0.25, u], [0.75, v]])

    def default_teachers(self):
        return {"registers": {"spaces": ["a", "b"], "kind": "action", "demos": 40, "cost": 5.0},
                "composer": {"spaces": ["t"], "kind": "procedure", "demos": 40, "cost": 5.0}}
