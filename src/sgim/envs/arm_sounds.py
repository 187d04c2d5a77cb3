"""Setup2 ``arm-sounds``: a planar arm on a table moves a blue and a green object; struck on the sounding board they sound.

The paper's Fig. 2 (Duminy et al.): a robot arm makes sounds by moving a blue
and a green object.  Seen from above; lengths in metres-like units.

Geometry
    The Setup1 arm (:class:`~sgim.envs.kinematics.PlanarArm`): 3 joints,
    base at (0, 0), links ``lengths`` (0.4, 0.35, 0.25), so the hand reaches
    the disc of radius R = sum(lengths) = 1; ``a = 0`` is the rest posture,
    arm straight up, hand at (0, R).  On the table: the blue object at
    ``blue`` (-0.55, 0.15) and the green one at ``green`` (0.55, 0.15) at
    reset, and the sounding board ``board`` = [x0, x1] x [y0, y1] =
    [-0.5, 0.5] x [0.4, 0.8] between them, in front of the arm.

Primitive (p = 6)
    As Setup1: ``(a_via, a_end)`` in [-1, 1]^6 moves the joints linearly from
    the current posture through the via posture to the end posture, ``steps``
    (40) samples per phase; the next primitive starts where this one ended;
    every episode starts at rest with the objects at their reset places.

Grab, release and strike
    The hand grabs the first object its path passes within ``grab_radius``
    (0.05) of (segment-to-point distances, so no pass is missed), one object
    per primitive, and releases it where the primitive ends.  A released
    object is NOT taken again by the next primitive, which starts on it: it is
    grabbed again only once the hand has left its radius and come back.
    (Setup1's pen, re-grabbed at once, could never be struck.)

    Grabbing an object that lies on the board strikes it: it sounds, with the
    sound of the place where it lay, and is then carried as usual.  The reset
    places are off the board, so a sound needs two primitives (place the
    object on the board, then come back to it), and the tune four (place and
    strike blue, place and strike green; one grab per primitive).

Sound model
    An object struck at (x, y) on the board sounds with, for u = (x - x0) /
    (x1 - x0) and v = (y - y0) / (y1 - y0) in [0, 1]:

        pitch     = p_lo + u (p_hi - p_lo)       MIDI note number (A4 = 69 = 440 Hz),
                    (p_lo, p_hi) = ``blue_pitch`` (48, 60: C3..C4) or ``green_pitch`` (72, 84: C5..C6)
        intensity = i_lo + v (i_hi - i_lo)       dB full scale, (i_lo, i_hi) = ``intensity`` (-24, 0)

    so pitch rises from left to right, each object on its own octave, and the
    far side of the board is loud.  Timing: a sound happens when the object is
    struck; sounds are ordered by strike time.  As a WAV
    (:meth:`ArmSounds.waveform`, written by ``sgim render --wav``) every sound of the episode plays in that
    order for ``note_duration`` (0.5 s), a harmonic tone of 440 * 2^((pitch -
    69) / 12) Hz and amplitude 10^(intensity / 20) (:mod:`sgim.envs.sound`).

Outcome spaces (at the end of the episode; NaN and changed=False when none)
    =========== === ======================================================================
    hand         2  hand position, in [-R, R]^2
    blue         2  blue object position, in [-R, R]^2
    green        2  green object position, in [-R, R]^2
    blue_sound   2  (pitch, intensity) of the blue object's last sound
    green_sound  2  (pitch, intensity) of the green object's last sound
    tune         4  (blue pitch, blue intensity, green pitch, green intensity): blue_sound
                    then green_sound, when the last blue sound came before the last green one
    =========== === ======================================================================

So the hierarchy is hand <- primitives; blue, green <- hand;
blue_sound <- (blue, hand) (place it at w, strike it at w); green_sound <-
(green, hand); tune <- (blue_sound, green_sound): four levels, up to four
primitives.
"""

from __future__ import annotations

import numpy as np

from ..spaces import ActionSpace, OutcomeSpace
from ..config import ConfigError, between, both, box, each, increasing
from .base import EnvParam, Environment, Observation, teacher
from .kinematics import PlanarArm, grab, segment_distances
from .sound import db_to_amplitude, midi_to_hz, synthesise

_SPACES = ("hand", "blue", "green", "blue_sound", "green_sound", "tune")
OBJECTS = ("blue", "green")
_MUST_ENTER = (True, True)       # a released object is only grabbed again after the hand has left it


class ArmSounds(Environment):
    """Setup2 (see the module docstring for geometry, grab and strike rules, the sound model and the spaces)."""

    name = "arm-sounds"
    description = ("Setup2: 3-joint arm, blue and green objects that sound when struck on a board, "
                   "a tune of two sounds (6 outcome spaces)")

    PARAMETERS = {
        "grab_radius": EnvParam("the hand grabs an object its path passes within this distance of",
                                between(1e-6, 1.0)),
        "steps": EnvParam("samples of the hand path per phase of a primitive (via, then end)", between(2, 10_000)),
        "lengths": EnvParam("the arm's three link lengths, from the base (the reach is their sum)",
                            each(between(1e-3, 10.0))),
        "blue": EnvParam("the blue object's position at reset: within the reach, off the board"),
        "green": EnvParam("the green object's position at reset: within the reach, off the board, more than "
                          "2 grab_radius from blue"),
        "board": EnvParam("the sounding board (x0, y0, x1, y1), within the reach", box()),
        "blue_pitch": EnvParam("MIDI pitches (low, high) of the blue object across the board (left to right)",
                               both(each(between(0.0, 127.0)), increasing())),
        "green_pitch": EnvParam("MIDI pitches (low, high) of the green object across the board",
                                both(each(between(0.0, 127.0)), increasing())),
        "intensity": EnvParam("intensities (low, high) in dB full scale across the board (near to far side)",
                              both(each(between(-200.0, 0.0)), increasing())),
        "note_duration": EnvParam("seconds each sound lasts in a WAV", between(0.011, 60.0)),
    }

    def __init__(
        self,
        grab_radius: float = 0.05,
        steps: int = 40,
        lengths: tuple[float, float, float] = (0.4, 0.35, 0.25),
        blue: tuple[float, float] = (-0.55, 0.15),
        green: tuple[float, float] = (0.55, 0.15),
        board: tuple[float, float, float, float] = (-0.5, 0.4, 0.5, 0.8),
        blue_pitch: tuple[float, float] = (48.0, 60.0),
        green_pitch: tuple[float, float] = (72.0, 84.0),
        intensity: tuple[float, float] = (-24.0, 0.0),
        note_duration: float = 0.5,
    ) -> None:
        super().__init__()
        lengths, board = np.asarray(lengths), np.asarray(board)
        reach = float(lengths.sum())
        x0, y0, x1, y1 = board
        corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
        if np.linalg.norm(corners, axis=1).max() > reach:
            raise ConfigError(f"env.board must lie within the arm's reach {reach:g}, got {board.tolist()}")
        starts = {}
        for key, value in (("blue", blue), ("green", green)):
            p = np.asarray(value)
            if np.linalg.norm(p) > reach:
                raise ConfigError(f"env.{key} must lie within the arm's reach {reach:g}, got {p.tolist()}")
            if x0 <= p[0] <= x1 and y0 <= p[1] <= y1:
                raise ConfigError(f"env.{key} must lie off the board {board.tolist()}, got {p.tolist()}")
            starts[key] = p
        if np.linalg.norm(starts["blue"] - starts["green"]) <= 2 * grab_radius:
            raise ConfigError(f"env.green must be more than 2 * grab_radius from env.blue, got {starts['green'].tolist()}")
        i_lo, i_hi = intensity
        self.grab_radius = grab_radius
        self.arm = PlanarArm(lengths, steps=steps)
        self.reach = reach
        self.board = board
        self.starts = np.array([starts["blue"], starts["green"]])
        # per object (blue, green): low and high of (pitch, intensity)
        self.sound_low = np.array([[blue_pitch[0], i_lo], [green_pitch[0], i_lo]])
        self.sound_high = np.array([[blue_pitch[1], i_hi], [green_pitch[1], i_hi]])
        self.note_duration = note_duration
        self._rest: dict[str, np.ndarray] | None = None
        self._q0 = self.arm.joints(np.zeros(3))
        self._hand0 = self.arm.hand(self._q0)
        self.action_space = ActionSpace(-np.ones(6), np.ones(6))
        disc = (-reach * np.ones(2), reach * np.ones(2))
        lo, hi = self.sound_low, self.sound_high
        self.outcome_spaces = {
            "hand": OutcomeSpace(*disc, name="hand", description="hand position"),
            "blue": OutcomeSpace(*disc, name="blue", description="blue object position"),
            "green": OutcomeSpace(*disc, name="green", description="green object position"),
            "blue_sound": OutcomeSpace(lo[0], hi[0], name="blue_sound",
                                       description="(pitch MIDI, intensity dB) of the blue object's last sound"),
            "green_sound": OutcomeSpace(lo[1], hi[1], name="green_sound",
                                        description="(pitch MIDI, intensity dB) of the green object's last sound"),
            "tune": OutcomeSpace(lo.reshape(-1), hi.reshape(-1), name="tune",
                                 description="blue sound then green sound: (pitch, intensity, pitch, intensity)"),
        }
        self.reset()

    # ----------------------------------------------------------------- contract
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        super().reset(seed=seed)
        self.q, self.hand = self._q0, self._hand0
        self.objects = self.starts.copy()
        self.sounds: list[tuple[int, float, float, float]] = []   # (object, pitch, intensity, time)
        self._last = np.full((2, 3), np.nan)                      # per object: (order, pitch, intensity)
        self._n_primitives = 0
        if self._rest is None:                                    # the world at reset is always the same
            self._rest = self._outcomes()
        return {}

    def execute(self, actions: np.ndarray, record: bool = False) -> Observation:
        actions = self.action_space.check_compound(actions)
        trace = {"hand": [], "arm": [], "held": []} if record else {}
        for a in actions:
            self._primitive(a, trace)
        if record:
            trace.update(sounds=list(self.sounds), objects=self.objects.copy())
        return self._observation(trace)

    def observe(self) -> Observation:
        return self._observation({})

    # ------------------------------------------------------------- sound model
    def sound_at(self, obj: str, position) -> np.ndarray:
        """(pitch, intensity) of ``obj`` struck at ``position``: ``low + u (high - low)``, u the position in
        board units (NaN off the board)."""
        j = _object(obj)
        p = np.asarray(position, dtype=float)
        x0, y0, x1, y1 = self.board
        u = (p - [x0, y0]) / [x1 - x0, y1 - y0]
        if np.any(u < 0) or np.any(u > 1):
            return np.full(2, np.nan)
        return self.sound_low[j] + u * (self.sound_high[j] - self.sound_low[j])

    def placement_of(self, obj: str, sound) -> np.ndarray:
        """The board position where ``obj`` sounds ``sound`` = (pitch, intensity): the inverse of :meth:`sound_at`."""
        j = _object(obj)
        u = (np.asarray(sound, dtype=float) - self.sound_low[j]) / (self.sound_high[j] - self.sound_low[j])
        if np.any(u < -1e-12) or np.any(u > 1 + 1e-12):
            raise ValueError(f"sound {sound} is outside the {obj} object's range "
                             f"{self.sound_low[j].tolist()}..{self.sound_high[j].tolist()}")
        x0, y0, x1, y1 = self.board
        return np.array([x0, y0]) + np.clip(u, 0, 1) * [x1 - x0, y1 - y0]

    def waveform(self, obs: Observation, sample_rate: int = 22050) -> np.ndarray:
        """The samples of every sound a recorded episode made (``obs.trace["sounds"]``), in order,
        ``note_duration`` s each (:func:`sgim.envs.sound.synthesise`); ValueError when it made none."""
        sounds = np.array([[m, i] for _, m, i, _ in obs.trace["sounds"]]).reshape(-1, 2)
        if not len(sounds):
            raise ValueError("the episode made no sound (place an object on the board, then strike it "
                             "with a following primitive)")
        notes = np.column_stack([midi_to_hz(sounds[:, 0]), db_to_amplitude(sounds[:, 1])])
        return synthesise(notes, sample_rate, self.note_duration)

    # ------------------------------------------------------------ scripted solver
    def primitive_to(self, via, end) -> np.ndarray:
        """The primitive whose via and end postures put the hand at ``via`` then ``end`` (analytic IK)."""
        return self.arm.primitive_to(via, end)

    def play(self, obj: str, position, avoid=()) -> np.ndarray:
        """The two primitives that sound ``obj`` at the board ``position``: carry it there from its reset
        place, then strike it: pull the hand back by 3 grab radii and return.  The hand pulls back towards
        the base, or else in the direction (of 8) whose far half passes farthest from the ``avoid`` points
        (other objects lying on the board): the first keeping 2 grab radii from them, or the farthest."""
        p = np.asarray(position, dtype=float)
        avoid = np.asarray(avoid, dtype=float).reshape(-1, 2)
        inward = np.arctan2(-p[1], -p[0])
        best, back = -np.inf, None
        for k in (0, 1, -1, 2, -2, 3, -3, 4):
            t = inward + k * np.pi / 4
            candidate = p + 3 * self.grab_radius * np.array([np.cos(t), np.sin(t)])
            far_half = np.array([0.5 * (p + candidate), candidate])
            clear = segment_distances(far_half, avoid).min() if len(avoid) else np.inf
            if clear > best:
                best, back = clear, candidate
            if clear > 2 * self.grab_radius:
                break
        return np.array([self.primitive_to(self.starts[_object(obj)], p), self.primitive_to(back, p)])

    def demonstrate(self, space: str, rng: np.random.Generator) -> np.ndarray:
        """Scripted compound action for a random target of ``space``:

        hand: one primitive from rest to a point of the reach disc; blue,
        green: carry the object from its reset place to a point of the disc;
        blue_sound, green_sound: a uniform (pitch, intensity) of the object's
        range, played at its board position (:meth:`play`); tune: blue's
        then green's (four primitives).
        """

        def sound(obj):
            j = _object(obj)
            return self.placement_of(obj, self.sound_low[j] + rng.random(2) * (self.sound_high[j] - self.sound_low[j]))

        if space == "hand":
            return np.concatenate([np.zeros(3), self.arm.inverse(self.arm.sample_reachable(rng))])[None]
        if space in OBJECTS:
            return self.primitive_to(self.starts[_object(space)], self.arm.sample_reachable(rng))[None]
        if space in ("blue_sound", "green_sound"):
            obj = space.split("_")[0]
            return self.play(obj, sound(obj))
        if space == "tune":
            p_blue = sound("blue")
            return np.vstack([self.play("blue", p_blue), self.play("green", sound("green"), avoid=[p_blue])])
        raise ValueError(f"unknown outcome space {space!r}; spaces: {', '.join(_SPACES)}")

    def demonstrate_procedure(self, space: str, rng: np.random.Generator):
        """blue_sound at w: (blue at p, hand at p), p the board place of w; green_sound likewise; tune:
        (blue_sound, green_sound).  Returns the procedure and the scripted actions realising it."""
        from ..spaces import Procedure

        if space in ("blue_sound", "green_sound"):
            actions = self.demonstrate(space, rng)
            p = self.arm.hand(self.arm.joints(actions[0, 3:]))
            return Procedure((space.split("_")[0], "hand"), (p, p.copy())), actions
        if space == "tune":
            actions = self.demonstrate("tune", rng)
            notes = [self.sound_at(obj, self.arm.hand(self.arm.joints(actions[2 * j, 3:])))
                     for j, obj in enumerate(OBJECTS)]
            return Procedure(("blue_sound", "green_sound"), tuple(notes)), actions
        return super().demonstrate_procedure(space, rng)

    def default_teachers(self) -> dict[str, dict]:
        """Action teachers for hand and objects; teachers of actions or procedures for the sounds and the tune
        (cost 5, 200 demonstrations per space)."""
        return {
            "hand_teacher": teacher(["hand"], ["action"]),
            "object_teacher": teacher(list(OBJECTS), ["action"]),
            "sound_teacher": teacher(["blue_sound", "green_sound"], ["action", "procedure"]),
            "tune_teacher": teacher(["tune"], ["action", "procedure"]),
        }

    # ---------------------------------------------------------------- internals
    def _primitive(self, a: np.ndarray, trace: dict) -> None:
        q_end = self.arm.joints(a[3:])
        qpath = self.arm.joint_path(self.q, self.arm.joints(a[:3]), q_end)
        hand = self.arm.hand(qpath)
        held, path = grab(hand, self.objects, self.grab_radius, _MUST_ENTER)
        if held >= 0:
            s = self.sound_at(OBJECTS[held], self.objects[held])
            if not np.isnan(s[0]):
                # struck on the hand segment k (path = [object, hand[k + 1:]]); time in primitives
                k = len(hand) - len(path)
                t = self._n_primitives + (k + 1) / (len(hand) - 1)
                self._last[held] = (len(self.sounds), s[0], s[1])
                self.sounds.append((held, float(s[0]), float(s[1]), float(t)))
            self.objects[held] = path[-1]
        self.q, self.hand = q_end, hand[-1]
        self._n_primitives += 1
        if trace:
            trace["hand"].append(hand)
            trace["arm"].append(self.arm.points(qpath[[0, len(qpath) // 2, -1]]))
            trace["held"].append((held, path))

    def _outcomes(self) -> dict[str, np.ndarray]:
        blue, green = self._last[0, 1:].copy(), self._last[1, 1:].copy()
        in_order = self._last[0, 0] < self._last[1, 0]          # False when either is NaN
        return {
            "hand": self.hand.copy(),
            "blue": self.objects[0].copy(),
            "green": self.objects[1].copy(),
            "blue_sound": blue,
            "green_sound": green,
            "tune": np.concatenate([blue, green]) if in_order else np.full(4, np.nan),
        }

    def _observation(self, trace: dict) -> Observation:
        outcomes = self._outcomes()
        return Observation(outcomes, {k: self.changed(outcomes[k], self._rest[k]) for k in _SPACES}, trace)


def _object(obj: str) -> int:
    try:
        return OBJECTS.index(obj)
    except ValueError:
        raise ValueError(f"unknown object {obj!r}; objects: {', '.join(OBJECTS)}") from None
