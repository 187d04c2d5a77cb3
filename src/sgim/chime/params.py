"""CHIME's parameters: the ``chime.*`` keys of :data:`sgim.config.PARAMETERS` as one frozen dataclass.

Defaults, meanings and ranges live in the config table (``sgim params --algo
chime``); :meth:`Params.from_config` reads them from a checked configuration,
with ``gamma`` from ``competence.gamma`` (the paper's gamma^n discount of a
plan of n steps).  Constants of the mechanism that are not parameters are
named here too.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

COMMAND_TOLERANCE = 0.5   # an input is commanded at a data point when its models predict its change within this share of it
MIRROR_TOLERANCE = 0.5    # a mirror's change is predicted from the output's within this share of it


@dataclass(frozen=True)
class Params:
    """The ``chime.*`` keys without their prefix (see ``sgim params --algo chime``), and ``gamma``."""

    analyse_every: int
    analyse_from: int
    keep_competence: float
    controllable_competence: float
    controllable_hold: int
    disable_competence: float
    disable_progress: float
    disable_hold: int
    context_gain: float
    novelty: float
    coverage: float
    commandable: float
    mirror: float
    observables: tuple[str, ...]
    max_context: int
    max_plan_length: int
    subgoal_steps: int
    random_length: int
    neighbours: int
    ridge: float
    slope: float
    window: int
    min_explained: float
    min_data: int
    min_rare: int
    max_data: int
    candidates: int
    retry_growth: float
    change_tolerance: float
    context_tolerance: float
    disturbance: float
    trust: float
    protect_weight: float
    reach_tolerance: float
    plan_record: int
    gamma: float

    @classmethod
    def from_config(cls, config: dict) -> "Params":
        """The parameters of a checked configuration (``chime.<name>`` for each field, ``competence.gamma``)."""
        values = {f.name: config[f"chime.{f.name}"] for f in fields(cls) if f.name != "gamma"}
        values["observables"] = tuple(values["observables"])
        return cls(**values, gamma=float(config["competence.gamma"]))
