"""Configuration: every parameter of a run, its default, its meaning and its valid range.

A configuration is a flat mapping of dotted keys (``"interest.split_threshold"``)
to values.  :data:`PARAMETERS` declares each learner key once; environment keys
are ``env.<name>`` for each argument the environment declares in
``parameters()``.  An algorithm is a preset of these keys plus its strategies
(see :mod:`sgim.algorithms`).  Overrides are validated here: an unknown key,
a wrong type or a value out of range raises :class:`ConfigError` naming the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from typing import Any, Callable


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type, or out of range (the message names the key)."""


@dataclass(frozen=True)
class Param:
    default: Any
    doc: str
    check: Callable[[Any], bool] | None = None
    rule: str = ""


def _at_least(x):
    return (lambda v: v >= x), f">= {x}"


def _between(lo, hi):
    return (lambda v: lo <= v <= hi), f"in [{lo}, {hi}]"


def _unit():
    return (lambda v: 0.0 <= v <= 1.0), "in [0, 1]"


def _positive():
    return (lambda v: v > 0), "> 0"


def _p(default, doc, rule=None):
    check, text = rule if rule else (None, "")
    return Param(default, doc, check, text)


PARAMETERS: dict[str, Param] = {
    "learner.batch": _p(1, "episodes planned together: B (strategy, task, goal) chosen from the interest map as it stands, their means from the memory as it stands, run, then learned from in order (1 = Alg. 1 exactly; > 1 is faster, and within a batch nothing learned from its own episodes is used)", _between(1, 4096)),
    "competence.scale": _p(0.25, "kappa in competence(d) = exp(-d / kappa), d the normalised goal-outcome distance", _positive()),
    "competence.gamma": _p(1.2, "length penalty gamma: a means of n primitives costs d * gamma^n", _at_least(1.0)),
    "explore.noise": _p(0.05, "sigma of the Gaussian noise on action parameters, as a fraction of each parameter's range", _at_least(0.0)),
    "explore.neighbours": _p(8, "k: nearest reached outcomes compared with the length penalty when choosing a means", _at_least(1)),
    "explore.random_rate": _p(0.1, "probability that action exploration tries a random compound action instead of the perturbed best one", _unit()),
    "explore.max_primitives": _p(1, "longest compound action (number of primitives) the learner builds", _at_least(1)),
    "procedure.length": _p(2, "number of subgoals of a procedure (IM-PB, SGIM-PB)", _at_least(2)),
    "procedure.noise": _p(0.05, "sigma of the Gaussian noise on a known procedure's subgoals (normalised units)", _at_least(0.0)),
    "interest.split_threshold": _p(50, "a region holding more goals than this splits in two", _at_least(2)),
    "interest.window": _p(20, "progress of a region is measured on its last `window` competences", _at_least(2)),
    "interest.candidate_cuts": _p(9, "cuts tried per dimension when a region splits (at evenly spaced quantiles)", _at_least(1)),
    "interest.p_interest": _p(0.7, "probability of choosing (strategy, task, region) in proportion to interest / cost", _unit()),
    "interest.p_random": _p(0.2, "probability of choosing strategy, task and goal uniformly at random", _unit()),
    "interest.p_poor": _p(0.1, "probability of choosing a goal near the worst-reached goal of a region chosen by interest", _unit()),
    "interest.poor_noise": _p(0.05, "sigma of the noise around the worst-reached goal (normalised units)", _at_least(0.0)),
    # CHIME (sgim.chime): model discovery, refinement, controllability, planning
    "chime.analyse_every": _p(25, "CHIME analyses its models (discover, refine, drop) every N episodes", _at_least(1)),
    "chime.analyse_from": _p(10, "episode of CHIME's first analysis", _at_least(1)),
    "chime.keep_competence": _p(0.3, "a candidate model is kept at competence >= this", _unit()),
    "chime.controllable_competence": _p(0.5, "a space becomes controllable when a model of it holds competence >= this", _unit()),
    "chime.controllable_hold": _p(120, "... for this many episodes", _at_least(0)),
    "chime.disable_competence": _p(0.3, "a model below this competence ...", _unit()),
    "chime.disable_progress": _p(0.2, "... that has not gained this much competence ...", _unit()),
    "chime.disable_hold": _p(120, "... over this many episodes is dropped", _at_least(1)),
    "chime.context_gain": _p(0.1, "a context space is added when it raises competence by this; a model's score is its competence minus this per context space", _unit()),
    "chime.novelty": _p(0.25, "a new model must explain this share of its data that no model of its output explains; a model that does not is dropped when another scores better", _unit()),
    "chime.coverage": _p(0.5, "a candidate model scores 0 unless it applies (all its features observed) at this share of its output's changes", _unit()),
    "chime.commandable": _p(0.5, "a candidate's input must have its change predicted by its own models within half its size at this share of the candidate's data points where the output changed", _unit()),
    "chime.mirror": _p(0.3, "an input is a view of the output (not a cause) when the output's change predicts its change within half its size at this share of the input's changes", _unit()),
    "chime.observables": _p([], "observable spaces CHIME may model (as outputs, inputs and start contexts); [] = all of the env's"),
    "chime.max_context": _p(2, "most context spaces of one model", _at_least(0)),
    "chime.max_plan_length": _p(10, "most primitives of one CHIME plan (an episode)", _at_least(1)),
    "chime.subgoal_steps": _p(6, "most planning steps spent on one subgoal (a context to reach before a step)", _at_least(1)),
    "chime.random_length": _p(2, "action-space exploration runs n ~ U{1..this} random primitives", _at_least(1)),
    "chime.neighbours": _p(16, "k nearest data points of the local linear forward model", _at_least(2)),
    "chime.ridge": _p(0.001, "ridge penalty on the slopes of the local linear fits", _at_least(0.0)),
    "chime.slope": _p(5.0, "model competence = max(0, min(1, (1 - e^2) / exp(slope * e))) of the forward error e", _positive()),
    "chime.window": _p(200, "a model's competence is measured on its last N data points (leave-one-out)", _at_least(2)),
    "chime.min_explained": _p(0.1, "a candidate must explain this share of the error of the best trivial prediction (no change, the mean change or value)", _unit()),
    "chime.min_data": _p(50, "data points a candidate model needs to be scored", _at_least(3)),
    "chime.min_rare": _p(10, "... or, for an output that changed fewer than min_data times, max(this, coverage x its changes)", _at_least(3)),
    "chime.max_data": _p(3000, "a model learns from its newest N transitions, and older ones where its output changed up to N such", _at_least(10)),
    "chime.candidates": _p(60, "candidate scorings per analysis at most", _at_least(1)),
    "chime.retry_growth": _p(1.5, "a tried (input, output) pair is tried again once its data have grown by this factor", _at_least(1.0)),
    "chime.change_tolerance": _p(0.001, "a space changed during a primitive when a coordinate moved by more than this (normalised)", _at_least(0.0)),
    "chime.context_tolerance": _p(0.01, "a model applies directly where its data's context is this close (normalised distance)", _positive()),
    "chime.disturbance": _p(0.5, "a context space is reached first only if the output changed in less than this share of the transitions that changed it", _unit()),
    "chime.trust": _p(2.0, "a model's prediction is trusted where its data are at most this many times farther than typical", _positive()),
    "chime.protect_weight": _p(1.0, "while reaching a context, a step's cost adds this times the predicted change of the output it must not disturb", _at_least(0.0)),
    "chime.reach_tolerance": _p(0.005, "planning stops within this normalised distance of the goal", _at_least(0.0)),
}


def parse_value(text: str) -> Any:
    """Read a ``--set`` value: a TOML literal (``3``, ``0.5``, ``true``, ``[1, 2]``, ``"x"``) or a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def coerce(key: str, value: Any, default: Any) -> Any:
    """Convert ``value`` to the type of ``default`` or raise ConfigError naming ``key``."""
    kind = type(default)
    if isinstance(value, str) and kind is not str:
        value = parse_value(value)
    if kind is bool:
        if isinstance(value, bool):
            return value
    elif kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
    elif kind is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            return float(value)
    elif kind in (list, tuple):
        if all(isinstance(d, str) for d in default):
            if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
                return list(value)
            raise ConfigError(f"{key}: expected a list of names, got {value!r}")
        if isinstance(value, (list, tuple)) and len(value) == len(default):
            return [coerce(f"{key}[{i}]", v, d) for i, (v, d) in enumerate(zip(value, default))]
        raise ConfigError(f"{key}: expected a list of {len(default)} values like {list(default)}, got {value!r}")
    elif kind is str:
        if isinstance(value, str):
            return value
    name = kind.__name__
    raise ConfigError(f"{key}: expected {'an' if name[0] in 'aeiou' else 'a'} {name}, got {value!r}")


def resolve(defaults: dict[str, Any], overrides: dict[str, Any], checks: dict[str, Param] | None = None) -> dict[str, Any]:
    """Apply ``overrides`` to ``defaults``: unknown keys, wrong types and out-of-range values raise ConfigError."""
    checks = PARAMETERS if checks is None else checks
    config = dict(defaults)
    for key, value in overrides.items():
        if key not in config:
            close = sorted(k for k in config if k.split(".")[-1] == key.split(".")[-1])
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ConfigError(f"unknown parameter '{key}'{hint}; `sgim params` lists them")
        config[key] = coerce(key, value, defaults[key])
    for key, value in config.items():
        param = checks.get(key)
        if param and param.check and not param.check(value):
            raise ConfigError(f"{key} must be {param.rule}, got {value!r}")
    return config


def parse_overrides(items: list[str]) -> dict[str, str]:
    """Split ``key=value`` strings; a malformed item raises ConfigError."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def to_toml(sections: dict[str, dict[str, Any]]) -> str:
    """Write a two-level mapping of scalars and lists as TOML (read back by ``tomllib``)."""

    def literal(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(literal(x) for x in v) + "]"
        if v is None:
            raise ValueError("TOML has no null")
        raise TypeError(f"cannot write {v!r} to TOML")

    lines: list[str] = []
    for name, table in sections.items():
        lines.append(f"[{name}]")
        for k, v in table.items():
            if v is not None:
                key = k if k.replace("_", "").replace("-", "").isalnum() else literal(k)
                lines.append(f"{key} = {literal(v)}")
        lines.append("")
    return "\n".join(lines)
