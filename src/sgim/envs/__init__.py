"""Environments, by name: ``make_env(name, **parameters)``."""

from __future__ import annotations

from .arm_pen_joysticks import ArmPenJoysticks
from .arm_sounds import ArmSounds
from .base import Environment, Observation
from .mobile_push import MobilePush

ENVIRONMENTS: dict[str, type[Environment]] = {
    ArmPenJoysticks.name: ArmPenJoysticks,
    ArmSounds.name: ArmSounds,
    MobilePush.name: MobilePush,
}


class UnknownNameError(ValueError):
    """An environment or algorithm name that does not exist (the message lists the valid ones)."""


def env_class(name: str) -> type[Environment]:
    try:
        return ENVIRONMENTS[name]
    except KeyError:
        raise UnknownNameError(f"unknown environment {name!r}; choose one of: {', '.join(ENVIRONMENTS)}") from None


def make_env(name: str, **parameters) -> Environment:
    """The environment ``name`` with its parameters overridden by ``parameters``."""
    return env_class(name)(**parameters)


__all__ = ["ENVIRONMENTS", "Environment", "Observation", "UnknownNameError", "env_class", "make_env"]
