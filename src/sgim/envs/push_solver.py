"""The scripted solver of Setup3 (``MobilePush.demonstrate``): closed-loop plans simulated with the env's physics.

Each primitive of a plan is chosen from the world that the previous ones
left, simulated with the environment's own :class:`~sgim.envs.push_physics.Physics`
(a primitive is a pure function of the world, so executing the plan from the
same world reproduces the simulation exactly).  Plans stop at
``env.demo_primitives`` primitives or when they make no more progress.

* drive to a point q: command ``clip((w - robot) / (speed * duration), -1, 1)``
  towards the next waypoint w, where w = q unless the straight path passes
  within ``clear`` of a disc to avoid (a fixed obstacle, or the cylinder to be
  pushed); then w is the point at ``1.1 * clear`` from the disc's centre on
  the path's side;
* cylinder i next to cylinder j or the button: push it to a random free
  point 0 to 100 u beyond touching distance of it;
* push cylinder i to t: get to ``c_i - u (robot_radius + r_i + 4)``, u the
  direction of ``t - c_i`` or, when the robot has no room there (a wall, an
  obstacle), the nearest of ``DIRECTIONS`` around it that has; then among the commands ``m * rot(u, phi) /
  max|rot(u, phi)|`` (``m`` in ``MAGNITUDES``, ``phi`` in ``ANGLES``) take the
  one whose simulated end puts c_i nearest t; repeat.
"""

from __future__ import annotations

import numpy as np

from .push_physics import World

MAGNITUDES = np.linspace(0.1, 1.0, 10)        # push command sizes tried (fraction of full speed)
ANGLES = np.radians([-8.0, 0.0, 8.0])         # push directions tried around the chosen one
DIRECTIONS = np.radians([0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90, -90])  # first with room behind
BEHIND = 4.0                                  # gap robot-cylinder (u) before a push
AT = 3.0                                      # the robot is at a waypoint within this distance (u)
REACHED = 3.0                                 # a cylinder is at its target within this distance (u)


class PushSolver:
    """Plans for ``env`` (a :class:`~sgim.envs.mobile_push.MobilePush`) from its current world."""

    def __init__(self, env) -> None:
        self.env = env
        self.phys = env.physics
        self.R = self.phys.robot_radius
        self.size = np.array([self.phys.width, self.phys.height])
        self.max_n = env.demo_primitives

    def demonstrate(self, space: str, rng: np.random.Generator) -> np.ndarray:
        """The plan for a random target of ``space``; the target is left in ``self.target`` (in the space)."""
        world, plan = self.env.world.copy(), []
        if space == "robot":
            self.target = self.free_point(world, self.R, rng)
            self.drive(world, self.target, plan, self.obstacles(world))
        elif space == "button":
            i = int(np.argmin(np.linalg.norm(world.cylinders - self.env.button, axis=1)))
            self.target = np.ones(1)
            self.push(world, i, self.env.button, plan, done=self.env.pressed)
        elif "_rel_" in space:
            i = int(space[len("cylinder"): space.index("_rel_")]) - 1
            other = space[space.index("_rel_") + len("_rel_"):]
            if other == "button":
                anchor, r_other = self.env.button, 0.0
            else:
                j = int(other[len("cylinder"):]) - 1
                anchor, r_other = world.cylinders[j], world.cylinder_radius[j]
            r = world.cylinder_radius[i]
            target = self.point_near(world, anchor, r, r + r_other + self.env.gap, rng)
            self.target = target - anchor
            self.push(world, i, target, plan)
        elif space.endswith("_rel"):
            i = int(space[len("cylinder"):-len("_rel")]) - 1
            c, r = world.cylinders[i], world.cylinder_radius[i]
            robot = self.robot_near(world, c, r, rng)
            self.target = c - robot
            self.drive(world, robot, plan, [(c, self.R + r + 1.0)] + self.obstacles(world))
        else:
            i = int(space[len("cylinder"):]) - 1
            self.target = self.free_point(world, world.cylinder_radius[i], rng)
            self.push(world, i, self.target, plan)
        return np.array(plan) if plan else np.zeros((1, 2))

    # ---------------------------------------------------------------- targets
    def obstacles(self, world: World) -> list[tuple[np.ndarray, float]]:
        return [(c, self.R + r + 2.0) for c, r in zip(world.obstacles, world.obstacle_radius)]

    def free_point(self, world: World, r: float, rng: np.random.Generator) -> np.ndarray:
        """A uniform centre for a disc of radius r inside the walls, clear of the fixed obstacles."""
        lo = r + self.env.gap
        for _ in range(1000):
            p = lo + rng.random(2) * (self.size - 2 * lo)
            if all(np.linalg.norm(p - c) >= r + ro + self.env.gap for c, ro in zip(world.obstacles, world.obstacle_radius)):
                return p
        return world.robot.copy()

    def robot_near(self, world: World, c: np.ndarray, r: float, rng: np.random.Generator) -> np.ndarray:
        """A free robot position at a random offset from the cylinder at c (distance up to half the world)."""
        near = self.R + r + self.env.gap
        for _ in range(1000):
            t, d = 2 * np.pi * rng.random(), near + rng.random() * (0.5 * self.size.min() - near)
            p = c - d * np.array([np.cos(t), np.sin(t)])
            if np.all(p >= self.R) and np.all(p <= self.size - self.R) and all(
                    np.linalg.norm(p - o) >= clear for o, clear in self.obstacles(world)):
                return p
        return world.robot.copy()

    def point_near(self, world: World, anchor: np.ndarray, r: float, near: float, rng: np.random.Generator) -> np.ndarray:
        """A free centre for a disc of radius r at a random offset from ``anchor``, at distance ``near`` to
        ``near + 100`` (inside the walls, clear of the fixed obstacles)."""
        lo, hi = r + self.env.gap, self.size - r - self.env.gap
        for _ in range(1000):
            t, d = 2 * np.pi * rng.random(), near + 100.0 * rng.random()
            p = anchor + d * np.array([np.cos(t), np.sin(t)])
            if np.all(p >= lo) and np.all(p <= hi) and all(
                    np.linalg.norm(p - c) >= r + ro + self.env.gap for c, ro in zip(world.obstacles, world.obstacle_radius)):
                return p
        return self.free_point(world, r, rng)

    def push_direction(self, world: World, c: np.ndarray, r: float, target: np.ndarray):
        """(u, behind): the push direction nearest to c -> target (of ``DIRECTIONS`` around it) with room for
        the robot at ``behind`` (inside the walls, or moved inside by less than r / 2, the push then
        tilting a little; clear of the obstacles), or None if there is none."""
        to = (target - c) / max(np.linalg.norm(target - c), 1e-9)
        for phi in DIRECTIONS:
            b = c - rotate(to, phi) * (self.R + r + BEHIND)
            inside = np.clip(b, self.R, self.size - self.R)
            if np.linalg.norm(inside - b) < 0.5 * r and all(
                    np.linalg.norm(inside - o) >= clear for o, clear in self.obstacles(world)):
                return (c - inside) / np.linalg.norm(c - inside), inside
        return None

    # ---------------------------------------------------------------- plans
    def drive(self, world: World, q: np.ndarray, plan: list, avoid: list, steps: int | None = None) -> World:
        """Append primitives driving the robot to q (at most ``steps``); returns the world after them."""
        for _ in range(self.max_n - len(plan) if steps is None else min(steps, self.max_n - len(plan))):
            if np.max(np.abs(q - world.robot)) < 1.0:
                break
            w = waypoint(world.robot, q, avoid)
            a = np.clip((w - world.robot) / self.phys.reach, -1.0, 1.0)
            after = self.phys.primitive(world, a)
            if np.linalg.norm(after.robot - world.robot) < 0.5:
                break
            world = after
            plan.append(a)
        return world

    def push(self, world: World, i: int, target: np.ndarray, plan: list, done=None) -> World:
        """Append primitives pushing cylinder i towards ``target`` until ``done(world)`` (default: within REACHED)."""
        r = world.cylinder_radius[i]
        done = done or (lambda w: np.linalg.norm(w.cylinders[i] - target) < REACHED)
        while len(plan) < self.max_n and not done(world):
            c = world.cylinders[i]
            found = self.push_direction(world, c, r, target)
            if found is None:
                break                                       # no room behind it for any useful push
            u, behind = found
            if np.linalg.norm(world.robot - behind) > AT:
                n = len(plan)
                world = self.drive(world, behind, plan, [(c, self.R + r + 1.0)] + self.obstacles(world), steps=1)
                if len(plan) == n:
                    break
                continue
            best, best_d = None, np.linalg.norm(target - c) - 0.5
            for phi in ANGLES:
                v = rotate(u, phi)
                for m in MAGNITUDES:
                    a = m * v / np.max(np.abs(v))
                    after = self.phys.primitive(world, a)
                    d = np.linalg.norm(target - after.cylinders[i])
                    if d < best_d:
                        best, best_d = (a, after), d
            if best is None:
                break
            plan.append(best[0])
            world = best[1]
        return world


def rotate(u: np.ndarray, phi: float) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])


def waypoint(p: np.ndarray, q: np.ndarray, discs: list[tuple[np.ndarray, float]]) -> np.ndarray:
    """q, or a point beside the first disc (centre, clear) that the segment p -> q passes within ``clear`` of."""
    d = q - p
    L2 = float(d @ d)
    if L2 < 1e-12:
        return q
    first, t_first = None, np.inf
    for c, clear in discs:
        t = float(np.clip((c - p) @ d / L2, 0.0, 1.0))
        close = p + t * d
        if 0.0 < t < 1.0 and np.linalg.norm(close - c) < clear and t < t_first:
            first, t_first = (c, clear, close), t
    if first is None:
        return q
    c, clear, close = first
    n = close - c
    if np.linalg.norm(n) < 1e-9:
        n = np.array([-d[1], d[0]])
    return c + 1.1 * clear * n / np.linalg.norm(n)
