"""Planar serial arm: forward and inverse kinematics, via-point primitives, grab detection.

Joint angles are relative: link i points at the absolute angle
``theta_i = q_0 + ... + q_i``, so the hand is

    hand(q) = base + sum_i l_i (cos theta_i, sin theta_i).

An action posture ``a in [-1, 1]^J`` maps to the joints as ``q = offset + scale * a``
(``offset`` turns the base joint so that ``a = 0`` is the rest posture).
A primitive ``(a_via, a_end)`` moves the joints linearly from the current
posture to the via posture, then to the end posture, sampled at ``steps``
points per phase.
"""

from __future__ import annotations

import numpy as np

from ..spaces import norms


class PlanarArm:
    """A planar arm with relative revolute joints (see the module docstring)."""

    def __init__(self, lengths, base=(0.0, 0.0), offset=(np.pi / 2, 0.0, 0.0), steps: int = 40, scale=np.pi):
        self.lengths = np.asarray(lengths, dtype=float)
        self.scale = np.broadcast_to(np.asarray(scale, dtype=float), self.lengths.shape).copy()
        self.base = np.asarray(base, dtype=float)
        self.offset = np.asarray(offset, dtype=float)
        if self.offset.shape != self.lengths.shape:
            raise ValueError("one offset per joint is needed")
        self.steps = int(steps)
        self._fractions = np.linspace(0.0, 1.0, self.steps + 1)[1:, None]

    @property
    def n_joints(self) -> int:
        return self.lengths.size

    def joints(self, a: np.ndarray) -> np.ndarray:
        """Joint angles q for action posture(s) a in [-1, 1]^J."""
        return self.offset + self.scale * np.asarray(a, dtype=float)

    def posture_of(self, q: np.ndarray) -> np.ndarray:
        """Action posture a in [-1, 1]^J of joint angles q (angles wrapped to (-pi, pi])."""
        d = np.asarray(q, dtype=float) - self.offset
        return -(((-d + np.pi) % (2 * np.pi)) - np.pi) / self.scale

    def points(self, q: np.ndarray) -> np.ndarray:
        """Positions of base, every joint and the hand: (..., J + 1, 2)."""
        theta = np.cumsum(q, axis=-1)
        seg = np.stack([np.cos(theta), np.sin(theta)], axis=-1) * self.lengths[:, None]
        links = np.cumsum(seg, axis=-2)
        zero = np.zeros(links.shape[:-2] + (1, 2))
        return self.base + np.concatenate([zero, links], axis=-2)

    def hand(self, q: np.ndarray) -> np.ndarray:
        """Hand position(s) for joint angles q: (..., 2)."""
        z = np.exp(1j * np.cumsum(q, axis=-1)) @ self.lengths        # sum_i l_i e^{i theta_i}
        out = np.empty(z.shape + (2,))
        out[..., 0] = z.real + self.base[0]
        out[..., 1] = z.imag + self.base[1]
        return out

    def joint_path(self, q_start: np.ndarray, q_via: np.ndarray, q_end: np.ndarray) -> np.ndarray:
        """Joint angles along a via-point primitive: (2 * steps + 1, J), starting at q_start."""
        f = self._fractions
        phase1 = q_start + f * (q_via - q_start)
        phase2 = q_via + f * (q_end - q_via)
        return np.concatenate([q_start[None, :], phase1, phase2])

    def inverse(self, target, elbow: float = 1.0, n_angles: int = 24) -> np.ndarray | None:
        """An action posture that puts the hand at ``target`` (analytic IK), or None if out of reach.

        The last link's absolute angle phi is tried from the radial direction
        outwards; for each, the wrist ``target - l_J (cos phi, sin phi)`` is
        solved as a two-link problem, elbow sign ``elbow`` first; the first
        solution within the joint limits (|a| <= 1) is returned.
        """
        if self.n_joints != 3:
            raise NotImplementedError("analytic IK is written for 3 joints")
        t = np.asarray(target, dtype=float) - self.base
        l1, l2, l3 = self.lengths
        radial = np.arctan2(t[1], t[0])
        for k in range(n_angles):
            phi = radial + (np.pi * ((k + 1) // 2) / (n_angles // 2)) * (1 if k % 2 else -1) * (k > 0)
            w = t - l3 * np.array([np.cos(phi), np.sin(phi)])
            r2 = float(w @ w)
            c2 = (r2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
            if abs(c2) > 1:
                continue
            for sign in (elbow, -elbow):
                q2 = sign * np.arccos(c2)
                q1 = np.arctan2(w[1], w[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
                a = self.posture_of(np.array([q1, q2, phi - q1 - q2]))
                if np.all(np.abs(a) <= 1.0):
                    return a
        return None

    def sample_reachable(self, rng: np.random.Generator) -> np.ndarray:
        """A hand target uniform in the reach disc (radius sum(lengths) around the base) that IK solves."""
        while True:
            p = self.base + uniform_disc(rng, float(self.lengths.sum()))
            if self.inverse(p) is not None:
                return p

    def primitive_to(self, via, end) -> np.ndarray:
        """The primitive ``(a_via, a_end)`` whose via and end postures put the hand at ``via`` then ``end`` (IK)."""
        a_via, a_end = self.inverse(via), self.inverse(end)
        if a_via is None or a_end is None:
            raise ValueError(f"out of the arm's reach: {via} or {end}")
        return np.concatenate([a_via, a_end])


def uniform_disc(rng: np.random.Generator, radius: float = 1.0) -> np.ndarray:
    """A point uniform in the disc of ``radius`` around 0: r = radius sqrt(U_1), angle = 2 pi U_2."""
    r, t = radius * np.sqrt(rng.random()), 2 * np.pi * rng.random()
    return np.array([r * np.cos(t), r * np.sin(t)])


def segment_distances(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance from each point to each segment of a planar polyline: (len(points), len(path) - 1).

    For the segment P_k P_{k+1} and a point o, the closest point is
    ``P_k + t d`` with ``d = P_{k+1} - P_k`` and ``t = clip((o - P_k).d / |d|^2, 0, 1)``.
    (Written out in x and y: this runs for every primitive.)
    """
    path, points = np.asarray(path, dtype=float), np.asarray(points, dtype=float)
    if path.shape[-1] != 2 or points.shape[-1] != 2:
        raise ValueError(f"segment_distances is planar: got path {path.shape} and points {points.shape}")
    p0 = path[:-1]
    dx, dy = path[1:, 0] - p0[:, 0], path[1:, 1] - p0[:, 1]
    dd = np.maximum(dx * dx + dy * dy, 1e-300)
    rx, ry = points[:, :1] - p0[:, 0], points[:, 1:] - p0[:, 1]
    t = np.clip((rx * dx + ry * dy) / dd, 0.0, 1.0)
    cx, cy = rx - t * dx, ry - t * dy
    return np.sqrt(cx * cx + cy * cy)


def first_contact(dist: np.ndarray, radius: float, start_dist: float, must_enter: bool) -> int:
    """Index of the first path segment passing within ``radius`` of an object, or -1.

    With ``must_enter`` an object the hand starts on is only grabbed after the
    hand has left its radius and come back (a joystick knob let go stays let go).
    """
    near = dist <= radius
    if must_enter and start_dist <= radius:
        far = dist > radius
        left = int(far.argmax())             # the first True (argmax of a bool array), 0 when there is none
        if not far[left]:
            return -1
        near[: left + 1] = False
    first = int(near.argmax())
    return first if near[first] else -1


def grab(hand: np.ndarray, objects: np.ndarray, radius: float, must_enter) -> tuple[int, np.ndarray | None]:
    """The object a hand path grabs and the path it is carried along: ``(i, path)``, or ``(-1, None)``.

    The hand grabs the object of earliest :func:`first_contact` (one object at
    a time; ``must_enter[i]`` is that object's re-grab rule).  Grabbed on the
    segment k, the object's path is where it lay, then the hand samples after
    k: ``[o_i, hand[k + 1], ..., hand[-1]]``; it is released at the end.
    """
    dist = segment_distances(hand, objects)
    start = norms(objects - hand[0], 1)
    held, k = -1, len(hand)
    for i in range(len(objects)):
        c = first_contact(dist[i], radius, start[i], bool(must_enter[i]))
        if 0 <= c < k:
            held, k = i, c
    if held < 0:
        return -1, None
    return held, np.concatenate([objects[held][None], hand[k + 1:]])
