"""Evaluation on fixed test goals."""

from .evaluate import SpaceScore, evaluate
from .test_goals import generate, load

__all__ = ["SpaceScore", "evaluate", "generate", "load"]
