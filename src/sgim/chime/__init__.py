"""CHIME (Manoury et al. 2019; paper section 4.2): tasks that emerge from data, and planning through them.

    data.py        one row per executed primitive (transition)
    models.py      model triples (input, output, context) + form; local regression; competence
    discovery.py   the dynamic model set: discovery, refinement, controllability, dropping, events
    planning.py    closed-loop execution and planning through the models
    strategies.py  action-space and outcome-space exploration
    figures.py     the discovered hierarchy and the timeline of discoveries
"""

from .discovery import Model, ModelSet
from .models import ACTIONS, ModelSpec, model_competence
from .planning import Actuator, Planner
from .strategies import ActionSpaceExploration, OutcomeSpaceExploration

__all__ = ["ACTIONS", "ActionSpaceExploration", "Actuator", "Model", "ModelSet", "ModelSpec", "OutcomeSpaceExploration",
           "Planner", "model_competence"]
