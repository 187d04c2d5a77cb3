"""Strategies: the ways the learner collects data."""

from .action_exploration import ActionExploration, perturb
from .base import Attempt, Strategy
from .random_action import RandomAction, random_compound

__all__ = ["ActionExploration", "Attempt", "RandomAction", "Strategy", "perturb", "random_compound"]
