"""Drawings of single episodes: one renderer per environment, from what the episode recorded.

An environment draws nothing: ``env.record_episode(actions)`` resets it, runs the
compound action and returns the :class:`~sgim.envs.Observation` whose ``trace``
holds what happened (the arm's path, grabs, strokes, sounds, bodies).  The
renderer registered in :data:`RENDERERS` for the environment's class (or the
nearest base class) draws it; an environment without one gets
:func:`draw_outcomes` (every outcome space's reached point in its box).  :func:`write_sound` writes the sounds an episode
made to a WAV file, for an environment with a ``waveform(observation,
sample_rate)`` (Setup2).
"""

from __future__ import annotations

import wave
from pathlib import Path
from typing import Callable

import numpy as np

from ..envs.arm_pen_joysticks import ArmPenJoysticks
from ..envs.arm_sounds import ArmSounds
from ..envs.gymnasium import GymnasiumEnv
from ..envs.mobile_push import MobilePush
from ..envs.simple_arm import SimpleArm
from ..envs.sound import note_name
from ..files import atomic_path
from .draw import _pyplot, mark_goal, save_figure


def render(env, actions: np.ndarray, path: str | Path, title: str = "", goal=None) -> Path:
    """Reset ``env``, execute ``actions`` and draw the episode to the PNG ``path``; ``goal`` = (space, raw goal),
    when given, is marked where the drawing can show it."""
    obs = env.record_episode(actions)
    draw = next((RENDERERS[c] for c in type(env).__mro__ if c in RENDERERS), draw_outcomes)
    return draw(env, obs, Path(path), title, goal)


def write_sound(env, actions: np.ndarray, path: str | Path, sample_rate: int = 22050) -> Path:
    """Reset ``env``, execute ``actions`` and write the sounds the episode made to the WAV ``path``.

    NotImplementedError for an environment that makes no sound; ValueError when the episode made none."""
    waveform = getattr(env, "waveform", None)
    if waveform is None:
        raise NotImplementedError(f"environment {env.name!r} makes no sound")
    return write_wav(path, waveform(env.record_episode(actions), sample_rate), sample_rate)


def write_wav(path: str | Path, samples: np.ndarray, sample_rate: int = 22050) -> Path:
    """Write mono ``samples`` in [-1, 1] as a 16-bit PCM WAV (atomically): round(32767 * clip(x, -1, 1))."""
    x = np.asarray(samples, dtype=float).reshape(-1)
    if not np.all(np.isfinite(x)):
        raise ValueError("samples must be finite")
    if isinstance(sample_rate, bool) or int(sample_rate) != sample_rate or sample_rate < 1000:
        raise ValueError(f"sample_rate must be an integer >= 1000, got {sample_rate!r}")
    pcm = np.round(np.clip(x, -1.0, 1.0) * 32767).astype("<i2")
    path = Path(path)
    with atomic_path(path) as tmp:
        with wave.open(str(tmp), "wb") as f:
            f.setnchannels(1)
            f.setsampwidth(2)
            f.setframerate(int(sample_rate))
            f.writeframes(pcm.tobytes())
    return path


def read_wav(path: str | Path) -> tuple[np.ndarray, int]:
    """Inverse of :func:`write_wav` for mono 16-bit files: (samples in [-1, 1], sample rate)."""
    with wave.open(str(path), "rb") as f:
        if f.getnchannels() != 1 or f.getsampwidth() != 2:
            raise ValueError(f"{path}: expected a mono 16-bit PCM WAV")
        rate = f.getframerate()
        data = np.frombuffer(f.readframes(f.getnframes()), dtype="<i2")
    return data.astype(float) / 32767, rate


def draw_simple_arm(env, obs, path: Path, title: str = "", goal=None) -> Path:
    """explauto's simple arm: every posture of the compound action (later ones darker) and the observed hand."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 5))
    postures = obs.trace["postures"]
    for i, q in enumerate(postures):
        pts = env.arm.points(q)
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="#333333", lw=3, ms=3, alpha=0.35 + 0.65 * (i + 1) / len(postures))
    ax.plot(*obs.outcomes["hand"], "*", color="#ff7f00", ms=12, label="observed hand")
    if goal is not None:
        mark_goal(ax, [goal[1]])
    space = env.outcome_spaces["hand"]
    ax.set_xlim(space.low[0], space.high[0])
    ax.set_ylim(space.low[1], space.high[1])
    ax.set_aspect("equal")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title or f"{env.name}: {len(postures)} posture(s)", fontsize=10)
    return save_figure(fig, path)


def draw_outcomes(env, obs, path: Path, title: str = "", goal=None) -> Path:
    """Any environment: one panel per outcome space, its reached point in the normalised box (a 2-D space as
    a point in the square, another as one bar per coordinate); the goal marked in its space."""
    plt = _pyplot()
    spaces = list(env.outcome_spaces.values())
    cols = min(3, len(spaces))
    rows = -(-len(spaces) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.2 * rows), squeeze=False)
    for ax, space in zip(axes.flat, spaces):
        u = space.normalise(obs.outcomes[space.name])
        g = space.normalise(goal[1]) if goal is not None and goal[0] == space.name else None
        changed = "changed" if obs.changed[space.name] else "unchanged"
        if space.dim == 2:
            ax.plot(*u, "o", color="#1f78b4", ms=8, label="reached")
            if g is not None:
                mark_goal(ax, [g])
            ax.set_xlim(-0.05, 1.05)
            ax.set_ylim(-0.05, 1.05)
            ax.set_aspect("equal")
        else:
            ax.bar(np.arange(space.dim), np.nan_to_num(u), color="#1f78b4", label="reached")
            if g is not None:
                ax.plot(np.arange(space.dim), g, "X", color="#e31a1c", ms=10, label="goal")
            ax.set_ylim(-0.05, 1.05)
            ax.set_xticks(np.arange(space.dim))
        ax.set_title(f"{space.name} ({changed})", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(spaces):]:
        ax.set_visible(False)
    fig.suptitle(title or f"{env.name}: the outcome reached in each space, normalised to its box", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def draw_arm_pen_joysticks(env, obs, path: Path, title: str = "", goal=None) -> Path:
    """Setup1: arm postures, hand path, objects, strokes and the character's screen; ``goal`` = (space, raw
    goal) is marked where it is a place (hand, pen, the drawing's two ends, the character)."""
    plt = _pyplot()
    from matplotlib.patches import Circle, Rectangle

    fig, (ax, screen) = plt.subplots(1, 2, figsize=(9, 5), gridspec_kw={"width_ratios": [3, 1.2]})
    x0, y0, x1, y1 = env.paper
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="#f4ecd8", ec="#b8a67a", label="paper"))
    ax.add_patch(Circle((0, 0), sum(env.arm.lengths), fill=False, ls=":", ec="#999999"))
    for j, base in enumerate(env.bases):
        ax.add_patch(Circle(base, env.joystick_range, fill=False, ec="#6a3d9a"))
        ax.plot(*obs.trace["knobs"][j], "o", color="#6a3d9a", ms=7)
        ax.annotate(f"joystick {j + 1}", base + [0, -0.17], ha="center", fontsize=8, color="#6a3d9a")
    ax.plot(*env.pen0, "s", mfc="none", mec="#1f78b4", ms=7, label="pen at reset")
    ax.plot(*obs.trace["pen"], "s", color="#1f78b4", ms=7, label="pen at end")
    n = _arm_paths(ax, obs)
    strokes = obs.trace["strokes"]
    for k, stroke in enumerate(strokes[:-1]):
        ax.plot(stroke[:, 0], stroke[:, 1], "-", color="#9ecae1", lw=2, label="earlier stroke" if k == 0 else None)
    if strokes:
        ax.plot(strokes[-1][:, 0], strokes[-1][:, 1], "-", color="#08306b", lw=2.5, label="last stroke = drawing")
        d = obs.outcomes["drawing"]
        ax.plot([d[0], d[2]], [d[1], d[3]], "o", color="#08306b", ms=5)
    if goal is not None and goal[0] in ("hand", "pen", "drawing"):
        mark_goal(ax, np.reshape(goal[1], (-1, 2)))
    _table(ax, 1.0, title or f"{env.name}: {n} primitive(s)")
    c = obs.outcomes["character"]
    if goal is not None and goal[0] == "character":
        mark_goal(screen, [goal[1]])
    screen.set_facecolor("#10243e")
    screen.plot(*c, "*", color="#ffd92f", ms=18)
    screen.set_xlim(-1.1, 1.1)
    screen.set_ylim(-1.1, 1.1)
    screen.set_aspect("equal")
    screen.set_title("screen: character", fontsize=10)
    screen.set_xlabel("x (joystick 1)")
    screen.set_ylabel("y (joystick 2)")
    fig.tight_layout()
    return save_figure(fig, path)


def _arm_paths(ax, obs) -> int:
    """Hand path and final arm posture of each primitive, later ones darker, numbered; returns their count."""
    n = len(obs.trace["hand"])
    for i, (hand, arm) in enumerate(zip(obs.trace["hand"], obs.trace["arm"])):
        alpha = 0.35 + 0.65 * (i + 1) / n
        ax.plot(hand[:, 0], hand[:, 1], "-", color="#ff7f00", lw=1, alpha=alpha, label="hand path" if i == 0 else None)
        ax.plot(arm[-1, :, 0], arm[-1, :, 1], "-o", color="#333333", lw=3, ms=3, alpha=alpha,
                label="arm at end of each primitive" if i == 0 else None)
        ax.annotate(str(i + 1), hand[-1] + 0.03, fontsize=9)
    return n


def _table(ax, reach: float, title: str) -> None:
    """Square equal-aspect axes around the reach disc, labelled, with the legend below."""
    lim = 1.05 * reach
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="lower center", fontsize=7, ncol=2)
    ax.set_title(title, fontsize=10)


_BLUE, _GREEN = "#1f5fbf", "#2ca02c"


def draw_arm_sounds(env, obs, path: Path, title: str = "", goal=None) -> Path:
    """Setup2: the table (arm, hand paths, blue and green objects, the sounding board and the strikes) and
    the sounds made (pitch against strike time, marker size by intensity; the tune when reached);
    ``goal`` = (space, raw goal) is marked where it is a place (hand, an object, where a sound is struck)."""
    plt = _pyplot()
    fig, (ax, notes) = plt.subplots(1, 2, figsize=(10.5, 5.2), gridspec_kw={"width_ratios": [3, 2]})
    n, sounds = _sounds_table(ax, env, obs, title, goal), obs.trace["sounds"]
    _sounds_made(notes, env, obs, n, sounds)
    fig.tight_layout()
    return save_figure(fig, path)


def _sounds_table(ax, env, obs, title: str, goal) -> int:
    """Setup2's table: board, reach, hand paths, objects carried, at reset and at the end, where sounds were
    struck, the goal; returns the number of primitives."""
    from matplotlib.patches import Circle, Rectangle

    colours = (_BLUE, _GREEN)
    x0, y0, x1, y1 = env.board
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="#fbe9c9", ec="#c08a3e", lw=1.2,
                           label="sounding board"))
    ax.add_patch(Circle((0, 0), env.reach, fill=False, ls=":", ec="#999999"))
    i_lo, i_hi = env.sound_low[0, 1], env.sound_high[0, 1]
    ax.annotate(f"intensity {i_lo:.0f} \u2192 {i_hi:.0f} dB", (x1 + 0.015, (y0 + y1) / 2), ha="left", va="center",
                rotation=90, fontsize=7.5, color="#8a5a1e")
    for j, (name, y, va) in enumerate((("blue", y0 + 0.012, "bottom"), ("green", y1 - 0.012, "top"))):
        lo, hi = env.sound_low[j, 0], env.sound_high[j, 0]
        ax.annotate(f"{name} pitch {note_name(lo)} \u2192 {note_name(hi)}", ((x0 + x1) / 2, y), ha="center", va=va,
                    fontsize=7.5, color=colours[j])
    n = _arm_paths(ax, obs)
    for i, (held, carried) in enumerate(obs.trace["held"]):
        if held >= 0:
            ax.plot(carried[:, 0], carried[:, 1], "--", color=colours[held], lw=1.2, alpha=0.8,
                    label="object carried" if i == 0 else None)
    for j, name in enumerate(("blue", "green")):
        ax.plot(*env.starts[j], "s", mfc="none", mec=colours[j], mew=1.5, ms=9, label=f"{name} at reset")
        ax.plot(*obs.trace["objects"][j], "s", color=colours[j], ms=9, label=f"{name} at end")
    sounds = obs.trace["sounds"]
    for k, (j, pitch, level, t) in enumerate(sounds):
        where = env.placement_of(("blue", "green")[j], [pitch, level])
        ax.plot(*where, "*", color="#d62728", ms=13, mec="white", mew=0.6, label="struck: sounds" if k == 0 else None)
        ax.annotate(f"\u266a{k + 1}", where + [0.03, -0.07], fontsize=9, color="#d62728")
    if goal is not None:
        space, g = goal
        if space in ("hand", "blue", "green"):
            mark_goal(ax, [g])
        elif space in ("blue_sound", "green_sound"):
            mark_goal(ax, [env.placement_of(space.split("_")[0], g)])
        elif space == "tune":
            mark_goal(ax, [env.placement_of(o, s) for o, s in zip(("blue", "green"), np.reshape(g, (2, 2)))])
    _table(ax, env.reach, title or f"{env.name}: {n} primitive(s), {len(sounds)} sound(s)")
    return n


def _sounds_made(notes, env, obs, n: int, sounds: list) -> None:
    """Setup2's sounds: pitch against strike time, marker size by intensity, each object's range, the tune."""
    colours = (_BLUE, _GREEN)
    i_lo, i_hi = env.sound_low[0, 1], env.sound_high[0, 1]
    for j, name in enumerate(("blue", "green")):
        lo, hi = env.sound_low[j, 0], env.sound_high[j, 0]
        notes.axhspan(lo, hi, color=colours[j], alpha=0.08)
        notes.annotate(f"{name} range", (0.02, hi - 0.4), xycoords=("axes fraction", "data"), va="top",
                       fontsize=8, color=colours[j])
    for k, (j, pitch, level, t) in enumerate(sounds):
        size = 30 + 270 * (level - i_lo) / (i_hi - i_lo)
        notes.scatter([t], [pitch], s=size, color=colours[j], edgecolor="black", zorder=3)
        notes.annotate(f"\u266a{k + 1} {note_name(pitch)} ({pitch:.1f})\n{level:.1f} dB", (t, pitch),
                       xytext=(8, 6), textcoords="offset points", fontsize=8)
    tune = obs.outcomes["tune"]
    if not np.isnan(tune).any():
        head = f"tune: {note_name(tune[0])} {tune[1]:.0f} dB, then {note_name(tune[2])} {tune[3]:.0f} dB"
    else:
        head = "no tune (needs a blue sound, then a green one)" if sounds else "no sound made"
    notes.set_title(f"sounds made\n{head}", fontsize=10)
    notes.set_xlim(0, max(n, 1) + 0.6)
    low, high = env.sound_low[:, 0].min(), env.sound_high[:, 0].max()
    notes.set_ylim(low - 2, high + 3)
    ticks = np.arange(np.ceil(low / 12) * 12, high + 1, 12)
    notes.set_yticks(ticks, [f"{note_name(m)} ({m:.0f})" for m in ticks])
    notes.set_xticks(range(0, n + 1))
    notes.set_xlabel("strike time (primitives)")
    notes.set_ylabel("pitch (MIDI)")
    notes.grid(alpha=0.3)
    notes.scatter([], [], s=30, color="grey", label=f"{i_lo:.0f} dB")
    notes.scatter([], [], s=300, color="grey", label=f"{i_hi:.0f} dB")
    notes.legend(loc="lower right", fontsize=7, title="intensity", title_fontsize=7, labelspacing=1.2)


def draw_mobile_push(env, obs, path: Path, title: str = "", goal=None) -> Path:
    """Setup3: walls, obstacles (red), cylinders (green, radius written), button, robot and object paths;
    ``goal`` = (space, raw goal) is marked where it is a place (cylinder<i>_rel: from the robot's end)."""
    plt = _pyplot()
    from matplotlib.patches import Circle, Rectangle

    W, H = env.physics.width, env.physics.height
    start, end, R = obs.trace["start"], obs.trace["end"], env.physics.robot_radius
    robot_paths = obs.trace["robot"]
    fig, ax = plt.subplots(figsize=(6.4, 6.8))
    m = 0.04 * max(W, H)
    ax.add_patch(Rectangle((-m, -m), W + 2 * m, H + 2 * m, color="#555555", zorder=0))
    ax.add_patch(Rectangle((0, 0), W, H, color="#f7f7f2", zorder=0))
    for j, (c, r) in enumerate(zip(end.obstacles, end.obstacle_radius)):
        ax.add_patch(Circle(c, r, color=_shade("#b2182b", "#e7787a", end.obstacle_colour[j]), ec="#67001f",
                            hatch="xx", zorder=2, label="fixed obstacle" if j == 0 else None))
        ax.annotate(f"r={r:.0f}", c + [0, -r - 11], ha="center", fontsize=7, color="#67001f")
    b = env.button
    pressed = bool(obs.outcomes["button"][0])
    ax.plot(*b, "s", ms=10, mfc="#ffd92f" if pressed else "none", mec="#8c6d00", mew=1.8, zorder=8,
            label="button (pressed)" if pressed else "button")
    ax.annotate("button", b + [9, -4], fontsize=7.5, color="#8c6d00", zorder=8)
    _draw_cylinders(ax, env.n_cyl, start, end, obs.trace["cylinders"])
    ax.add_patch(Circle(start.robot, R, fill=False, ec="#2166ac", ls="--", lw=1, zorder=2, label="robot at start"))
    n = len(robot_paths)
    for k, p in enumerate(robot_paths):
        ax.plot(p[:, 0], p[:, 1], "-", color="#2166ac", lw=1.8, alpha=0.45 + 0.55 * (k + 1) / n, zorder=5,
                label="robot path" if k == 0 else None)
        ax.plot(*p[-1], "o", color="#2166ac", ms=3, zorder=6)
        ax.annotate(str(k + 1), p[-1] + [4, 4], fontsize=8, color="#053061", zorder=7)
    ax.add_patch(Circle(end.robot, R, color="#4393c3", alpha=0.6, zorder=5, label="robot at end"))
    lo, hi = np.array([-m, -m]), np.array([W + m, H + m])
    if goal is not None and goal[0] != "button":
        where = np.asarray(goal[1], dtype=float) + (end.robot if goal[0].endswith("_rel") else 0.0)
        mark_goal(ax, [where], "goal" + (" (relative to the robot at end)" if goal[0].endswith("_rel") else ""))
        lo, hi = np.minimum(lo, where - m), np.maximum(hi, where + m)     # a relative goal may lie outside
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (u)")
    ax.set_ylabel("y (u)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), fontsize=7.5, ncol=4, frameon=False)
    ax.set_title(title or f"{env.name}: {n} primitive(s), button {'pressed' if pressed else 'not pressed'}",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def _shade(base: str, light: str, code: float) -> tuple:
    """The colour between ``light`` (code 0) and ``base`` (code 1): an object's colour code as a shade."""
    from matplotlib.colors import to_rgb
    return tuple(np.array(to_rgb(base)) + (np.array(to_rgb(light)) - np.array(to_rgb(base))) * (1 - float(code)))


def _draw_cylinders(ax, n_cyl: int, start, end, cyl_paths) -> None:
    """Each cylinder at start (dashed), its path, at end (filled, its angle as a white spoke) with its radius."""
    from matplotlib.patches import Circle
    for i in range(n_cyl):
        colour = _shade("#1b7837", "#7fbf7b", end.cylinder_colour[i])
        r = end.cylinder_radius[i]
        ax.add_patch(Circle(start.cylinders[i], r, fill=False, ec=colour, ls="--", lw=1, zorder=2,
                            label="cylinder at start" if i == 0 else None))
        path_i = np.vstack([p[:, i] for p in cyl_paths])
        ax.plot(path_i[:, 0], path_i[:, 1], "-", color=colour, lw=1.2, zorder=3)
        c = end.cylinders[i]
        ax.add_patch(Circle(c, r, color=colour, alpha=0.85, zorder=4, label="cylinder at end" if i == 0 else None))
        ax.plot([c[0], c[0] + r * np.cos(end.angles[i])], [c[1], c[1] + r * np.sin(end.angles[i])], "-",
                color="white", lw=1, zorder=5)
        ax.annotate(f"{i + 1}: r={r:.0f}", c + [0, r + 4], ha="center", fontsize=8, color="#00441b", zorder=6)

def draw_paths(env, obs, path: Path, title: str = "", goal=None) -> Path:
    """An environment that records each outcome's path (``trace["outcomes"]``, e.g. Gymnasium's, per control
    step): one panel per outcome space, the path of its first two coordinates from start (o) to end (*) in
    the space's box, the goal marked in its space."""
    plt = _pyplot()
    paths = obs.trace["outcomes"]
    spaces = [env.outcome_spaces[k] for k in paths]
    fig, axes = plt.subplots(1, len(spaces), figsize=(4.4 * len(spaces), 4.6), squeeze=False)
    for ax, space in zip(axes.flat, spaces):
        p = np.asarray(paths[space.name], float)
        x, y = p[:, 0], p[:, 1] if p.shape[1] > 1 else np.zeros(len(p))
        ax.plot(x, y, "-", color="#1f78b4", lw=1.5, label="path")
        ax.plot(x[0], y[0], "o", mfc="none", mec="#1f78b4", ms=8, label="start")
        ax.plot(x[-1], y[-1], "*", color="#ff7f00", ms=13, label="end")
        lo, hi = space.low[:2].copy(), space.high[:2].copy()
        if goal is not None and goal[0] == space.name:
            g = np.asarray(goal[1], float)[:2]
            mark_goal(ax, [[g[0], g[1] if g.size > 1 else 0.0]])
            pad = 0.05 * (hi - lo)
            lo, hi = np.minimum(lo, g - pad), np.maximum(hi, g + pad)
        ax.set_xlim(lo[0], hi[0])
        if space.dim > 1:
            ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal" if space.dim > 1 else "auto")
        ax.set_title(f"{space.name} ({'changed' if obs.changed[space.name] else 'unchanged'})", fontsize=10)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower left", fontsize=7)
    fig.suptitle(title or f"{env.name}: the path of each outcome over the episode (axes: the space's box)",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


RENDERERS: dict[type, Callable] = {
    ArmPenJoysticks: draw_arm_pen_joysticks,
    ArmSounds: draw_arm_sounds,
    MobilePush: draw_mobile_push,
    SimpleArm: draw_simple_arm,
    GymnasiumEnv: draw_paths,
}
"""The renderer of each environment class (a subclass takes its base's); :func:`draw_outcomes` for any other."""
