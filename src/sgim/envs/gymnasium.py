"""Gymnasium environments as sgim environments (``pip install 'sgim[gymnasium]'``).

:class:`GymnasiumEnv` wraps a Gymnasium environment (``gymnasium.make(id)``,
unwrapped: no time limit, an episode is as long as its compound action) and is
configured by TOML-friendly keys, so ``sgim run --env gymnasium --set
'env.id="Pusher-v5"' ...`` needs no code.  Two presets: ``gym-reacher`` and
``gym-pusher`` (MuJoCo).

Primitive (``primitive``)
    ``"posture"``: a primitive ``a in [-1, 1]^J`` is a posture target of the
    ``joints`` (default: every actuated joint), ``q* = lo + (a + 1) / 2 (hi - lo)``
    over each joint's range (``joint_ranges`` narrows it; an unlimited joint
    has [-pi, pi]); for ``steps`` control steps a PD controller
    ``u = kp (q* - q) - kd dq/dt`` (``gains`` = (kp, kd)), clipped to the
    actuators' control range, drives every actuated joint, the others to 0.
    ``"constant"``: a primitive ``a in [-1, 1]^m`` is one action (scaled to
    the Gymnasium action box) held for ``steps`` steps.

Outcome spaces (``outcomes``, a table name -> spec)
    ``"body:NAME"`` the (x, y) position of MuJoCo body NAME, ``"body:NAME:xyz"``
    the axes given; ``"obs:A:B"`` the slice [A, B) of the observation.  Each
    observed at the end of the episode; ``changed`` when it moved more than
    ``tolerance`` from its value at reset.

Bounds (``bounds``)
    ``"auto"``: measured from ``bounds_episodes`` random compound actions of 1 to 4 primitives
    from the start world (seed ``2**31 - 1``, held out from every run seed), each coordinate's
    [min, max] widened by ``margin`` of its range (at least 1e-3 on each side); or a table
    name -> [[low...], [high...]].  Outcomes are never clipped: the box is where goals are
    drawn and what normalises distances (errors in raw units are in metrics.parquet too).

World (``world_seed``)
    Gymnasium environments randomise their start (Reacher's target, Pusher's object and goal).
    An integer pins it: every ``reset`` is ``gymnasium reset(seed=world_seed)``.  ``None``
    randomises it from the run's generator at every reset; the context is then the observation
    at reset, ``start``, and each outcome's value at reset, ``<k>_start``: every outcome is
    observed relative to it (``context_frames``), and the static inverse model of k compares
    contexts on ``<k>_start`` alone (``model_context``: what the wrapper knows to matter, where
    the thing started; CHIME reads every context space).

State
    ``get_state`` holds the generator and MuJoCo's whole integration state
    (``mj_getState(..., mjSTATE_INTEGRATION)``), so a checkpoint resumes exactly.
"""

from __future__ import annotations

import numpy as np

from ..config import ConfigError, at_least, between, each, positive
from ..spaces import ActionSpace, OutcomeSpace
from .base import EnvParam, Environment, Observation

PRIMITIVES = ("posture", "constant")
BOUNDS_SEED = 2**31 - 1
"""The seed of the random exploration that measures ``auto`` bounds: held out from every run seed."""
_BOUNDS: dict[tuple, dict] = {}
"""Measured bounds per (class, parameters) within a process: an environment is built several times per run."""


def _choice(*names):
    return (lambda v: v in names), f"one of {', '.join(names)}"


def _gymnasium():
    try:
        import gymnasium
    except ImportError:
        raise ConfigError("Gymnasium environments need gymnasium (and mujoco for MuJoCo ones): "
                          "pip install 'sgim[gymnasium]'") from None
    return gymnasium


class GymnasiumEnv(Environment):
    """A Gymnasium environment with posture or constant primitives and named outcome spaces (module docstring)."""

    name = "gymnasium"
    description = "any Gymnasium environment: posture (PD) or constant primitives, outcomes from bodies or the observation"

    PARAMETERS = {
        "id": EnvParam("the Gymnasium environment id (gymnasium.make)"),
        "make": EnvParam("more keyword arguments of gymnasium.make (a table)"),
        "primitive": EnvParam("a primitive is a posture target reached by a PD controller, or a constant action",
                              _choice(*PRIMITIVES)),
        "joints": EnvParam("joints a posture moves, by MuJoCo name (default: every actuated joint)"),
        "joint_ranges": EnvParam("a narrower [low, high] for some joints (a table joint -> [low, high])"),
        "steps": EnvParam("control steps per primitive", between(1, 10_000)),
        "gains": EnvParam("(kp, kd) of the PD controller, in control units", each(at_least(0.0))),
        "outcomes": EnvParam("outcome spaces: a table name -> 'body:NAME[:axes]' or 'obs:A:B'"),
        "bounds": EnvParam("'auto' (measured by random exploration) or a table name -> [[low...], [high...]]"),
        "margin": EnvParam("auto bounds are widened by this share of the measured range", between(0.0, 10.0)),
        "bounds_episodes": EnvParam("random episodes that measure auto bounds", between(10, 100_000)),
        "world_seed": EnvParam("the Gymnasium reset seed of every episode (the world pinned); none: randomised, "
                               "the start observed as context"),
        "tolerance": EnvParam("an outcome changed when a coordinate moved more than this", positive()),
    }

    def __init__(
        self,
        id: str = "Reacher-v5",
        make: dict | None = None,
        primitive: str = "posture",
        joints: list[str] | None = None,
        joint_ranges: dict | None = None,
        steps: int = 25,
        gains: tuple[float, float] = (3.0, 0.2),
        outcomes: dict | None = None,
        bounds: str | dict = "auto",
        margin: float = 0.1,
        bounds_episodes: int = 200,
        world_seed: int | None = 0,
        tolerance: float = 1e-4,
    ) -> None:
        super().__init__()
        gymnasium = _gymnasium()
        try:
            self.gym = gymnasium.make(id, disable_env_checker=True, **(make or {})).unwrapped
        except Exception as e:   # gymnasium's errors for a bad id or argument vary by version
            raise ConfigError(f"env.id: gymnasium.make({id!r}) failed: {type(e).__name__}: {str(e).splitlines()[0]}") from None
        self.primitive, self.steps, self.world_seed = primitive, steps, world_seed
        self.kp, self.kd = gains
        self.change_tolerance = tolerance
        self._mujoco = hasattr(self.gym, "model") and hasattr(self.gym, "data")
        box = self.gym.action_space
        if not isinstance(box, gymnasium.spaces.Box) or len(box.shape) != 1:
            raise ConfigError(f"env.id: {id}'s action space is {box}; sgim's primitives need a one-dimensional "
                              "continuous (Box) action space")
        self._ctrl_low, self._ctrl_high = np.asarray(box.low, float), np.asarray(box.high, float)
        if primitive == "posture":
            self._posture_setup(joints, joint_ranges or {})
            self.action_space = ActionSpace(-np.ones(len(self._joints)), np.ones(len(self._joints)))
        else:
            self.action_space = ActionSpace(-np.ones(self._ctrl_low.size), np.ones(self._ctrl_low.size))
        outcomes = outcomes or {"fingertip": "body:fingertip"}
        self._readers = {name: self._reader(name, spec) for name, spec in outcomes.items()}
        self.outcome_spaces = {}
        self.context_spaces = {}
        self._obs = self._reset_gym()
        self._rest = self._outcomes()
        measured = self._bounds(bounds, margin, bounds_episodes)
        self.outcome_spaces = {k: OutcomeSpace(lo, hi, name=k, description=f"{outcomes[k]} of {id}")
                               for k, (lo, hi) in measured.items() if k != "start"}
        if world_seed is None:
            lo, hi = measured["start"]
            self.context_spaces = {"start": OutcomeSpace(lo, hi, name="start", description=f"{id}'s observation at reset")}
            for k in self._readers:
                lo, hi = measured.get(f"{k}_start", measured[k])
                self.context_spaces[f"{k}_start"] = OutcomeSpace(lo, hi, name=f"{k}_start", description=f"{k} at reset")
            self.context_frames = {k: f"{k}_start" for k in self._readers}
            self.model_context = {k: (f"{k}_start",) for k in self._readers}
        self.reset(seed=0)

    # ----------------------------------------------------------------- set-up
    def _posture_setup(self, joints: list[str] | None, ranges: dict) -> None:
        if not self._mujoco:
            raise ConfigError(f"env.primitive: 'posture' needs a MuJoCo environment; use 'constant' for {self.gym!r}")
        import mujoco

        m = self.gym.model
        actuated = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu) if m.actuator_trntype[a] == 0}
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
        if joints is None:
            joints = [names[j] for j in actuated]
        for j in list(joints) + list(ranges):
            if j not in names or names.index(j) not in actuated:
                raise ConfigError(f"env.joints: {j!r} is not an actuated joint; actuated: "
                                  f"{', '.join(names[j] for j in actuated)}")
        self._joints = [names.index(j) for j in joints]
        self._actuated = actuated
        lo, hi = [], []
        for j in self._joints:
            r = ranges.get(names[j])
            if r is None:
                r = m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi)
            elif not (isinstance(r, list) and len(r) == 2 and r[0] < r[1]):
                raise ConfigError(f"env.joint_ranges: {names[j]!r} needs [low, high] with low < high, got {r!r}")
            lo.append(float(r[0]))
            hi.append(float(r[1]))
        self._q_low, self._q_high = np.array(lo), np.array(hi)
        qadr, dadr = m.jnt_qposadr, m.jnt_dofadr
        self._all = sorted(actuated)                        # every actuated joint: targets 0 unless moved
        self._qadr = np.array([qadr[j] for j in self._all])
        self._dadr = np.array([dadr[j] for j in self._all])
        self._act = np.array([actuated[j] for j in self._all])
        self._moved = np.array([self._all.index(j) for j in self._joints])

    def _reader(self, name: str, spec):
        where = f"env.outcomes: {name!r}"
        if not isinstance(spec, str):
            raise ConfigError(f"{where} must be 'body:NAME[:axes]' or 'obs:A:B', got {spec!r}")
        kind, _, rest = spec.partition(":")
        if kind == "body":
            if not self._mujoco:
                raise ConfigError(f"{where}: bodies need a MuJoCo environment; use 'obs:A:B'")
            import mujoco

            body, _, axes = rest.partition(":")
            i = mujoco.mj_name2id(self.gym.model, mujoco.mjtObj.mjOBJ_BODY, body)
            if i < 0:
                raise ConfigError(f"{where}: no body {body!r}")
            axes = axes or "xy"
            if not axes or any(a not in "xyz" for a in axes) or len(set(axes)) != len(axes):
                raise ConfigError(f"{where}: axes must be letters of 'xyz', got {axes!r}")
            index = np.array(["xyz".index(a) for a in axes])
            data = self.gym.data
            return lambda obs: data.xpos[i, index].copy()
        if kind == "obs":
            try:
                a, b = (int(x) for x in rest.split(":"))
            except ValueError:
                raise ConfigError(f"{where}: 'obs:A:B' needs two integers, got {spec!r}") from None
            size = int(np.prod(self.gym.observation_space.shape))
            if not 0 <= a < b <= size:
                raise ConfigError(f"{where}: slice [{a}, {b}) outside the observation of size {size}")
            return lambda obs: np.asarray(obs, float).reshape(-1)[a:b].copy()
        raise ConfigError(f"{where} must be 'body:NAME[:axes]' or 'obs:A:B', got {spec!r}")

    def _bounds(self, bounds, margin: float, episodes: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each outcome space's (low, high), and the start observation's when the world is randomised (measured
        when a table of bounds does not give it; each outcome's start has the outcome's bounds)."""
        names = list(self._readers) + (["start"] if self.world_seed is None else [])
        if isinstance(bounds, dict):
            out = {}
            if "start" in names and "start" not in bounds:
                out["start"] = self._measured(["start"], margin, episodes)["start"]
                names.remove("start")
            for k in names:
                if k not in bounds:
                    raise ConfigError(f"env.bounds: no bounds for {k!r}; give every outcome space or 'auto'")
                try:
                    lo, hi = (np.asarray(x, float) for x in bounds[k])
                except (TypeError, ValueError):
                    raise ConfigError(f"env.bounds: {k!r} needs [[low...], [high...]], got {bounds[k]!r}") from None
                dim = len(self._value(k))
                if lo.shape != (dim,) or hi.shape != (dim,) or not np.all(np.isfinite(lo) & np.isfinite(hi) & (hi > lo)):
                    raise ConfigError(f"env.bounds: {k!r} needs {dim} finite lows below {dim} highs, got {bounds[k]!r}")
                out[k] = (lo, hi)
            return out
        if bounds != "auto":
            raise ConfigError(f"env.bounds must be 'auto' or a table of [[low...], [high...]], got {bounds!r}")
        return self._measured(names, margin, episodes)

    def _measured(self, names: list[str], margin: float, episodes: int) -> dict:
        """:meth:`_measure` of ``names``, once per (class, parameters, names) within a process."""
        key = (type(self), repr(sorted(self._parameters.items())), tuple(names))
        if key not in _BOUNDS:
            _BOUNDS[key] = self._measure(names, margin, episodes)
        return {k: (lo.copy(), hi.copy()) for k, (lo, hi) in _BOUNDS[key].items()}

    def _measure(self, names: list[str], margin: float, episodes: int) -> dict:
        rng = np.random.default_rng(BOUNDS_SEED)
        seen = {k: [self._value(k)] for k in names}
        for _ in range(episodes):
            self._obs = self._reset_gym(int(rng.integers(2**31)) if self.world_seed is None else None)
            if "start" in seen:
                seen["start"].append(self._value("start"))
            for a in self.action_space.sample(rng, int(rng.integers(1, 5))):
                self._primitive(a, None)
            for k in self._readers:
                if k in seen:
                    seen[k].append(self._value(k))
        out = {}
        for k, values in seen.items():
            v = np.asarray(values, float)
            lo, hi = np.nanmin(v, axis=0), np.nanmax(v, axis=0)
            pad = np.maximum(margin * (hi - lo), 1e-3)
            out[k] = (lo - pad, hi + pad)
        return out

    # ----------------------------------------------------------------- contract
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        super().reset(seed=seed)
        world = None if self.world_seed is not None else int(self.np_random.integers(2**31))
        self._obs = self._reset_gym(world)
        self._rest = self._outcomes()
        if not self.context_spaces:
            return {}
        return {"start": self._value("start"), **{f"{k}_start": v.copy() for k, v in self._rest.items()}}

    def execute(self, actions: np.ndarray, record: bool = False) -> Observation:
        actions = self.action_space.check_compound(actions)
        trace = {k: [self._value(k)] for k in self._readers} if record else None
        for a in actions:
            self._primitive(a, trace)
        obs = self.observe()
        if record:
            obs.trace = {"outcomes": {k: np.array(v) for k, v in trace.items()}}
        return obs

    def observe(self) -> Observation:
        outcomes = self._outcomes()
        return Observation(outcomes, {k: self.changed(v, self._rest[k]) for k, v in outcomes.items()})

    def get_state(self) -> dict:
        state = {"np_random": self.np_random.bit_generator.state, "obs": np.asarray(self._obs, float).copy(),
                 "rest": {k: v.copy() for k, v in self._rest.items()}}
        if self._mujoco:
            import mujoco

            m, d = self.gym.model, self.gym.data
            spec = mujoco.mjtState.mjSTATE_INTEGRATION
            physics = np.empty(mujoco.mj_stateSize(m, spec))
            mujoco.mj_getState(m, d, physics, spec)
            state["physics"] = physics
        return state

    def set_state(self, state: dict) -> None:
        self.np_random.bit_generator.state = state["np_random"]
        self._obs = np.asarray(state["obs"], float).copy()
        self._rest = {k: np.asarray(v, float).copy() for k, v in state["rest"].items()}
        if self._mujoco:
            import mujoco

            m, d = self.gym.model, self.gym.data
            mujoco.mj_setState(m, d, np.asarray(state["physics"], float), mujoco.mjtState.mjSTATE_INTEGRATION)
            mujoco.mj_forward(m, d)

    # ---------------------------------------------------------------- internals
    def _reset_gym(self, seed: int | None = None):
        obs, _ = self.gym.reset(seed=self.world_seed if seed is None else seed)
        return obs

    def _value(self, k: str) -> np.ndarray:
        if k == "start":
            return np.asarray(self._obs, float).reshape(-1).copy()
        return np.asarray(self._readers[k](self._obs), float)

    def _outcomes(self) -> dict[str, np.ndarray]:
        return {k: self._value(k) for k in self._readers}

    def _primitive(self, a: np.ndarray, trace: dict | None) -> None:
        if self.primitive == "constant":
            u = self._ctrl_low + (a + 1.0) / 2.0 * (self._ctrl_high - self._ctrl_low)
            for _ in range(self.steps):
                self._obs = self.gym.step(u)[0]
                if trace is not None:
                    for k in trace:
                        trace[k].append(self._value(k))
            return
        target = np.zeros(len(self._all))
        target[self._moved] = self._q_low + (a + 1.0) / 2.0 * (self._q_high - self._q_low)
        d = self.gym.data
        u = np.zeros(self._ctrl_low.size)
        for _ in range(self.steps):
            u[self._act] = self.kp * (target - d.qpos[self._qadr]) - self.kd * d.qvel[self._dadr]
            self._obs = self.gym.step(np.clip(u, self._ctrl_low, self._ctrl_high))[0]
            if trace is not None:
                for k in trace:
                    trace[k].append(self._value(k))


class GymReacher(GymnasiumEnv):
    """Preset: MuJoCo Reacher-v5, posture primitives of its 2 joints, the fingertip's (x, y); the target pinned;
    the bounds ``auto`` measures with 5,000 episodes, rounded out (``env.bounds="auto"`` measures again)."""

    name = "gym-reacher"
    description = "Gymnasium MuJoCo Reacher-v5: 2-joint arm, posture primitives (PD), fingertip position"
    DEFAULTS = {"outcomes": {"fingertip": "body:fingertip"},
                "bounds": {"fingertip": [[-0.26, -0.26], [0.26, 0.26]]}}


class GymPusher(GymnasiumEnv):
    """Preset: MuJoCo Pusher-v5, posture primitives of shoulder pan, shoulder lift and elbow flex (ranges that
    sweep the table), the fingertip's and the object's (x, y); the world pinned (seed 1: the object within
    the sweep); the bounds ``auto`` measures with 5,000 episodes, rounded out."""

    name = "gym-pusher"
    description = "Gymnasium MuJoCo Pusher-v5: 7-DoF arm, posture primitives of 3 joints (PD), fingertip and object"
    DEFAULTS = {
        "id": "Pusher-v5",
        "joints": ["r_shoulder_pan_joint", "r_shoulder_lift_joint", "r_elbow_flex_joint"],
        "joint_ranges": {"r_shoulder_pan_joint": [0.2, 1.2], "r_shoulder_lift_joint": [0.6, 1.4],
                         "r_elbow_flex_joint": [-1.6, -0.2]},
        "steps": 30,
        "gains": [10.0, 1.0],
        "outcomes": {"fingertip": "body:tips_arm", "object": "body:object"},
        "bounds": {"fingertip": [[0.03, -0.68], [0.9, 0.22]], "object": [[0.53, -0.31], [0.73, -0.07]]},
        "world_seed": 1,
    }
