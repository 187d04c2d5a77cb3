"""Top-down 2-D physics of Setup3 (pymunk): a holonomic disc robot, movable and fixed cylinders, walls.

Between primitives the world is plain numpy arrays (:class:`World`), every
body at rest.  A primitive builds a fresh ``pymunk.Space`` from the arrays,
runs it and reads the arrays back, so it is a pure function

    (world, command) -> world

deterministic for the same inputs (pymunk is deterministic for the same
sequence of calls; no contact cache survives from one primitive to the next),
and a checkpoint of the arrays continues identically.

Model (units: world units ``u`` and seconds; gravity 0)

* walls: four static segments whose inner faces are the box
  ``[0, width] x [0, height]`` (thickness ``2 * robot_radius``, so nothing
  tunnels through);
* robot: a disc of radius ``robot_radius`` and mass ``robot_mass`` that
  never turns (infinite moment).  Its wheels are a motor: a kinematic control
  body moving at the commanded velocity drags it through a pivot joint of
  maximum force ``motor_force`` and no positional correction, so the robot
  follows ``v = speed * (a_x, a_y)`` (accelerating at most
  ``motor_force / robot_mass``) unless something holds it;
* movable cylinders: discs of mass ``cylinder_mass`` (moment of a solid disc);
* fixed obstacles: static discs.

Every shape has elasticity ``elasticity`` and friction ``friction`` (pymunk
multiplies the two shapes' values at a contact); every moving body loses
velocity as ``v(t + h) = v(t) * damping**h`` (pymunk's space damping).

A primitive with command ``a in [-1, 1]^2`` drives for ``duration`` seconds
(wheels at ``speed * a``), then brakes for ``settle`` seconds (wheels at 0:
pushed objects slide on and slow down), in control steps of ``dt`` split
into ``substeps`` physics steps each.  At its end every body is put at rest
(static friction of the floor), and a body that the solver squeezed past a
wall is put back at the wall.  Unobstructed, one primitive moves the robot by
``speed * duration * a`` (less the acceleration lag, under 0.5 u by default).
While braking, the simulation stops early once a control step leaves every
body exactly where and as fast as the previous one (a fixed point of the
deterministic step: the rest of the steps would change nothing).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pymunk


@dataclass
class World:
    """The state of Setup3 between primitives (every body at rest)."""

    robot: np.ndarray             # (2,) robot centre
    cylinders: np.ndarray         # (n, 2) movable cylinder centres
    angles: np.ndarray            # (n,) their orientation (rad): they roll when pushed off-centre
    cylinder_radius: np.ndarray   # (n,)
    cylinder_colour: np.ndarray   # (n,) colour code in [0, 1], no physical effect
    obstacles: np.ndarray         # (m, 2) fixed obstacle centres
    obstacle_radius: np.ndarray   # (m,)
    obstacle_colour: np.ndarray   # (m,)

    def copy(self) -> "World":
        return World(**{f.name: np.array(getattr(self, f.name), dtype=float) for f in fields(self)})

    def to_dict(self, prefix: str = "world.") -> dict[str, np.ndarray]:
        return {prefix + f.name: np.array(getattr(self, f.name), dtype=float) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict, prefix: str = "world.") -> "World":
        return cls(**{f.name: np.array(data[prefix + f.name], dtype=float) for f in fields(cls)})


@dataclass(frozen=True)
class Physics:
    """The physical constants of Setup3 (see the module docstring) and the primitive's simulation."""

    width: float
    height: float
    robot_radius: float
    robot_mass: float
    motor_force: float
    speed: float
    cylinder_mass: float
    elasticity: float
    friction: float
    damping: float
    duration: float
    settle: float
    dt: float
    substeps: int
    iterations: int

    @property
    def drive_steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def settle_steps(self) -> int:
        return int(round(self.settle / self.dt))

    @property
    def reach(self) -> float:
        """Largest unobstructed displacement per axis of one primitive: speed * duration."""
        return self.speed * self.duration

    def primitive(self, world: World, command: np.ndarray, trace: dict | None = None) -> World:
        """Run one wheel command from ``world`` (unchanged) and return the world after it, at rest.

        With ``trace`` (a dict), appends per control step (and the start) the robot
        positions ``(T + 1, 2)`` to ``trace["robot"]`` and the cylinder positions
        ``(T + 1, n, 2)`` to ``trace["cylinders"]``.
        """
        space, robot, control, bodies = self._build(world)
        h = self.dt / self.substeps
        log = trace is not None
        if log:
            path_r, path_c = [np.array(world.robot, float)], [np.array(world.cylinders, float)]
        control.velocity = (float(self.speed * command[0]), float(self.speed * command[1]))
        steps, last = self.drive_steps + self.settle_steps, None
        for k in range(steps):
            if k == self.drive_steps:
                control.velocity = (0.0, 0.0)
            for _ in range(self.substeps):
                space.step(h)
            if log:
                path_r.append(np.array(robot.position))
                path_c.append(np.array([b.position for b in bodies]).reshape(-1, 2))
            if k >= self.drive_steps:
                now = (robot.position, robot.velocity, *[(b.position, b.velocity, b.angle, b.angular_velocity)
                                                        for b in bodies])
                if now == last:
                    if log:
                        path_r += [path_r[-1]] * (steps - 1 - k)
                        path_c += [path_c[-1]] * (steps - 1 - k)
                    break
                last = now
        out = world.copy()
        out.robot = self._inside(np.array(robot.position), self.robot_radius)
        if bodies:
            out.cylinders = self._inside(np.array([b.position for b in bodies]), world.cylinder_radius[:, None])
            out.angles = np.array([b.angle for b in bodies])
        if log:
            trace.setdefault("robot", []).append(np.array(path_r))
            trace.setdefault("cylinders", []).append(np.array(path_c))
        return out

    # ---------------------------------------------------------------- internals
    def _inside(self, p: np.ndarray, r) -> np.ndarray:
        hi = np.array([self.width, self.height])
        return np.clip(p, r, hi - r)

    def _shape(self, shape: pymunk.Shape) -> pymunk.Shape:
        shape.elasticity = self.elasticity
        shape.friction = self.friction
        return shape

    def _build(self, world: World):
        space = pymunk.Space()
        space.damping = self.damping
        space.iterations = self.iterations
        t, w, h = self.robot_radius, self.width, self.height
        corners = [(-t, -t), (w + t, -t), (w + t, h + t), (-t, h + t)]
        for k in range(4):
            space.add(self._shape(pymunk.Segment(space.static_body, corners[k], corners[(k + 1) % 4], t)))
        for p, r in zip(world.obstacles, world.obstacle_radius):
            space.add(self._shape(pymunk.Circle(space.static_body, float(r), (float(p[0]), float(p[1])))))
        robot = pymunk.Body(self.robot_mass, float("inf"))
        robot.position = (float(world.robot[0]), float(world.robot[1]))
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = robot.position
        motor = pymunk.PivotJoint(control, robot, (0.0, 0.0), (0.0, 0.0))
        motor.max_bias = 0.0
        motor.max_force = self.motor_force
        space.add(robot, self._shape(pymunk.Circle(robot, self.robot_radius)), control, motor)
        bodies = []
        for p, r, a in zip(world.cylinders, world.cylinder_radius, world.angles):
            body = pymunk.Body(self.cylinder_mass, pymunk.moment_for_circle(self.cylinder_mass, 0.0, float(r)))
            body.position = (float(p[0]), float(p[1]))
            body.angle = float(a)
            space.add(body, self._shape(pymunk.Circle(body, float(r))))
            bodies.append(body)
        return space, robot, control, bodies
