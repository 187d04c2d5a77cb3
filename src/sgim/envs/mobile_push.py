"""Setup3 ``mobile-push``: a holonomic robot, movable green cylinders, fixed red obstacles, walls and a button.

The paper's Fig. 3 (Manoury et al., CHIME).  A top-down 2-D world simulated
with pymunk (gravity 0): see :mod:`sgim.envs.push_physics` for the physical
model.  Units: world units ``u`` and seconds.  Defaults follow the CHIME
author's public code where it gives a figure (robot radius 20, cylinders of
radius 10 to 22 and mass 1, elasticity 0.95, friction 0.9, damping 0.1, a
primitive of 0.6 s in 0.05 s steps, positions reset every 10 episodes); the
rest is ours.

World
    The box ``[0, width] x [0, height]`` (400 x 400) inside four walls.  The
    robot is a disc of radius ``robot_radius`` (20) and mass ``robot_mass``
    (20: the reference's 2000 against cylinders of mass 1 makes pymunk's
    iterative solver squeeze cylinders through walls and obstacles).
    ``cylinders`` (2) green movable cylinders of mass ``cylinder_mass`` (1),
    ``obstacles`` (1) red fixed ones; every radius is drawn uniformly from
    ``cylinder_radius`` (10, 22) or ``obstacle_radius`` (10, 22), every
    colour code uniformly from [0, 1] (the shade of the green or red; no
    physical effect, as colour in the paper).  The button is a point
    ``button`` (300, 300) on the floor: it is pressed while a cylinder covers
    it, ``pressed = any_i |c_i - button| < r_i``; nothing collides with it.

Primitive (p = 2)
    A wheel command ``a in [-1, 1]^2``: for ``duration`` (0.6 s) the wheels
    drive the robot at ``v = speed * (a_x, a_y)`` (speed 200 u/s, so at most
    120 u per axis, 30 % of the world), then for ``settle`` (1 s) they brake
    while pushed objects slide on and slow down; physics in ``dt`` (0.05 s)
    steps of ``substeps`` (5) sub-steps.  A compound action runs its
    primitives one after the other; every primitive ends with all bodies at
    rest.

Reset schedule (the world persists)
    ``reset()`` does not put things back: the world continues from where the
    last episode left it, robot included, so objects can be pushed further
    over consecutive episodes.  Every ``reset_every`` (10) episodes the world
    is redrawn from ``np_random``: new radii and colours, the robot at
    ``robot_start`` (the centre), obstacles and cylinders at uniform places
    at least ``gap`` (5) apart and from the walls, no cylinder on the button
    and no obstacle within reach of it.  Precisely: ``reset(seed)`` reseeds
    and draws a world; an unseeded ``reset()`` redraws once the world has
    served ``reset_every`` unseeded resets.

Outcome spaces (at the end of the episode)
    ======================= === ===============================================
    robot                     2  robot position, in [0, width] x [0, height]
    cylinder<i>               2  cylinder i's position, same box
    cylinder<i>_rel           2  cylinder i minus robot, in [-width, width] x [-height, height]
    button                    1  1 while a cylinder covers the button, else 0
    cylinder<i>_rel_cylinder<j>  2  cylinder i minus cylinder j (i < j: one per pair, the other
                                  direction is its negation), same box as _rel
    cylinder<i>_rel_button    2  cylinder i minus the button, same box
    ======================= === ===============================================

    The last two kinds are the third level ("push green objects with other
    objects"): where one object is relative to the object or the place it
    is pushed against, as ``cylinder<i>_rel`` is for the robot.

    ``changed[k]``: the outcome differs from its value at the last reset (the
    start of the episode, not the creation of the world) by more than
    ``tolerance`` (0.5 u) in some coordinate (the button's 0 -> 1 too).

Context spaces (returned by ``reset``)
    ``cylinder<i>_radius``, ``cylinder<i>_colour``; ``obstacle<j>`` (position),
    ``obstacle<j>_radius``, ``obstacle<j>_colour``; and, since the world
    persists, ``<k>_start`` for every outcome space k: its value at the start
    of the episode.  Every outcome but the button is a position or a difference
    of positions, observed relative to its start (``context_frames``: k ->
    ``<k>_start``): the static inverse models compare displacements.  The context
    S_T of each task (``model_context``): its own start, the robot's, and for every
    cylinder it involves ``cylinder<i>_rel_start`` (where the robot starts relative
    to it); the button's, also every cylinder's relative to the button.

Ground truth hierarchy (documentation only; the learner is never told)
    wheel command -> robot -> cylinder<i> (pushed by the robot) -> another
    cylinder, or the button (pushed with a cylinder); each relative space
    moves with the two things it relates.
"""

from __future__ import annotations

from dataclasses import fields
import numpy as np

from ..spaces import ActionSpace, OutcomeSpace
from ..config import ConfigError, at_least, between, both, each, positive, unit
from .base import EnvParam, Environment, Observation
from .push_physics import Physics, World

_PLACE_TRIES = 10_000   # rejection-sampling attempts per object when a world is drawn



def _check(p: dict) -> None:
    """The rules that tie parameters together (each parameter's own range is in PARAMETERS)."""
    for key in ("duration", "settle"):
        steps = p[key] / p["dt"]
        if abs(steps - round(steps)) > 1e-9:
            raise ConfigError(f"env.{key} must be a whole number of env.dt steps, got {p[key]} with dt {p['dt']}")
    W, H, R = p["width"], p["height"], p["robot_radius"]
    for key in ("robot_start", "button"):
        x, y = p[key]
        if not (R <= x <= W - R and R <= y <= H - R):
            raise ConfigError(f"env.{key} must lie at least robot_radius inside the world, got {p[key]}")
    if max(p["cylinder_radius"][1], p["obstacle_radius"][1], R) * 2 >= min(W, H):
        raise ConfigError("env.width and env.height must exceed every object's diameter")


def _outcome_spaces(W: float, H: float, n_cyl: int) -> list[OutcomeSpace]:
    """robot, each cylinder and its position relative to the robot, the button, then the third-level
    observables: each cylinder relative to every later cylinder and to the button."""
    box = ([0.0, 0.0], [W, H])
    rel = ([-W, -H], [W, H])
    spaces = [OutcomeSpace(*box, name="robot", description="robot position")]
    for i in range(1, n_cyl + 1):
        spaces.append(OutcomeSpace(*box, name=f"cylinder{i}", description=f"cylinder {i} position"))
        spaces.append(OutcomeSpace(*rel, name=f"cylinder{i}_rel",
                                   description=f"cylinder {i} position minus robot position"))
    spaces.append(OutcomeSpace([0.0], [1.0], name="button", description="1 while a cylinder covers the button"))
    for i in range(1, n_cyl + 1):
        for j in range(i + 1, n_cyl + 1):
            spaces.append(OutcomeSpace(*rel, name=f"cylinder{i}_rel_cylinder{j}",
                                       description=f"cylinder {i} position minus cylinder {j} position"))
    for i in range(1, n_cyl + 1):
        spaces.append(OutcomeSpace(*rel, name=f"cylinder{i}_rel_button",
                                   description=f"cylinder {i} position minus the button"))
    return spaces


def _context_spaces(W: float, H: float, n_cyl: int, n_obs: int, cylinder_radius: tuple, obstacle_radius: tuple,
                    spaces: list[OutcomeSpace]) -> list[OutcomeSpace]:
    """What the robot sees at the start of an episode: obstacles' positions, every object's radius and colour,
    and every outcome's value at the start (``<space>_start``)."""
    box = ([0.0, 0.0], [W, H])
    ctx = []
    for kind, n, (_, r_hi) in (("cylinder", n_cyl, cylinder_radius), ("obstacle", n_obs, obstacle_radius)):
        for i in range(1, n + 1):
            if kind == "obstacle":
                ctx.append(OutcomeSpace(*box, name=f"obstacle{i}", description=f"obstacle {i} position"))
            ctx.append(OutcomeSpace([0.0], [r_hi], name=f"{kind}{i}_radius", description=f"{kind} {i} radius"))
            ctx.append(OutcomeSpace([0.0], [1.0], name=f"{kind}{i}_colour",
                                    description=f"{kind} {i} colour code (shade, no physical effect)"))
    for s in spaces:
        ctx.append(OutcomeSpace(s.low, s.high, name=f"{s.name}_start", description=f"{s.description} at episode start"))
    return ctx


def _ordered():
    """Rule: a pair (low, high) with low <= high."""
    return (lambda v: v[0] <= v[1]), "low <= high"


class MobilePush(Environment):
    """Setup3 (see the module docstring for world, primitive, reset schedule and spaces)."""

    name = "mobile-push"
    description = ("Setup3: holonomic robot pushing green cylinders of random size among red obstacles, "
                   "a button; the world persists over reset_every episodes (pymunk)")

    PARAMETERS = {
        "width": EnvParam("the world's width (u)", between(1.0, 1e5)),
        "height": EnvParam("the world's height (u)", between(1.0, 1e5)),
        "cylinders": EnvParam("movable green cylinders", between(1, 16)),
        "obstacles": EnvParam("fixed red obstacles", between(0, 16)),
        "robot_radius": EnvParam("the robot's radius (u)", positive()),
        "robot_mass": EnvParam("the robot's mass", positive()),
        "motor_force": EnvParam("largest force the wheels apply to reach the commanded velocity", positive()),
        "speed": EnvParam("commanded speed per axis at |a| = 1 (u/s)", positive()),
        "cylinder_radius": EnvParam("radii of the cylinders are drawn uniformly in [low, high]",
                                    both(each(positive()), _ordered())),
        "cylinder_mass": EnvParam("a cylinder's mass", positive()),
        "obstacle_radius": EnvParam("radii of the obstacles are drawn uniformly in [low, high]",
                                    both(each(positive()), _ordered())),
        "elasticity": EnvParam("elasticity of every shape", unit()),
        "friction": EnvParam("friction of every shape", between(0.0, 1e3)),
        "damping": EnvParam("velocity damping per second of the sliding bodies", unit()),
        "duration": EnvParam("seconds the wheels drive per primitive (a whole number of dt steps)", between(1e-3, 60.0)),
        "settle": EnvParam("seconds the wheels brake after driving (a whole number of dt steps)", between(0.0, 60.0)),
        "dt": EnvParam("physics step (s)", between(1e-4, 1.0)),
        "substeps": EnvParam("physics sub-steps per step", between(1, 100)),
        "iterations": EnvParam("constraint-solver iterations per sub-step", between(1, 1000)),
        "reset_every": EnvParam("the world is redrawn every N resets (it persists in between)", at_least(1)),
        "robot_start": EnvParam("the robot's position in a redrawn world (at least robot_radius inside)"),
        "button": EnvParam("the button's position (at least robot_radius inside)"),
        "gap": EnvParam("least distance between placed objects and from the walls (u)", between(0.0, 1e4)),
        "tolerance": EnvParam("an outcome changed when a coordinate moved more than this (u; < 1, so that the "
                              "button's 0 -> 1 counts)", between(0.0, 0.99)),
        "demo_primitives": EnvParam("most primitives of a scripted demonstration", between(1, 100)),
    }

    def __init__(
        self,
        width: float = 400.0,
        height: float = 400.0,
        cylinders: int = 2,
        obstacles: int = 1,
        robot_radius: float = 20.0,
        robot_mass: float = 20.0,
        motor_force: float = 1e5,
        speed: float = 200.0,
        cylinder_radius: tuple[float, float] = (10.0, 22.0),
        cylinder_mass: float = 1.0,
        obstacle_radius: tuple[float, float] = (10.0, 22.0),
        elasticity: float = 0.95,
        friction: float = 0.9,
        damping: float = 0.1,
        duration: float = 0.6,
        settle: float = 1.0,
        dt: float = 0.05,
        substeps: int = 5,
        iterations: int = 10,
        reset_every: int = 10,
        robot_start: tuple[float, float] = (200.0, 200.0),
        button: tuple[float, float] = (300.0, 300.0),
        gap: float = 5.0,
        tolerance: float = 0.5,
        demo_primitives: int = 8,
    ) -> None:
        p = {k: v for k, v in locals().items() if k not in ("self", "__class__")}   # converted and checked
        super().__init__()
        _check(p)
        W, H = p["width"], p["height"]
        self._radii = {"cylinder": p["cylinder_radius"], "obstacle": p["obstacle_radius"]}
        self.n_cyl, self.n_obs = p["cylinders"], p["obstacles"]
        self.reset_every = p["reset_every"]
        self.change_tolerance = p["tolerance"]
        self.demo_primitives = p["demo_primitives"]
        self.gap = p["gap"]
        self.robot_start = np.array(p["robot_start"])
        self.button = np.array(p["button"])
        self.physics = Physics(**{f.name: p[f.name] for f in fields(Physics)})
        self.action_space = ActionSpace(-np.ones(2), np.ones(2))
        spaces = _outcome_spaces(W, H, self.n_cyl)
        self.outcome_spaces = {s.name: s for s in spaces}
        ctx = _context_spaces(W, H, self.n_cyl, self.n_obs, p["cylinder_radius"], p["obstacle_radius"], spaces)
        self.context_spaces = {s.name: s for s in ctx}
        self.context_frames = {s.name: f"{s.name}_start" for s in spaces if s.name != "button"}   # displacements
        self.model_context = {k: self._task_context(k) for k in self.outcome_spaces}
        try:
            self.reset(seed=0)
        except _Crowded as e:
            raise ConfigError(f"env.cylinders, env.obstacles: {e}") from None

    # ----------------------------------------------------------------- contract
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Continue the world, or redraw it when it has served ``reset_every`` resets (or with a seed)."""
        super().reset(seed=seed)
        if seed is not None:
            self.world = self._draw_world()
            self.resets_left = self.reset_every
        else:
            if self.resets_left == 0:
                self.world = self._draw_world()
                self.resets_left = self.reset_every
            self.resets_left -= 1
        self.start = self.world.copy()
        self._start_outcomes = self._outcomes(self.start)
        return self.context()

    def context(self) -> dict[str, np.ndarray]:
        """The context of the current episode: object properties and every outcome at the episode's start."""
        w, ctx = self.start, {}
        for i in range(self.n_cyl):
            ctx[f"cylinder{i + 1}_radius"] = w.cylinder_radius[i:i + 1].copy()
            ctx[f"cylinder{i + 1}_colour"] = w.cylinder_colour[i:i + 1].copy()
        for j in range(self.n_obs):
            ctx[f"obstacle{j + 1}"] = w.obstacles[j].copy()
            ctx[f"obstacle{j + 1}_radius"] = w.obstacle_radius[j:j + 1].copy()
            ctx[f"obstacle{j + 1}_colour"] = w.obstacle_colour[j:j + 1].copy()
        ctx.update({f"{k}_start": v.copy() for k, v in self._start_outcomes.items()})
        return ctx

    def execute(self, actions: np.ndarray, record: bool = False) -> Observation:
        actions = self.action_space.check_compound(actions)
        trace = {} if record else None
        for a in actions:
            self.world = self.physics.primitive(self.world, a, trace)
        obs = self.observe()
        if record:
            obs.trace = {**trace, "commands": actions.copy(), "start": self.start.copy(), "end": self.world.copy()}
        return obs

    def observe(self) -> Observation:
        outcomes = self._outcomes(self.world)
        changed = {k: self.changed(v, self._start_outcomes[k]) for k, v in outcomes.items()}
        return Observation(outcomes, changed)

    def get_state(self) -> dict:
        """Generator, reset counter, the world and the world at the episode's start (bodies are at rest
        between episodes, so positions and angles are the whole physical state)."""
        return {"np_random": self.np_random.bit_generator.state, "resets_left": int(self.resets_left),
                **self.world.to_dict("world."), **self.start.to_dict("start.")}

    def set_state(self, state: dict) -> None:
        self.np_random.bit_generator.state = state["np_random"]
        self.resets_left = int(state["resets_left"])
        self.world = World.from_dict(state, "world.")
        self.start = World.from_dict(state, "start.")
        self._start_outcomes = self._outcomes(self.start)

    def _task_context(self, space: str) -> tuple[str, ...]:
        """S_T of a task of the static algorithms: the space's own start, the robot's (the walls stop it), and
        where the robot starts relative to each cylinder the space involves (a cylinder moves only where the
        robot meets it); the button's, every cylinder's relative to the robot and to the button."""
        cylinders = [f"cylinder{i}" for i in range(1, self.n_cyl + 1) if f"cylinder{i}" in space or space == "button"]
        button = [f"{c}_rel_button_start" for c in cylinders] if space == "button" else []
        return tuple(dict.fromkeys([f"{space}_start", "robot_start", *(f"{c}_rel_start" for c in cylinders), *button]))

    # ------------------------------------------------------------------ the world
    def _outcomes(self, w: World) -> dict[str, np.ndarray]:
        out = {"robot": w.robot.copy()}
        for i in range(self.n_cyl):
            out[f"cylinder{i + 1}"] = w.cylinders[i].copy()
            out[f"cylinder{i + 1}_rel"] = w.cylinders[i] - w.robot
        out["button"] = np.array([float(self.pressed(w))])
        for i in range(self.n_cyl):
            for j in range(i + 1, self.n_cyl):
                out[f"cylinder{i + 1}_rel_cylinder{j + 1}"] = w.cylinders[i] - w.cylinders[j]
        for i in range(self.n_cyl):
            out[f"cylinder{i + 1}_rel_button"] = w.cylinders[i] - self.button
        return out

    def pressed(self, w: World | None = None) -> bool:
        """Whether a cylinder covers the button: any_i |c_i - button| < r_i."""
        w = self.world if w is None else w
        return bool(np.any(np.linalg.norm(w.cylinders - self.button, axis=1) < w.cylinder_radius))

    def _draw_world(self) -> World:
        rng, radii = self.np_random, self._radii
        r_cyl = rng.uniform(*radii["cylinder"], self.n_cyl)
        r_obs = rng.uniform(*radii["obstacle"], self.n_obs)
        c_cyl, c_obs = rng.random(self.n_cyl), rng.random(self.n_obs)
        placed = [(self.robot_start, self.physics.robot_radius)]
        reach = 2 * radii["cylinder"][1]     # a cylinder must fit on the button between obstacles
        obs = [self._place(r, placed, self.button, r + reach + self.gap) for r in r_obs]
        cyl = [self._place(r, placed, self.button, r + self.gap) for r in r_cyl]
        return World(robot=self.robot_start.copy(), cylinders=np.array(cyl).reshape(-1, 2),
                     angles=np.zeros(self.n_cyl), cylinder_radius=r_cyl, cylinder_colour=c_cyl,
                     obstacles=np.array(obs).reshape(-1, 2), obstacle_radius=r_obs, obstacle_colour=c_obs)

    def _place(self, r: float, placed: list, button: np.ndarray, button_clear: float) -> np.ndarray:
        """A uniform centre for a disc of radius r: ``gap`` from the walls and from every placed disc."""
        lo = r + self.gap
        hi = np.array([self.physics.width, self.physics.height]) - lo
        for _ in range(_PLACE_TRIES):
            c = lo + self.np_random.random(2) * (hi - lo)
            if np.linalg.norm(c - button) >= button_clear and all(
                    np.linalg.norm(c - q) >= r + rq + self.gap for q, rq in placed):
                placed.append((c, r))
                return c
        raise _Crowded(f"cannot place {len(placed)} objects in a {self.physics.width:g} x {self.physics.height:g} "
                       "world; enlarge env.width/env.height or lower env.cylinders/env.obstacles/env.gap")

    # ------------------------------------------------------------ scripted solver
    def demonstrate(self, space: str, rng: np.random.Generator) -> np.ndarray:
        """Scripted compound action (at most ``demo_primitives``) for a random target of ``space``,
        planned from the current world by simulating it (the world itself is not changed):

        robot: drive to a random free point, straight, around the fixed obstacles;
        cylinder<i>: get behind cylinder i (around it) and push it towards a random point, each push
        chosen among candidate commands by its simulated result; cylinder<i>_rel: drive the robot to
        ``c_i - rel`` for a random relative position ``rel``; button: push the cylinder nearest to it
        onto it; cylinder<i>_rel_cylinder<j>, cylinder<i>_rel_button: push cylinder i to a random free
        point beside cylinder j (or the button).
        """
        from .push_solver import PushSolver

        if space not in self.outcome_spaces:
            raise ValueError(f"unknown outcome space {space!r}; spaces: {', '.join(self.outcome_spaces)}")
        return PushSolver(self).demonstrate(space, rng)

class _Crowded(RuntimeError):
    """No free place for an object in a drawn world."""

