"""CHIME (Manoury et al. 2019; paper section 4.2): tasks that emerge from data, and planning through them.

    params.py      the chime.* parameters as one frozen dataclass
    models.py      model triples (input, output, context) + form; local regression; competence
    data.py        one row per executed primitive (transition); each model's data and neighbour index
    modelset.py    the dynamic model set: the learner's hooks, recording, exploitation, events
    discovery.py   its analysis: controllability, dropping, refinement, discovery
    scoring.py     the measures of the analysis: competence, explained share, mirrors, novelty, context screen
    hierarchy.py   the hierarchy H of the models: edges, cycles, levels
    inverse.py     the inverse of a model: one step towards a goal, direct or through a context
    planning.py    closed-loop execution and planning through the models
    strategies.py  action-space and outcome-space exploration; procedure babbling over discovered tasks
    unified.py     SGIM-SAHT's task set: the model set with closed-loop procedures, kept plans, one chooser

The figures of a run are in :mod:`sgim.report.chime`.
"""

from .models import ACTIONS, ModelSpec, model_competence
from .modelset import Model, ModelSet
from .params import Params
from .planning import Actuator, Planner
from .strategies import ActionSpaceExploration, DiscoveredProcedureBabbling, OutcomeSpaceExploration
from .unified import UnifiedTasks

__all__ = ["ACTIONS", "ActionSpaceExploration", "Actuator", "DiscoveredProcedureBabbling", "Model", "ModelSet",
           "ModelSpec", "OutcomeSpaceExploration", "Params", "Planner", "UnifiedTasks", "model_competence"]
