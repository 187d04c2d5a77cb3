"""The interest map R: one region tree per (task, strategy) (paper Alg. 1 lines 1 and 6).

Selection of strategy sigma, task T and goal w_g (Alg. 1 line 1) mixes three modes,
drawn each episode from the map's own generator:

* with probability ``p_interest``: a leaf region of any (task, strategy) tree
  in proportion to ``interest / cost(strategy)``, and a goal uniform in it;
* with probability ``p_random``: a (task, strategy) pair and a goal uniformly
  at random in the task's space;
* with probability ``p_poor``: a leaf chosen by interest as above, and a goal
  near its worst-reached recent goal (Gaussian noise ``poor_noise``).

When every interest is zero the first and third modes fall back to the second.
Goals are in the task's normalised unit box.  Tasks can be added at any
episode (CHIME's emerging tasks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .region import Region


@dataclass(frozen=True)
class Choice:
    """What the interest map chose: strategy, task, normalised goal, and the selection mode."""

    strategy: str
    task: str
    goal: np.ndarray
    mode: str


class InterestMap:
    """Region trees per (task, strategy) with progress-based selection (see the module docstring)."""

    MODES = ("interest", "random", "poor")

    def __init__(self, costs: dict[str, float], rng: np.random.Generator, *, split_threshold: int = 50,
                 window: int = 20, candidate_cuts: int = 9, p_interest: float = 0.7, p_random: float = 0.2,
                 p_poor: float = 0.1, poor_noise: float = 0.05) -> None:
        total = p_interest + p_random + p_poor
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"interest.p_interest + interest.p_random + interest.p_poor must be 1, got {total:g}")
        for name, cost in costs.items():
            if not cost > 0:
                raise ValueError(f"strategy {name!r}: cost must be > 0, got {cost}")
        self.costs = dict(costs)
        self.rng = rng
        self.split_threshold = int(split_threshold)
        self.window = int(window)
        self.candidate_cuts = int(candidate_cuts)
        self.p = np.array([p_interest, p_random, p_poor])
        self.poor_noise = float(poor_noise)
        self.dims: dict[str, int] = {}
        self.trees: dict[tuple[str, str], Region] = {}
        self.leaves: dict[tuple[str, str], list[Region]] = {}

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """Every (task, strategy) pair the map covers, in insertion order."""
        return list(self.trees)

    def add_task(self, task: str, dim: int, strategies: list[str]) -> None:
        """Cover ``task`` (a space of dimension ``dim``) with a tree per strategy that applies to it."""
        self.dims[task] = int(dim)
        for s in strategies:
            if s not in self.costs:
                raise ValueError(f"unknown strategy {s!r}")
            if (task, s) not in self.trees:
                root = Region(np.zeros(dim), np.ones(dim))
                self.trees[(task, s)] = root
                self.leaves[(task, s)] = [root]

    # ---------------------------------------------------------------- selection
    def select(self) -> Choice:
        mode = self.MODES[int(self.rng.choice(3, p=self.p))]
        if mode != "random":
            pick = self._leaf_by_interest()
            if pick is not None:
                (task, strategy), leaf = pick
                if mode == "interest" or not leaf.goals:
                    goal = leaf.lo + self.rng.random(leaf.lo.size) * (leaf.hi - leaf.lo)
                else:
                    recent = slice(-self.window, None)
                    worst = leaf.goals[recent][int(np.argmin(leaf.competences[recent]))]
                    goal = np.clip(worst + self.rng.normal(0.0, self.poor_noise, worst.size), leaf.lo, leaf.hi)
                return Choice(strategy, task, goal, mode)
            mode = "random"
        task, strategy = self.pairs[int(self.rng.integers(len(self.trees)))]
        return Choice(strategy, task, self.rng.random(self.dims[task]), mode)

    def _leaf_by_interest(self):
        keys, leaves, weights = [], [], []
        for key, ls in self.leaves.items():
            inv = 1.0 / self.costs[key[1]]
            for leaf in ls:
                if leaf.interest > 0:
                    keys.append(key)
                    leaves.append(leaf)
                    weights.append(leaf.interest * inv)
        if not weights:
            return None
        w = np.asarray(weights)
        i = int(np.searchsorted(np.cumsum(w), self.rng.random() * w.sum(), side="right"))
        i = min(i, len(w) - 1)
        return keys[i], leaves[i]

    # ------------------------------------------------------------------ update
    def update(self, strategy: str, task: str, goal: np.ndarray, competence: float) -> None:
        """Add the goal's competence to its leaf; split the leaf when it holds too many goals."""
        key = (task, strategy)
        leaf = self.trees[key].leaf_for(goal)
        leaf.add(goal, competence, self.window)
        if len(leaf.goals) > self.split_threshold:
            children = leaf.split(self.window, self.candidate_cuts)
            if children is not None:
                ls = self.leaves[key]
                ls.remove(leaf)
                ls.extend(children)

    # ----------------------------------------------------------------- reading
    def interests(self) -> dict[tuple[str, str], float]:
        """Total interest / cost per (task, strategy)."""
        return {k: sum(l.interest for l in ls) / self.costs[k[1]] for k, ls in self.leaves.items()}
