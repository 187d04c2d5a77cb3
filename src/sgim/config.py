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

import numpy as np


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type, or out of range (the message names the key)."""


@dataclass(frozen=True)
class Param:
    """A configuration key: its default, its meaning, a check of its value and the rule the check states;
    ``hint`` (a type such as ``float`` or ``tuple[float, float]``), when given, is the type values are
    converted to (:func:`convert`), else the default's type is (:func:`coerce`)."""

    default: Any
    doc: str
    check: Callable[[Any], bool] | None = None
    rule: str = ""
    hint: Any = None


def at_least(x):
    """Rule: v >= x."""
    return (lambda v: v >= x), f">= {x}"


def between(lo, hi):
    """Rule: lo <= v <= hi."""
    return (lambda v: lo <= v <= hi), f"in [{lo}, {hi}]"


def unit():
    """Rule: 0 <= v <= 1."""
    return (lambda v: 0.0 <= v <= 1.0), "in [0, 1]"


def positive():
    """Rule: v > 0."""
    return (lambda v: v > 0), "> 0"


def each(rule):
    """Rule: every element of a list satisfies ``rule``."""
    check, text = rule
    return (lambda v: all(check(x) for x in v)), f"each {text}"


def increasing():
    """Rule: a list of numbers in strictly increasing order."""
    return (lambda v: all(a < b for a, b in zip(v, v[1:]))), "increasing"


def box():
    """Rule: (x0, y0, x1, y1) with x1 > x0 and y1 > y0."""
    return (lambda v: v[2] > v[0] and v[3] > v[1]), "(x0, y0, x1, y1) with x1 > x0 and y1 > y0"


def both(*rules):
    """Rule: every one of ``rules``."""
    return (lambda v: all(check(v) for check, _ in rules)), " and ".join(text for _, text in rules)


_at_least, _between, _unit, _positive = at_least, between, unit, positive


def _p(default, doc, rule=None):
    check, text = rule if rule else (None, "")
    return Param(default, doc, check, text)


def describe(param: Param) -> str:
    """The meaning of a key and, when it has one, its rule: what ``sgim params`` prints."""
    return f"{param.doc} ({param.rule})" if param.rule else param.doc


PARAMETERS: dict[str, Param] = {
    "learner.batch": _p(1, "episodes planned together: B (strategy, task, goal) chosen from the interest map as it stands, their means from the memory as it stands, run, then learned from in order (1 = Alg. 1 exactly; > 1 is faster, and within a batch nothing learned from its own episodes is used)", _between(1, 4096)),
    "competence.scale": _p(0.25, "kappa in competence(d) = exp(-d / kappa), d the normalised goal-outcome distance", _positive()),
    "competence.gamma": _p(1.2, "length penalty gamma: a means of n primitives costs d * gamma^n", _at_least(1.0)),
    "explore.noise": _p(0.05, "sigma of the Gaussian noise on action parameters, as a fraction of each parameter's range", _at_least(0.0)),
    "explore.neighbours": _p(8, "k: nearest reached outcomes compared with the length penalty when choosing a means", _between(1, 1000)),
    "explore.random_rate": _p(0.1, "probability that action exploration tries a random compound action instead of the perturbed best one", _unit()),
    "explore.max_primitives": _p(1, "longest compound action (number of primitives) the learner builds (the memory holds this many per episode)", _between(1, 100)),
    "context.weight": _p(1.0, "w in the contextual inverse model's joint distance sqrt(d_outcome^2 + (w d_context)^2), d_context the RMS per coordinate of the normalised difference of the task's context S_T (env.model_context) (0: the context is ignored, only outcomes in the environment's relative frames count)", _between(0.0, 100.0)),
    "context.forward_points": _p(2, "r: the contextual inverse model checks each of its k candidates with a local linear forward model of the task's displacement over (S_T, action), fitted on the r (d + 1) episodes of as many primitives nearest the candidate's action in the current context (d their dimension; twice the fit's coefficients by default), which predicts the candidate's outcome from here where it is more precise than the record; the candidate of least predicted cost wins (0: no check, the recorded outcomes decide; 1 leaves the fit no noise estimate, so the records stand)", _between(0, 100)),
    "context.forward_step": _p(True, "where the forward model decides, the candidate's action takes one damped least-squares step toward the goal under it (at most as long as the fit's neighbourhood, clipped to the action bounds)"),
    "context.ridge": _p(1e-6, "ridge penalty on the slopes of the contextual forward model's local linear fits (normalised units; it holds the slopes of collinear or padded inputs, not a prior: a neighbourhood 0.05 wide has slope terms of K 0.05^2), and the damping of its step", _at_least(0.0)),
    "procedure.length": _p(2, "number of subgoals of a procedure (IM-PB, SGIM-PB)", _between(2, 100)),
    "procedure.noise": _p(0.05, "sigma of the Gaussian noise on a known procedure's subgoals (normalised units)", _at_least(0.0)),
    "interest.split_threshold": _p(50, "a region holding more points (goals and reached outcomes) than this splits in two", _at_least(2)),
    "interest.window": _p(20, "a strategy's interest in a region is the mean rise of competence over its last `window` points there", _at_least(2)),
    "interest.candidate_cuts": _p(9, "cuts tried per dimension when a region splits (at evenly spaced quantiles)", _between(1, 1000)),
    "interest.p_interest": _p(0.7, "probability of choosing (strategy, task, region) in proportion to interest x volume / cost", _unit()),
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
    "chime.context_gain": _p(0.1, "a context space or the other form replaces a model when it raises its (form) score by this; a model's score is its competence minus this per context space", _unit()),
    "chime.novelty": _p(0.25, "a new model must explain this share of its data that no model of its output explains; a model that does not is dropped when another scores better", _unit()),
    "chime.coverage": _p(0.5, "a candidate model scores 0 unless it applies (all its features observed) at this share of its output's changes", _unit()),
    "chime.commandable": _p(0.5, "a candidate's input must have its change predicted by its own models within half its size, at the candidate's data points where the output changed, at this share of how often they predict it on their own data", _unit()),
    "chime.mirror": _p(0.3, "an input is a view of the output (not a cause) when the output's change predicts its change within half its size at this share of the input's changes", _unit()),
    "chime.observables": _p([], "observable spaces CHIME may model (as outputs, inputs and start contexts); [] = all of the env's"),
    "chime.max_context": _p(2, "most context spaces of one model", _at_least(0)),
    "chime.max_plan_length": _p(10, "most primitives of one CHIME plan (an episode)", _between(1, 100)),
    "chime.subgoal_steps": _p(6, "most planning steps spent on one subgoal (a context to reach before a step)", _at_least(1)),
    "chime.random_length": _p(2, "action-space exploration runs n ~ U{1..this} random primitives", _between(1, 100)),
    "chime.neighbours": _p(16, "k nearest data points of the local linear forward model", _between(2, 1000)),
    "chime.ridge": _p(0.001, "ridge penalty on the slopes of the local linear fits", _at_least(0.0)),
    "chime.slope": _p(5.0, "model competence = max(0, min(1, (1 - e^2) / exp(slope * e))) of the forward error e", _positive()),
    "chime.window": _p(200, "a model's competence is measured on its last N data points (leave-one-out)", _at_least(2)),
    "chime.min_explained": _p(0.1, "a candidate must explain this share of the error of the best trivial prediction (no change, the mean change or value)", _unit()),
    "chime.min_data": _p(50, "data points a candidate model needs to be scored", _at_least(3)),
    "chime.min_rare": _p(10, "... or, once the store holds more than max_data transitions, min(min_data, max(this, coverage x the output's changes))", _at_least(3)),
    "chime.max_data": _p(3000, "a model learns from its newest N transitions, and older ones where its output changed up to N such", _at_least(10)),
    "chime.candidates": _p(60, "candidate scorings per analysis at most", _at_least(1)),
    "chime.retry_growth": _p(1.5, "a tried (input, output) pair is tried again once its data have grown by this factor", _at_least(1.0)),
    "chime.change_tolerance": _p(0.001, "a space changed during a primitive when a coordinate moved by more than this (normalised)", _at_least(0.0)),
    "chime.context_tolerance": _p(0.01, "a model applies directly where its data's context is this close (normalised distance)", _positive()),
    "chime.disturbance": _p(0.5, "a context space is reached first only if the output changed in less than this share of the transitions that changed it", _unit()),
    "chime.trust": _p(2.0, "a model's prediction is trusted where its data are at most this many times farther than typical", _positive()),
    "chime.protect_weight": _p(1.0, "while reaching a context, a step's cost adds this times the predicted change of the output it must not disturb", _at_least(0.0)),
    "chime.plan_record": _p(20, "sgim-saht's exploitation judges a plan by the larger of its predicted distance and the median distance the last N plans of its task reached, times gamma^(their median length)", _at_least(1)),
    "chime.reach_tolerance": _p(0.005, "planning stops within this normalised distance of the goal", _at_least(0.0)),
}


def parse_value(text: str) -> Any:
    """Read a ``--set`` value: one TOML literal (``3``, ``0.5``, ``true``, ``[1, 2]``, ``"x"``) or a bare string.

    Text that TOML reads as more than one value (a second line holding ``key = ...``) raises ValueError."""
    try:
        doc = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        if "\n" in text or "\r" in text:
            raise ValueError(f"a value is one line, got {text!r}") from None
        return text
    if list(doc) != ["v"]:
        raise ValueError(f"a value is one TOML literal, got {text!r}")
    return doc["v"]


INT64 = (-(2 ** 63), 2 ** 63 - 1)


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def integer(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int (a Python or numpy integer, nothing else: TypeError naming ``name``), checked to lie
    in [low, high] (ConfigError naming ``name``)."""
    if not _is_int(value):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if (low is not None and value < low) or (high is not None and value > high):
        bound = (f"in [{low}, {high}]" if low is not None and high is not None
                 else f">= {low}" if low is not None else f"<= {high}")
        raise ConfigError(f"{name} must be {bound}, got {value}")
    return value


def coerce(key: str, value: Any, default: Any) -> Any:
    """Convert ``value`` to the type of ``default`` or raise ConfigError naming ``key``.

    Numbers are finite, integers fit in 64 bits (numpy numbers count as numbers); a list of names holds
    each name once; a string is read as a TOML literal first (a ``--set`` value) unless a string is expected."""
    kind = type(default)
    if isinstance(value, str) and kind is not str:
        try:
            value = parse_value(value)
        except ValueError as e:
            raise ConfigError(f"{key}: {e}") from None
    if kind is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
    elif kind is int:
        if isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
            value = int(value)
        if _is_int(value):
            if not INT64[0] <= value <= INT64[1]:
                raise ConfigError(f"{key}: expected an integer of at most 64 bits, got {value!r}")
            return int(value)
    elif kind is float:
        if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
            if math.isfinite(value):
                return float(value)
            raise ConfigError(f"{key}: expected a finite number, got {value!r}")
    elif kind in (list, tuple):
        if all(isinstance(d, str) for d in default):
            if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
                twice = sorted({v for v in value if list(value).count(v) > 1})
                if twice:
                    raise ConfigError(f"{key}: {', '.join(map(repr, twice))} given more than once")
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


def convert(key: str, value: Any, hint: Any) -> Any:
    """Convert ``value`` to the type ``hint`` or raise ConfigError naming ``key``.

    ``float``, ``int``, ``bool``, ``str``; ``tuple[X, Y, ...]`` (that many values), ``tuple[X, ...]`` and
    ``list[X]`` (any number, at least one), each converted to a list; ``dict`` (a TOML table with names
    as keys); ``X | None``.  A string is read as a TOML literal first (a ``--set`` value) unless ``hint``
    is ``str``.  Numbers must be finite; numpy numbers count as numbers."""
    import types
    import typing

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return _convert_union(key, value, args)
    if isinstance(value, str) and (hint is not str or value.strip()[:1] in ("'", '"')):
        try:
            value = parse_value(value)     # a --set value; a string may be bare or a quoted TOML string
        except ValueError as e:
            raise ConfigError(f"{key}: {e}") from None
    if hint is float:
        if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
            if math.isfinite(value):
                return float(value)
            raise ConfigError(f"{key}: expected a finite number, got {value!r}")
    elif hint is int:
        if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
            return int(value)
        if isinstance(value, float) and value.is_integer():
            return int(value)
    elif hint is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    elif origin in (tuple, list):
        if isinstance(value, (list, tuple, np.ndarray)):
            return _convert_sequence(key, list(value.tolist() if isinstance(value, np.ndarray) else value), origin, args)
    elif hint is dict or origin is dict:
        if isinstance(value, dict) and all(isinstance(k, str) for k in value):
            return dict(value)
    elif hint is Any or hint is None:
        return value
    raise ConfigError(f"{key}: expected {_type_name(hint, article=True)}, got {value!r}")


def _convert_union(key: str, value: Any, args: tuple) -> Any:
    """``value`` as the first of the types ``args`` that takes it (None for "none" when None is one)."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "null")):
        if type(None) in args:
            return None
    if isinstance(value, str):
        value = parse_value(value)      # a --set value: a table, a list, a number, or a (bare) string
    others = [a for a in args if a is not type(None)]
    if len(others) == 1:
        return convert(key, value, others[0])
    for a in others:
        try:
            return convert(key, value, a)
        except ConfigError:
            continue
    raise ConfigError(f"{key}: expected one of {', '.join(_type_name(a) for a in others)}, got {value!r}")


def _convert_sequence(key: str, value: list, origin: type, args: tuple) -> list:
    """A list of ``tuple[X, Y]`` (that many values) or ``tuple[X, ...]`` / ``list[X]`` (at least one), each converted."""
    if origin is tuple and args and args[-1] is not Ellipsis:
        if len(value) != len(args):
            raise ConfigError(f"{key}: expected a list of {len(args)} values, got {value!r}")
        return [convert(f"{key}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args))]
    if not value:
        raise ConfigError(f"{key}: expected a non-empty list, got {value!r}")
    item = args[0] if args else Any
    return [convert(f"{key}[{i}]", v, item) for i, v in enumerate(value)]


def _type_name(hint: Any, article: bool = False) -> str:
    import typing

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple and args and args[-1] is not Ellipsis:
        name = f"list of {len(args)} {_type_name(args[0])}s" if len(set(args)) == 1 else "list of " + ", ".join(map(_type_name, args))
    elif origin in (tuple, list):
        name = f"list of {_type_name(args[0]) if args else 'value'}s"
    elif hint is dict or origin is dict:
        name = "table"
    else:
        name = {float: "number", int: "int", bool: "bool", str: "string"}.get(hint, getattr(hint, "__name__", str(hint)))
    if not article:
        return name
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name}"


def resolve(defaults: dict[str, Any], overrides: dict[str, Any], checks: dict[str, Param] | None = None) -> dict[str, Any]:
    """Apply ``overrides`` to ``defaults``: unknown keys, wrong types and out-of-range values raise ConfigError."""
    checks = PARAMETERS if checks is None else checks
    config = dict(defaults)
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise TypeError(f"parameter names are dotted strings like 'interest.window', got {key!r}")
        if key not in config:
            close = sorted(k for k in config if k.split(".")[-1] == key.split(".")[-1])
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ConfigError(f"unknown parameter '{key}'{hint}; `sgim params` lists them")
        param = checks.get(key)
        config[key] = (convert(key, value, param.hint) if param is not None and param.hint is not None
                       else coerce(key, value, defaults[key]))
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
        if "\n" in item or "\r" in item:
            raise ConfigError(f"--set takes one key=value on one line, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def toml_literal(value: Any) -> str:
    """``value`` as a TOML literal (what ``--set key=...`` reads back to the same value)."""
    return to_toml({"v": {"v": value}}).splitlines()[1][len("v = "):]


def to_toml(sections: dict[str, dict[str, Any]]) -> str:
    """Write a two-level mapping of scalars, lists and tables (inline) as TOML (read back by ``tomllib``); None values are left out."""

    def literal(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(literal(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{key_of(k)} = {literal(x)}" for k, x in v.items() if x is not None) + "}"
        if v is None:
            raise ValueError("TOML has no null")
        raise TypeError(f"cannot write {v!r} to TOML")

    def key_of(k: str) -> str:
        return k if k and k.replace("_", "").replace("-", "").isalnum() and k.isascii() else literal(k)

    lines: list[str] = []
    for name, table in sections.items():
        lines.append(f"[{name}]")
        for k, v in table.items():
            if v is not None:
                lines.append(f"{key_of(k)} = {literal(v)}")
        lines.append("")
    return "\n".join(lines)
