"""The learned task hierarchy H.

H is a directed graph from each task to the outcome spaces its procedures
use (paper section 3.1).  Every task may use every pair of other spaces at
first (dense graph); exploration keeps the decompositions that work.  H is
read off what the learner does in the test phase ("the robot uses the
correct task decomposition"): for task T and its goals w_1..w_m,

    H[T][(spaceA, spaceB)] = share of the w_i whose best means comes from a
                             procedure (spaceA, spaceB)

(re-resolved, or the procedure whose execution recorded the chosen compound
action); the rest of T's goals are reached by plain actions.
"""

from __future__ import annotations

from collections import Counter

import numpy as np


def procedure_pairs(means: list) -> dict[str, float]:
    """{"spaceA,spaceB": share of the means that come from a procedure of those spaces}, largest first."""
    counts = Counter(m.procedure.label() for m in means if m is not None and m.procedure is not None)
    return {k: v / len(means) for k, v in counts.most_common()} if means else {}


def learned_hierarchy(learner, goals: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """H over the given goals per task (see the module docstring); tasks solved without procedures are omitted."""
    out = {task: procedure_pairs(learner.exploit_means(task, g)) for task, g in goals.items()}
    return {k: v for k, v in out.items() if v}
