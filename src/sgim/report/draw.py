"""Drawings of single episodes (PNG), made by the environments' ``render``."""

from __future__ import annotations

from pathlib import Path


from ..experiments.files import atomic_path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def render_arm_episode(env, obs, path: Path, title: str = "") -> Path:
    """Setup1: arm postures, hand path, objects, strokes and the character's screen."""
    plt = _pyplot()
    from matplotlib.patches import Circle, Rectangle

    fig, (ax, screen) = plt.subplots(1, 2, figsize=(9, 5), gridspec_kw={"width_ratios": [3, 1.2]})
    x0, y0, x1, y1 = env.paper
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="#f4ecd8", ec="#b8a67a", label="paper"))
    ax.add_patch(Circle((0, 0), sum(env.arm.lengths), fill=False, ls=":", ec="#999999"))
    for j, base in enumerate(env.bases):
        ax.add_patch(Circle(base, env.joystick_range, fill=False, ec="#6a3d9a"))
        ax.plot(*env.knobs[j], "o", color="#6a3d9a", ms=7)
        ax.annotate(f"joystick {j + 1}", base + [0, -0.17], ha="center", fontsize=8, color="#6a3d9a")
    ax.plot(*env.pen0, "s", mfc="none", mec="#1f78b4", ms=7, label="pen at reset")
    ax.plot(*env.pen, "s", color="#1f78b4", ms=7, label="pen at end")
    n = len(obs.trace["hand"])
    for i, (hand, arm) in enumerate(zip(obs.trace["hand"], obs.trace["arm"])):
        alpha = 0.35 + 0.65 * (i + 1) / n
        ax.plot(hand[:, 0], hand[:, 1], "-", color="#ff7f00", lw=1, alpha=alpha, label="hand path" if i == 0 else None)
        ax.plot(arm[-1, :, 0], arm[-1, :, 1], "-o", color="#333333", lw=3, ms=3, alpha=alpha,
                label="arm at end of each primitive" if i == 0 else None)
        ax.annotate(str(i + 1), hand[-1] + 0.03, fontsize=9)
    strokes = obs.trace["strokes"]
    for k, stroke in enumerate(strokes[:-1]):
        ax.plot(stroke[:, 0], stroke[:, 1], "-", color="#9ecae1", lw=2, label="earlier stroke" if k == 0 else None)
    if strokes:
        ax.plot(strokes[-1][:, 0], strokes[-1][:, 1], "-", color="#08306b", lw=2.5, label="last stroke = drawing")
        d = obs.outcomes["drawing"]
        ax.plot([d[0], d[2]], [d[1], d[3]], "o", color="#08306b", ms=5)
    ax.set_xlim(-1.05, 1.05)
    ax.set_ylim(-1.05, 1.05)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="lower center", fontsize=7, ncol=2)
    ax.set_title(title or f"{env.name}: {n} primitive(s)", fontsize=10)
    c = obs.outcomes["character"]
    screen.set_facecolor("#10243e")
    screen.plot(*c, "*", color="#ffd92f", ms=18)
    screen.set_xlim(-1.1, 1.1)
    screen.set_ylim(-1.1, 1.1)
    screen.set_aspect("equal")
    screen.set_title("screen: character", fontsize=10)
    screen.set_xlabel("x (joystick 1)")
    screen.set_ylabel("y (joystick 2)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def figure(**kwargs):
    """A matplotlib Figure outside pyplot (no global state: safe in threads, no pyplot import)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def save_figure(fig, path: Path) -> Path:
    """Save a matplotlib figure atomically as PNG and close it (when pyplot manages it)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    if getattr(fig.canvas, "manager", None) is not None:
        _pyplot().close(fig)
    return path


__all__ = ["figure", "render_arm_episode", "save_figure"]
