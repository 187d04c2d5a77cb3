"""Setup1 ``arm-pen-joysticks``: a planar arm, a pen on a sheet of paper, two joysticks and a video-game character.

The paper's Fig. 1 (Duminy et al.).  All lengths are in metres-like units.

Geometry
    A 3-joint planar arm with its base at (0, 0) and links (0.4, 0.35, 0.25)
    (sum 1), so the hand reaches the unit disc.  Joint angles are relative;
    an action posture ``a in [-1, 1]^3`` gives ``q = (pi/2, 0, 0) + pi * a``,
    so ``a = 0`` is the rest posture, arm straight up, hand at (0, 1).

Primitive (p = 6)
    ``(a_via, a_end)``: the joints move linearly from the current posture
    through the via posture to the end posture, ``steps`` samples per phase
    (default 40).  The next primitive of a compound action starts where this
    one ended; every episode starts at rest.

Objects, grab and release
    * the pen, at (0, 0.55) at reset, lying on the paper ``[-0.3, 0.3] x [0.35, 0.75]``;
    * joystick 1 with its base at (-0.6, 0.3), joystick 2 at (0.6, 0.3); a
      knob moves in a disc of radius ``joystick_range`` (0.1) around its base.

    The hand grabs the first object its path passes within ``grab_radius``
    (0.05) of: segment-to-point distances along the sampled hand path, so no
    pass is missed between samples.  It holds one object at a time and
    releases it at the end of the primitive; the object stays where released.
    A held pen follows the hand; a held knob follows the hand's projection on
    its disc.  A pen released under the hand is picked up again by the next
    primitive (the fingers are still around it); a knob that was let go is
    only grabbed again once the hand has left it and come back.

Outcome spaces (at the end of the episode)
    ============ === ==============================================================
    hand          2  hand position, in [-r, r]^2 (r the reach, the sum of the lengths: 1)
    pen           2  pen position, in [-r, r]^2
    drawing       4  first and last point of the last stroke: a stroke is a pen move
                     (grab to release, one primitive) that starts and ends on the paper;
                     NaN when none was drawn
    joystick1     2  knob tilt (knob - base) / joystick_range, in [-1, 1]^2
    joystick2     2  idem for joystick 2
    character     2  (joystick1 tilt x, joystick2 tilt y): joystick 1 drives the
                     character horizontally, joystick 2 vertically, in [-1, 1]^2
    ============ === ==============================================================

So the hierarchy is hand <- primitives; pen, joystick1, joystick2 <- hand;
drawing <- (pen, pen); character <- (joystick1, joystick2).
"""

from __future__ import annotations

import numpy as np

from ..spaces import ActionSpace, OutcomeSpace, norms
from ..config import ConfigError, between, box, each
from .base import EnvParam, Environment, Observation, teacher
from .kinematics import PlanarArm, grab, uniform_disc

_SPACES = ("hand", "pen", "drawing", "joystick1", "joystick2", "character")
_MUST_ENTER = (False, True, True)   # pen, joystick 1, joystick 2: a released knob is only re-grabbed after leaving it


class ArmPenJoysticks(Environment):
    """Setup1 (see the module docstring for geometry, grab rule and outcome spaces)."""

    name = "arm-pen-joysticks"
    description = "Setup1: 3-joint arm, pen on paper, two joysticks driving a video-game character (6 outcome spaces)"

    PARAMETERS = {
        "grab_radius": EnvParam("the hand grabs the first object its path passes within this distance of",
                                between(1e-6, 1.0)),
        "steps": EnvParam("samples of the hand path per phase of a primitive (via, then end)", between(2, 10_000)),
        "joystick_range": EnvParam("radius of the disc a joystick's knob moves in", between(1e-6, 1.0)),
        "lengths": EnvParam("the arm's three link lengths, from the base (the reach is their sum)",
                            each(between(1e-3, 10.0))),
        "pen": EnvParam("the pen's position at reset (within the reach)"),
        "paper": EnvParam("the sheet of paper (x0, y0, x1, y1), within the reach", box()),
        "joystick1": EnvParam("joystick 1's base (x axis of the character), within the reach"),
        "joystick2": EnvParam("joystick 2's base (y axis of the character), within the reach"),
    }

    def __init__(
        self,
        grab_radius: float = 0.05,
        steps: int = 40,
        joystick_range: float = 0.1,
        lengths: tuple[float, float, float] = (0.4, 0.35, 0.25),
        pen: tuple[float, float] = (0.0, 0.55),
        paper: tuple[float, float, float, float] = (-0.3, 0.35, 0.3, 0.75),
        joystick1: tuple[float, float] = (-0.6, 0.3),
        joystick2: tuple[float, float] = (0.6, 0.3),
    ) -> None:
        super().__init__()
        reach = float(sum(lengths))
        x0, y0, x1, y1 = paper
        places = {"pen": (pen, [pen]), "joystick1": (joystick1, [joystick1]), "joystick2": (joystick2, [joystick2]),
                  "paper": (paper, [(x0, y0), (x0, y1), (x1, y0), (x1, y1)])}
        for key, (value, points) in places.items():
            if max(np.hypot(*p) for p in points) > reach:
                raise ConfigError(f"env.{key} must lie within the arm's reach {reach:g} (the sum of env.lengths), "
                                  f"got {value}")
        self.grab_radius = grab_radius
        self.joystick_range = joystick_range
        self.reach = reach
        self.arm = PlanarArm(lengths, steps=steps)
        self.pen0 = np.asarray(pen, dtype=float)
        self.paper = np.asarray(paper, dtype=float)
        self.bases = np.array([joystick1, joystick2], dtype=float)
        self.action_space = ActionSpace(-np.ones(6), np.ones(6))
        disc = (-reach * np.ones(2), reach * np.ones(2))
        unit = (-np.ones(2), np.ones(2))
        self.outcome_spaces = {
            "hand": OutcomeSpace(*disc, name="hand", description="hand position"),
            "pen": OutcomeSpace(*disc, name="pen", description="pen position"),
            "drawing": OutcomeSpace(
                [x0, y0, x0, y0], [x1, y1, x1, y1], name="drawing",
                description="first and last point of the last stroke on the paper",
            ),
            "joystick1": OutcomeSpace(*unit, name="joystick1", description="joystick 1 knob tilt"),
            "joystick2": OutcomeSpace(*unit, name="joystick2", description="joystick 2 knob tilt"),
            "character": OutcomeSpace(*unit, name="character", description="character position on the screen"),
        }
        self.reset()

    # ----------------------------------------------------------------- contract
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        super().reset(seed=seed)
        self.q = self.arm.joints(np.zeros(3))
        self.pen = self.pen0.copy()
        self.knobs = self.bases.copy()
        self.stroke = np.full(4, np.nan)
        if not hasattr(self, "_rest"):
            self._rest = self._outcomes()   # the world always starts the same
        return {}

    def execute(self, actions: np.ndarray, record: bool = False) -> Observation:
        actions = self.action_space.check_compound(actions)
        trace = {"hand": [], "arm": [], "held": [], "strokes": []} if record else {}
        for a in actions:
            self._primitive(a, trace)
        if record:
            trace.update(pen=self.pen.copy(), knobs=self.knobs.copy())
        outcomes = self._outcomes()
        changed = {k: self.changed(outcomes[k], self._rest[k]) for k in _SPACES}
        return Observation(outcomes, changed, trace)

    def observe(self) -> Observation:
        outcomes = self._outcomes()
        return Observation(outcomes, {k: self.changed(outcomes[k], self._rest[k]) for k in _SPACES})

    # ------------------------------------------------------------ scripted solver
    def primitive_to(self, via, end) -> np.ndarray:
        """The primitive whose via and end postures put the hand at ``via`` then ``end`` (analytic IK)."""
        return self.arm.primitive_to(via, end)

    def demonstrate(self, space: str, rng: np.random.Generator) -> np.ndarray:
        """Scripted compound action for a random target of ``space``:

        hand: one primitive to a point of the disc; pen: pick the pen, put it
        at a point of the disc; drawing: pen to a, then pen from a to b (a, b
        on the paper); joystick j: pick the knob, push it to a tilt; character:
        joystick 1 to x, then joystick 2 to y.
        """
        x0, y0, x1, y1 = self.paper
        R = self.joystick_range

        def on_paper():
            return np.array([x0, y0]) + rng.random(2) * np.array([x1 - x0, y1 - y0])

        def knob(j, tilt):
            start = self.bases[j]
            return self.primitive_to(start, start + R * np.asarray(tilt))

        if space == "hand":
            target = self.arm.sample_reachable(rng)
            return np.concatenate([self.arm.posture_of(self.q), self.arm.inverse(target)])[None]
        if space == "pen":
            return self.primitive_to(self.pen0, self.arm.sample_reachable(rng))[None]
        if space == "drawing":
            a, b = on_paper(), on_paper()
            return np.array([self.primitive_to(self.pen0, a), self.primitive_to(0.5 * (a + b), b)])
        if space in ("joystick1", "joystick2"):
            return knob(int(space[-1]) - 1, uniform_disc(rng))[None]
        if space == "character":
            x, y = rng.uniform(-1, 1, 2)
            return np.array([knob(0, [x, 0.0]), knob(1, [0.0, y])])
        raise ValueError(f"unknown outcome space {space!r}; spaces: {', '.join(_SPACES)}")

    def demonstrate_procedure(self, space: str, rng: np.random.Generator):
        """drawing from a to b: (pen at a, pen at b); character at (x, y): (joystick 1 at (x, 0), joystick 2 at (0, y))."""
        from ..spaces import Procedure

        if space == "drawing":
            actions = self.demonstrate("drawing", rng)
            a, b = self.arm.hand(self.arm.joints(actions[0, 3:])), self.arm.hand(self.arm.joints(actions[1, 3:]))
            return Procedure(("pen", "pen"), (a, b)), actions
        if space == "character":
            actions = self.demonstrate("character", rng)
            tilt = [(self.arm.hand(self.arm.joints(actions[j, 3:])) - self.bases[j]) / self.joystick_range
                    for j in range(2)]
            return Procedure(("joystick1", "joystick2"), (tilt[0], tilt[1])), actions
        return super().demonstrate_procedure(space, rng)

    def default_teachers(self) -> dict[str, dict]:
        """Action teachers for the simple tasks; teachers of actions or procedures for drawing and character
        (5x the cost of autonomous exploration, 200 demonstrations per space)."""
        return {
            "hand_teacher": teacher(["hand"], ["action"]),
            "pen_teacher": teacher(["pen"], ["action"]),
            "joystick_teacher": teacher(["joystick1", "joystick2"], ["action"]),
            "drawing_teacher": teacher(["drawing"], ["action", "procedure"]),
            "character_teacher": teacher(["character"], ["action", "procedure"]),
        }

    # ---------------------------------------------------------------- internals
    def _primitive(self, a: np.ndarray, trace: dict) -> None:
        q_via, q_end = self.arm.joints(a[:3]), self.arm.joints(a[3:])
        qpath = self.arm.joint_path(self.q, q_via, q_end)
        hand = self.arm.hand(qpath)
        objects = np.concatenate([self.pen[None], self.knobs])
        held, path = grab(hand, objects, self.grab_radius, _MUST_ENTER)
        if held >= 0:
            if held == 0:
                self.pen = path[-1].copy()
                self._draw(path, trace)
            else:
                base = self.bases[held - 1]
                rel = path - base
                norm = norms(rel, 1)[:, None]
                path = base + rel * np.minimum(1.0, self.joystick_range / np.maximum(norm, 1e-300))
                self.knobs[held - 1] = path[-1]
        self.q = q_end
        if trace:
            trace["hand"].append(hand)
            trace["arm"].append(self.arm.points(qpath[[0, len(qpath) // 2, -1]]))
            trace["held"].append((held, path))

    def _draw(self, path: np.ndarray, trace: dict) -> None:
        """A pen move from a point of the paper to a point of the paper is a stroke: (where it lay, where it is released)."""
        x0, y0, x1, y1 = self.paper.tolist()
        ends = path[0].tolist() + path[-1].tolist()   # plain floats: two points, checked every pen move
        if x0 <= ends[0] <= x1 and y0 <= ends[1] <= y1 and x0 <= ends[2] <= x1 and y0 <= ends[3] <= y1:
            self.stroke = np.array(ends)
            if trace:
                trace["strokes"].append(path)

    def _outcomes(self) -> dict[str, np.ndarray]:
        tilt = (self.knobs - self.bases) / self.joystick_range
        return {
            "hand": self.arm.hand(self.q),
            "pen": self.pen.copy(),
            "drawing": self.stroke.copy(),
            "joystick1": tilt[0].copy(),
            "joystick2": tilt[1].copy(),
            "character": np.array([tilt[0, 0], tilt[1, 1]]),
        }
