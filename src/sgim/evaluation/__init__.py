"""Evaluation on fixed test goals."""

from .evaluate import SpaceScore, evaluate
from .test_goals import explore, generate, goals_for, load, read, save

__all__ = ["SpaceScore", "evaluate", "explore", "generate", "goals_for", "load", "read", "save"]
