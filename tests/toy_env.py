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
        from sgim.spaces import Procedure

        if space != "t":
            raise ValueError(f"no procedure for {space!r}")
        u, v = rng.random(2)
        return Procedure(("a", "b"), (np.array([u]), np.array([v]))), np.array([[0.25, u], [0.75, v]])

    def default_teachers(self):
        return {"registers": {"spaces": ["a", "b"], "kinds": ["action"], "demos": 40, "cost": 5.0},
                "composer": {"spaces": ["t"], "kinds": ["procedure"], "demos": 40, "cost": 5.0}}


class Chain(Environment):
    """A toy whose model hierarchy is known: a <- primitives, b <- a, and an irrelevant noisy space.

    a point a in [0, 1]^2, drawn uniformly in [0.1, 0.9]^2 at each reset; a primitive u in [-1, 1]^2 moves it
    to clip(a + g u, 0, 1) with gain g = 0.1, or -0.1 when the context ``mode`` (observed at reset) is 1;
    b = 0.5 - 0.45 cos(2 pi a) (elementwise) follows a; ``noise`` is redrawn uniformly at every primitive.
    ``mode`` is 0 at the first ``switch`` resets, then 0 or 1 at random (never 1 when ``switch`` is None).

    So one primitive moves a by g u (a change model without context, until mode varies: then the context
    ``mode`` is needed), b is a function of a's value (b <- a, a value model; what a primitive does to b
    depends on where a is, even its sign, and averages to nothing), and nothing predicts noise.
    """

    name = "toy-chain"
    description = "toy: a <- primitives, b = a^2 <- a, noise"

    def __init__(self, switch: int | None = None):
        super().__init__()
        self.switch = switch
        self.action_space = ActionSpace(-np.ones(2), np.ones(2))
        self.outcome_spaces = {
            "a": OutcomeSpace([0.0, 0.0], [1.0, 1.0], name="a"),
            "b": OutcomeSpace([0.0, 0.0], [1.0, 1.0], name="b"),
            "noise": OutcomeSpace([0.0], [1.0], name="noise"),
        }
        self.context_spaces = {"mode": OutcomeSpace([0.0], [1.0], name="mode")}
        self.resets = 0
        self.reset(seed=0)

    def parameters(self):
        return {"switch": self.switch}

    def reset(self, seed=None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.resets += 1
        varies = self.switch is not None and self.resets > self.switch
        self.mode = float(self.np_random.integers(2)) if varies else 0.0
        self.a = 0.1 + 0.8 * self.np_random.random(2)
        self.noise = self.np_random.random(1)
        self.start = self._outcomes()
        return {"mode": np.array([self.mode])}

    def _outcomes(self):
        return {"a": self.a.copy(), "b": _b(self.a), "noise": self.noise.copy()}

    def execute(self, actions, record=False):
        g = -0.1 if self.mode else 0.1
        for u in self.action_space.check_compound(actions):
            self.a = np.clip(self.a + g * u, 0.0, 1.0)
            self.noise = self.np_random.random(1)
        return self.observe()

    def observe(self):
        out = self._outcomes()
        return Observation(out, {k: bool(np.any(np.abs(out[k] - self.start[k]) > 1e-9)) for k in out})

    def get_state(self):
        return {"np_random": self.np_random.bit_generator.state, "resets": self.resets, "a": self.a.copy(),
                "noise": self.noise.copy(), "mode": self.mode, "start_a": self.start["a"],
                "start_noise": self.start["noise"]}

    def set_state(self, state):
        self.np_random.bit_generator.state = state["np_random"]
        self.resets, self.mode = int(state["resets"]), float(state["mode"])
        self.a, self.noise = np.array(state["a"]), np.array(state["noise"])
        self.start = {"a": np.array(state["start_a"]), "b": _b(np.array(state["start_a"])),
                      "noise": np.array(state["start_noise"])}


def _b(a):
    return 0.5 - 0.45 * np.cos(2 * np.pi * a)


class Slide(Chain):
    """Chain whose context also holds where a starts (``a_start``); with ``frame``, a is observed relative to it
    (``context_frames``), and what a primitive does to it depends on no context (S_T empty)."""

    name = "toy-slide"
    description = "toy: Chain with a's start as context"

    def __init__(self, frame: bool = True):
        self.frame = frame
        super().__init__()
        self.context_spaces = {**self.context_spaces, "a_start": OutcomeSpace([0.0, 0.0], [1.0, 1.0], name="a_start")}
        if frame:
            self.context_frames = {"a": "a_start"}
            self.model_context = {"a": ()}

    def parameters(self):
        return {"frame": self.frame}

    def reset(self, seed=None):
        context = super().reset(seed)
        return {**context, "a_start": self.a.copy()}
