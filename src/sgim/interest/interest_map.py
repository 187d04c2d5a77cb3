"""The interest map R (paper Alg. 1 lines 1 and 6): per task one partition of its outcome space into regions,
in each region an interest per strategy (SGIM-ACTS).

Update (line 6).  After each episode every region that observed something gets a point: the region of the
goal w_g in the goal's task, and the region of the reached outcome w_r in every other task whose outcome
changed (comp(w_r), line 4).  A point carries the episode's strategy and its progress sample

    p(x) = C_after(x) - C_before(x) >= 0,    C(x) = exp(-d_nn(x) / kappa)

the rise of the learner's competence at x: d_nn(x) is the distance from x to the nearest outcome reached in
that space, before and after the episode (so p(w_g) = max(0, exp(-d(w_g, w_r) / kappa) - C_before(w_g)) and
p(w_r) = 1 - C_before(w_r)).  The interest of a strategy in a region is its mean p over its last ``window``
points there (:mod:`sgim.interest.region`): the paper's "derivative of the competence of the enclosed
outcomes", measured on the same points before and after, so the differences between goals cancel.
(Measured: windows of raw goal competences are at their noise level, see ``benchmarks/results/curriculum.md``.)

Selection (line 1) mixes three modes, drawn each episode from the map's own generator:

* with probability ``p_interest``: a (region, strategy) of any task in proportion to
  ``interest / cost(strategy)``, and a goal uniform in the region;
* with probability ``p_random``: a (task, strategy) pair and a goal uniformly at random in the task's space;
* with probability ``p_poor``: a (region, strategy) chosen by interest as above, and a goal near the worst
  competence of the strategy's recent points there (Gaussian noise ``poor_noise``).

When every interest is zero the first and third modes fall back to the second.  Goals are in the task's
normalised unit box.  Tasks can be added at any episode (CHIME's emerging tasks).  The weights
``interest / cost`` of every (region, strategy) live in one array, rewritten one entry per update; a split
zeroes the parent's entries and appends its children's.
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


@dataclass
class TaskPartition:
    """One task's partition: the root region, its leaves, and the strategies offered for the task."""

    dim: int
    strategies: list[str]
    root: Region
    leaves: list[Region]


class InterestMap:
    """Per task a region tree with an interest per strategy in each region (see the module docstring)."""

    MODES = ("interest", "random", "poor")

    def __init__(self, costs: dict[str, float], rng: np.random.Generator, *, split_threshold: int = 50,
                 window: int = 20, candidate_cuts: int = 9, p_interest: float = 0.7, p_random: float = 0.2,
                 p_poor: float = 0.1, poor_noise: float = 0.05) -> None:
        total = p_interest + p_random + p_poor
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"interest.p_interest + interest.p_random + interest.p_poor must be 1, got {total:g}")
        if min(p_interest, p_random, p_poor) < 0:
            raise ValueError("interest.p_interest, interest.p_random and interest.p_poor must be >= 0")
        for name, cost in costs.items():
            if not cost > 0:
                raise ValueError(f"strategy {name!r}: cost must be > 0, got {cost}")
        self.costs = dict(costs)
        self.rng = rng
        self.split_threshold = int(split_threshold)
        self.window = int(window)
        self.candidate_cuts = int(candidate_cuts)
        self.p = np.array([p_interest, p_random, p_poor])
        self._mode_cdf = np.cumsum(self.p)
        self._mode_cdf /= self._mode_cdf[-1]   # as Generator.choice normalises p
        self.poor_noise = float(poor_noise)
        self.tasks: dict[str, TaskPartition] = {}
        self.pairs: list[tuple[str, str]] = []   # every (task, strategy) offered, in insertion order
        self.weights = _Weights()

    @property
    def dims(self) -> dict[str, int]:
        return {t: p.dim for t, p in self.tasks.items()}

    def add_task(self, task: str, dim: int, strategies: list[str]) -> None:
        """Cover ``task`` (a space of dimension ``dim``) with one region, offered to ``strategies``."""
        for s in strategies:
            if s not in self.costs:
                raise ValueError(f"unknown strategy {s!r}")
        if task in self.tasks:
            return
        root = Region(np.zeros(dim), np.ones(dim), len(strategies))
        self.tasks[task] = TaskPartition(int(dim), list(strategies), root, [root])
        self.pairs.extend((task, s) for s in strategies)
        self.weights.append(task, root, [self.costs[s] for s in strategies])

    # ---------------------------------------------------------------- selection
    def select(self) -> Choice:
        return self._choose(int(self._mode_cdf.searchsorted(self.rng.random(), side="right")), None)

    def select_many(self, n: int) -> list[Choice]:
        """``n`` choices from the map as it stands (a batch, ``learner.batch``): each drawn as :meth:`select`
        draws it, with no update in between."""
        return [self.select() for _ in range(n)]

    def _choose(self, mode: int, _unused) -> Choice:
        if mode != 1 and self.pairs:
            pick = self.weights.draw(self.rng)
            if pick is not None:
                task, leaf, k = pick
                if mode == 0 or not leaf.points:
                    goal = leaf.lo + self.rng.random(leaf.lo.size) * (leaf.hi - leaf.lo)
                else:
                    goal = self._near_worst(leaf, k)
                return Choice(self.tasks[task].strategies[k], task, goal, self.MODES[mode])
        task, strategy = self.pairs[int(self.rng.integers(len(self.pairs)))]
        return Choice(strategy, task, self.rng.random(self.tasks[task].dim), "random")

    def _near_worst(self, leaf: Region, k: int) -> np.ndarray:
        """A goal near the worst competence among strategy ``k``'s last ``window`` points of the leaf (the
        "poor" mode; the leaf's last points when the strategy has none there)."""
        mine = [i for i in range(len(leaf.points) - 1, -1, -1) if leaf.strategies[i] == k][: self.window]
        recent = mine or list(range(max(0, len(leaf.points) - self.window), len(leaf.points)))
        worst = leaf.points[min(recent, key=lambda i: leaf.competences[i])]
        return np.clip(worst + self.rng.normal(0.0, self.poor_noise, worst.size), leaf.lo, leaf.hi)

    # ------------------------------------------------------------------ update
    def update(self, strategy: str, task: str, point: np.ndarray, competence: float, sample: float) -> None:
        """Add a point of ``strategy`` (its competence and progress sample) to the leaf of ``task`` holding it;
        split the leaf when it holds too many points.  A strategy not offered for the task adds nothing."""
        part = self.tasks[task]
        try:
            k = part.strategies.index(strategy)
        except ValueError:
            return
        leaf = part.root.leaf_for(point.tolist())   # Python floats: the descent compares them faster
        leaf.add(point, k, competence, sample, self.window)
        self.weights.set(leaf, k, self.costs[strategy])
        if len(leaf.points) > self.split_threshold:
            children = leaf.split(self.window, self.candidate_cuts)
            if children is not None:
                part.leaves.remove(leaf)
                part.leaves.extend(children)
                self.weights.split(task, leaf, children, [self.costs[s] for s in part.strategies])


class _Weights:
    """The selection weight ``interest * volume / cost`` (0 unless the interest is > 0) of every (leaf,
    strategy), one slot each: a leaf's strategies hold consecutive slots from ``leaf.slot``; a split leaves its parent's
    slots at 0 and appends its children's.  A draw picks a slot in proportion to its weight (one
    ``rng.random()``)."""

    _checkpoint_transient = ("_cdf",)   # a cache of the cumulative weights: None after a load

    def __init__(self) -> None:
        self.owner: list[tuple[str, Region, int]] = []   # slot -> (task, leaf, strategy index)
        self.w = np.zeros(64)
        self.n = 0
        self._cdf: np.ndarray | None = None

    def append(self, task: str, leaf: Region, costs: list[float]) -> None:
        """Give ``leaf`` one slot per strategy (of these costs)."""
        k = len(costs)
        while self.n + k > len(self.w):
            self.w = np.concatenate([self.w, np.zeros(len(self.w))])
        leaf.slot = self.n
        for j, cost in enumerate(costs):
            self.owner.append((task, leaf, j))
            self._write(self.n + j, leaf, j, cost)
        self.n += k
        self._cdf = None

    def _write(self, i: int, leaf: Region, k: int, cost: float) -> None:
        interest = leaf.interest[k]
        self.w[i] = interest * leaf.volume * (1.0 / cost) if interest > 0 else 0.0

    def set(self, leaf: Region, k: int, cost: float) -> None:
        """Rewrite the weight of (``leaf``, strategy ``k``) after its interest changed."""
        self._write(leaf.slot + k, leaf, k, cost)
        self._cdf = None

    def split(self, task: str, leaf: Region, children: tuple[Region, Region], costs: list[float]) -> None:
        self.w[leaf.slot: leaf.slot + len(costs)] = 0.0
        for child in children:
            self.append(task, child, costs)

    def draw(self, rng: np.random.Generator) -> tuple[str, Region, int] | None:
        """A (task, leaf, strategy index) drawn in proportion to its weight, or None (no draw) when every
        weight is 0."""
        if self._cdf is None:
            self._cdf = self.w[: self.n].cumsum()
        total = self._cdf[-1] if self.n else 0.0
        if not total > 0:
            return None
        i = int(self._cdf.searchsorted(rng.random() * total, side="right"))
        if i >= self.n:                       # rounding at the very top: the last slot of positive weight
            i = int(np.flatnonzero(self.w[: self.n])[-1])
        return self.owner[i]
