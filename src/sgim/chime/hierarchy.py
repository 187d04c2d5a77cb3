"""The task hierarchy H of CHIME's models (paper section 4.2): which space each modelled space uses.

H has an edge ``Omega_j -> C_i`` for each active model ``Omega_j <- C_i``
whose input is an observable space (primitives omitted), and ``Omega_j ->
Omega_k`` for each ``<k>@start`` context of such a model (the model needs
Omega_k at a place first).  Discovery keeps H free of cycles; the level of a
space is one above the highest space it uses (primitives: level 0).
"""

from __future__ import annotations

from .models import ACTIONS, ModelSpec, started


def uses(spec: ModelSpec, spaces) -> set[tuple[str, str]]:
    """The edges of H that the model ``spec`` makes: (output, used observable)."""
    used = {spec.input} if spec.input != ACTIONS else set()
    used |= {k for k in map(started, spec.context) if k is not None and k in spaces}
    return {(spec.output, u) for u in used if u != spec.output}


def edges(specs, spaces) -> set[tuple[str, str]]:
    """H of the models ``specs``."""
    out: set[tuple[str, str]] = set()
    for spec in specs:
        out |= uses(spec, spaces)
    return out


def acyclic(graph_edges) -> bool:
    """Whether the directed graph of ``graph_edges`` has no cycle."""
    graph: dict[str, set[str]] = {}
    for a, b in graph_edges:
        graph.setdefault(a, set()).add(b)
    state: dict[str, int] = {}

    def cyclic(node: str) -> bool:
        state[node] = 1
        for nxt in graph.get(node, ()):
            if state.get(nxt) == 1 or (state.get(nxt) is None and cyclic(nxt)):
                return True
        state[node] = 2
        return False

    return not any(state.get(n) is None and cyclic(n) for n in list(graph))


def levels(graph_edges, nodes) -> dict[str, int]:
    """Level of each node: 0 for a node that uses nothing (the primitives), else one above the highest node
    it uses."""
    level = {n: 0 for n in nodes}
    for _ in range(len(level) + 1):
        for a, b in graph_edges:
            level[a] = max(level.get(a, 0), level.get(b, 0) + 1)
    return level
