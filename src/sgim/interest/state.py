"""A task's partition as a few flat arrays, and back (the checkpoint's hook for the interest map).

A partition of 10^3 regions is 10^4 small objects (boxes, rows, windows, interests) when walked one by
one; here it is its regions in depth-first pre-order (left child first): per region its box ``lo``,
``hi``, its cut (``split`` = -1 for a leaf, ``value``) and its first selection weight ``slot``; per leaf
(in the same order) its ``n`` points (``rows``, concatenated), its strategies' recent samples (``recent``,
``width`` columns each), ``counts`` and ``interest``; and the partition's list of leaves as pre-order
positions (``leaves``).  Restoring gives regions equal to the saved ones field by field.
"""

from __future__ import annotations

import numpy as np

from .interest_map import TaskPartition
from .region import Region


def _preorder(root: Region) -> list[Region]:
    out, stack = [], [root]
    while stack:
        region = stack.pop()
        out.append(region)
        if region.children is not None:
            stack.extend(reversed(region.children))
    return out


def partition_state(part: TaskPartition) -> dict:
    """``part`` as flat arrays (see the module docstring)."""
    nodes = _preorder(part.root)
    position = {id(r): i for i, r in enumerate(nodes)}
    leaves = [r for r in nodes if r.children is None]
    k, width = part.root.n_strategies, max((r.recent.shape[1] for r in leaves), default=0)
    recent = np.zeros((len(leaves), k, width))
    for i, r in enumerate(leaves):
        recent[i, :, : r.recent.shape[1]] = r.recent
    return {"dim": part.dim, "strategies": list(part.strategies), "active": part.active,
            "lo": np.array([r.lo for r in nodes]), "hi": np.array([r.hi for r in nodes]),
            "split": np.array([r.split_dim for r in nodes], dtype=np.int64),
            "value": np.array([r.split_value for r in nodes]),
            "slot": np.array([r.slot for r in nodes], dtype=np.int64),
            "n": np.array([r.n for r in leaves], dtype=np.int64),
            "rows": np.concatenate([r.rows[: r.n] for r in leaves]) if leaves else np.zeros((0, part.dim + 3)),
            "recent": recent, "width": np.array([r.recent.shape[1] for r in leaves], dtype=np.int64),
            "counts": np.array([r.counts for r in leaves], dtype=np.int64).reshape(len(leaves), k),
            "interest": np.array([r.interest for r in leaves]).reshape(len(leaves), k),
            "leaves": [position[id(r)] for r in part.leaves]}


def partition_from_state(state: dict) -> TaskPartition:
    """The partition :func:`partition_state` saved; ValueError when its arrays do not fit together."""
    dim, strategies = int(state["dim"]), list(state["strategies"])
    lo, hi, split, value, slot = (np.asarray(state[key]) for key in ("lo", "hi", "split", "value", "slot"))
    n, rows, recent, width = (np.asarray(state[key]) for key in ("n", "rows", "recent", "width"))
    counts, interest = np.asarray(state["counts"]), np.asarray(state["interest"])
    k, m, leaves = len(strategies), len(split), int((split < 0).sum())
    if not (lo.shape == hi.shape == (m, dim) and value.shape == slot.shape == (m,) and n.shape == width.shape
            == (leaves,) and counts.shape == interest.shape == (leaves, k) and recent.shape[:2] == (leaves, k)
            and rows.shape == (int(n.sum()), dim + 3) and (n >= 0).all() and (width <= recent.shape[2]).all()):
        raise ValueError("its arrays do not fit together")
    nodes: list[Region] = []                      # in pre-order: region i is nodes[i]
    cursor = {"leaf": 0, "row": 0}

    def build(i: int) -> int:
        """Region ``i`` of the pre-order and its subtree; the position after them."""
        if i >= m:
            raise ValueError("its tree is cut short")
        region = Region(lo[i], hi[i], k)
        region.slot = int(slot[i])
        nodes.append(region)
        if split[i] >= 0:
            right = build(i + 1)
            after = build(right)
            region.split_dim, region.split_value = int(split[i]), float(value[i])
            region.children = (nodes[i + 1], nodes[right])
            region.n = 0
            region.rows = region.recent = region.counts = region.interest = None
            return after
        j, start = cursor["leaf"], cursor["row"]
        count = int(n[j])
        region.rows = np.zeros((max(count, 8), dim + 3))
        region.rows[:count] = rows[start: start + count]
        region.n = count
        region.recent = recent[j, :, : int(width[j])].copy()
        region.counts = counts[j].tolist()
        region.interest = interest[j].tolist()
        cursor["leaf"], cursor["row"] = j + 1, start + count
        return i + 1

    if m == 0 or build(0) != m:
        raise ValueError("its tree does not use every region")
    chosen = [nodes[int(p)] for p in state["leaves"]]
    if any(r.children is not None for r in chosen) or len({id(r) for r in chosen}) != leaves:
        raise ValueError("its list of leaves is not the tree's")
    return TaskPartition(dim, strategies, nodes[0], chosen, bool(state.get("active", True)))
