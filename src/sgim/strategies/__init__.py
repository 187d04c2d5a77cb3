"""Strategies: the ways the learner collects data."""

from .action_exploration import ActionExploration, perturb
from .base import Attempt, Strategy
from .imitation import EmulateProcedure, MimicAction
from .procedure_babbling import ProcedureBabbling
from .random_action import RandomAction, random_compound

__all__ = ["ActionExploration", "Attempt", "EmulateProcedure", "MimicAction", "ProcedureBabbling", "RandomAction", "Strategy", "perturb", "random_compound"]
