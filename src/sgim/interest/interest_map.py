"""The interest map R (paper Alg. 1 lines 1 and 6): per task one partition of its outcome space into regions,
in each region an interest per strategy (SGIM-ACTS).

Update (line 6).  After each episode every region that observed something gets a point: the region of the
goal w_g in the goal's task, and the region of the reached outcome w_r in every other task whose outcome
changed (comp(w_r), line 4).  A point carries the episode's strategy and its progress sample

    p(x) = max(0, c(x) - C_before(x)),    C(x) = exp(-d_nn(x) / kappa)

the rise of the learner's competence at x: C(x) is its competence there, d_nn(x) the distance from x to
the nearest outcome it has reached in that space (the least its best means can miss x by), before the
episode; c(x) what the episode reached, exp(-d(w_g, w_r) / kappa) at the goal and 1 at w_r itself.  The
interest of a strategy in a region is its mean p over its last ``window`` points there
(:mod:`sgim.interest.region`): the paper's "derivative of the competence of the enclosed outcomes",
measured on the same point before and after, so the differences between goals cancel.  Measured on
IM-PB, Setup1 (``benchmarks/results/curriculum.md``): the progress of windows of raw goal competences,
|mean of the newer half - mean of the older half| of 20, is that of the same windows shuffled (e.g. hand
0.113 against 0.104), so it measured noise; the mean rise is exactly 0 where nothing is learned, and a
region whose competences are i.i.d. sees its samples (the increments of a record) fade: 9e-6 against
1.9e-3 for a trend of +0.002 per point after 200 points (``tests/test_interest.py``).

Selection (line 1) mixes three modes, drawn each episode from the map's own generator:

* with probability ``p_interest``: a (region, strategy) of any task in proportion to
  ``interest * volume / cost(strategy)``, and a goal uniform in the region -- goals are drawn with a
  density proportional to interest / cost, whatever the partition: a task or a strategy with more
  points, hence more regions, gets no more weight (measured: weighting regions by interest alone gave
  the hand, which every episode moves, 29 % of IM-PB's episodes and 4 to 5 times the regions of the
  others; by interest x volume 21 %);
* with probability ``p_random``: a (task, strategy) pair and a goal uniformly at random in the task's space;
* with probability ``p_poor``: a (region, strategy) chosen by interest as above, and a goal near the worst
  competence of the strategy's recent points there (Gaussian noise ``poor_noise``).

When every interest is zero the first and third modes fall back to the second.  Goals are in the task's
normalised unit box.  Tasks can be added at any episode (CHIME's emerging tasks) and removed (a task whose
last model was dropped): a removed task keeps its regions, offers nothing, and learns nothing until it is
added again, with its regions as they were.  The weights of every
(region, strategy) live in one Fenwick tree, rewritten one entry per update; a split zeroes the parent's
entries and appends its children's.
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
    """One task's partition: the root region, its leaves, the strategies offered for the task, and whether the
    task is in the task set (``active``)."""

    dim: int
    strategies: list[str]
    root: Region
    leaves: list[Region]
    active: bool = True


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

    def _checkpoint_restore(self) -> None:
        """After a checkpoint is loaded: which slot of the selection weights is whose, rebuilt from the
        regions (the weights themselves are saved)."""
        owner: list = [None] * self.weights.n
        for task, part in self.tasks.items():
            stack = [part.root]
            while stack:
                region = stack.pop()
                for j in range(region.n_strategies):
                    owner[region.slot + j] = (task, region, j)
                if region.children is not None:
                    stack.extend(region.children)
        self.weights.owner = owner

    @property
    def dims(self) -> dict[str, int]:
        return {t: p.dim for t, p in self.tasks.items()}

    def add_task(self, task: str, dim: int, strategies: list[str]) -> None:
        """Cover ``task`` (a space of dimension ``dim``) with one region, offered to ``strategies``."""
        for s in strategies:
            if s not in self.costs:
                raise ValueError(f"unknown strategy {s!r}")
        part = self.tasks.get(task)
        if part is not None:
            if not part.active:                  # back in the task set: its regions weigh again
                part.active = True
                self.pairs.extend((task, s) for s in part.strategies)
                for leaf in part.leaves:
                    for k, s in enumerate(part.strategies):
                        self.weights.set(leaf, k, self.costs[s])
            return
        root = Region(np.zeros(dim), np.ones(dim), len(strategies))
        self.tasks[task] = TaskPartition(int(dim), list(strategies), root, [root])
        self.pairs.extend((task, s) for s in strategies)
        self.weights.append(task, root, [self.costs[s] for s in strategies])

    def remove_task(self, task: str) -> None:
        """Take ``task`` out of the choices: its pairs go, its regions' weights are 0 (their points are kept)."""
        part = self.tasks.get(task)
        if part is None or not part.active:
            return
        part.active = False
        self.pairs = [pair for pair in self.pairs if pair[0] != task]
        for leaf in part.leaves:
            for k in range(len(part.strategies)):
                self.weights.zero(leaf, k)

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
                if mode == 0 or leaf.n == 0:
                    goal = leaf.lo + self.rng.random(leaf.lo.size) * (leaf.hi - leaf.lo)
                else:
                    goal = self._near_worst(leaf, k)
                return Choice(self.tasks[task].strategies[k], task, goal, self.MODES[mode])
        task, strategy = self.pairs[int(self.rng.integers(len(self.pairs)))]
        return Choice(strategy, task, self.rng.random(self.tasks[task].dim), "random")

    def _near_worst(self, leaf: Region, k: int) -> np.ndarray:
        """A goal near the worst competence among strategy ``k``'s last ``window`` points of the leaf (the
        "poor" mode; the leaf's last points when the strategy has none there)."""
        strategies, competences = leaf.strategies.tolist(), leaf.competences.tolist()
        mine = [i for i in range(leaf.n - 1, -1, -1) if strategies[i] == k][: self.window]
        recent = mine or list(range(max(0, leaf.n - self.window), leaf.n))
        worst = leaf.points[min(recent, key=lambda i: competences[i])]
        return np.clip(worst + self.rng.normal(0.0, self.poor_noise, worst.size), leaf.lo, leaf.hi)

    # ------------------------------------------------------------------ update
    def update(self, strategy: str, task: str, point: np.ndarray, competence: float, sample: float) -> None:
        """Add a point of ``strategy`` (its competence and progress sample) to the leaf of ``task`` holding it;
        split the leaf when it holds too many points.  A strategy not offered for the task, or a removed task,
        adds nothing."""
        part = self.tasks[task]
        if not part.active:
            return
        try:
            k = part.strategies.index(strategy)
        except ValueError:
            return
        leaf = part.root.leaf_for(point.tolist())   # Python floats: the descent compares them faster
        leaf.add(point, k, competence, sample, self.window)
        self.weights.set(leaf, k, self.costs[strategy])
        if leaf.n > self.split_threshold:
            children = leaf.split(self.window, self.candidate_cuts)
            if children is not None:
                part.leaves.remove(leaf)
                part.leaves.extend(children)
                self.weights.split(task, leaf, children, [self.costs[s] for s in part.strategies])


class _Weights:
    """The selection weight ``interest * volume / cost`` (0 unless the interest is > 0) of every (leaf,
    strategy), one slot each: a leaf's strategies hold consecutive slots from ``leaf.slot``; a split leaves
    its parent's slots at 0 and appends its children's.  The weights are held in a Fenwick tree (prefix sums
    in O(log n) per update and per draw, so a draw costs the same with 10^2 or 10^6 regions).  A draw picks
    a slot in proportion to its weight (one ``rng.random()``)."""

    _checkpoint_transient = ("owner",)   # rebuilt from the regions by InterestMap._checkpoint_restore

    def __init__(self) -> None:
        self.owner: list[tuple[str, Region, int]] = []   # slot -> (task, leaf, strategy index)
        self.w = np.zeros(64)
        self.sums = np.zeros(65)                         # Fenwick tree over w, 1-based
        self.n = 0
        self.positive = 0                                # slots of weight > 0

    def append(self, task: str, leaf: Region, costs: list[float]) -> None:
        """Give ``leaf`` one slot per strategy (of these costs)."""
        k = len(costs)
        if self.n + k > len(self.w):
            self.w = np.concatenate([self.w, np.zeros(len(self.w))])
            self._rebuild()
        leaf.slot = self.n
        for j, cost in enumerate(costs):
            self.owner.append((task, leaf, j))
            self._write(self.n + j, leaf, j, cost)
        self.n += k

    def _rebuild(self) -> None:
        """The Fenwick tree of ``w`` (after it grew)."""
        sums = [0.0] + self.w.tolist()
        size = len(sums)
        for i in range(1, size):
            j = i + (i & -i)
            if j < size:
                sums[j] += sums[i]
        self.sums = np.array(sums)

    def _write(self, i: int, leaf: Region, k: int, cost: float) -> None:
        interest = leaf.interest[k]
        self._put(i, interest * leaf.volume * (1.0 / cost) if interest > 0 else 0.0)

    def _put(self, i: int, value: float) -> None:
        w = memoryview(self.w)   # the arrays' items as Python floats, without numpy's scalar indexing
        old = w[i]
        if value == old:
            return
        self.positive += (value > 0.0) - (old > 0.0)
        w[i] = value
        delta = value - old
        sums, size = memoryview(self.sums), len(self.sums)
        j = i + 1
        while j < size:
            sums[j] += delta
            j += j & -j

    def set(self, leaf: Region, k: int, cost: float) -> None:
        """Rewrite the weight of (``leaf``, strategy ``k``) after its interest changed."""
        self._write(leaf.slot + k, leaf, k, cost)

    def zero(self, leaf: Region, k: int) -> None:
        """Weight 0 for (``leaf``, strategy ``k``) (its task was removed)."""
        self._put(leaf.slot + k, 0.0)

    def split(self, task: str, leaf: Region, children: tuple[Region, Region], costs: list[float]) -> None:
        for j in range(len(costs)):
            self._put(leaf.slot + j, 0.0)
        for child in children:
            self.append(task, child, costs)

    def draw(self, rng: np.random.Generator) -> tuple[str, Region, int] | None:
        """A (task, leaf, strategy index) drawn in proportion to its weight, or None (no draw) when every
        weight is 0: the first slot whose prefix sum exceeds u * total (u uniform in [0, 1))."""
        if self.positive == 0:
            return None
        sums, size = memoryview(self.sums), len(self.sums)
        total, j = 0.0, size - 1
        while j > 0:                       # prefix sum of every slot
            total += sums[j]
            j -= j & -j
        target = rng.random() * total
        pos, step = 0, 1 << (size - 1).bit_length()
        while step:                        # Fenwick descent: the largest pos with prefix(pos) <= target
            nxt = pos + step
            if nxt < size and sums[nxt] <= target:
                pos = nxt
                target -= sums[nxt]
            step >>= 1
        w, i = memoryview(self.w), min(pos, self.n - 1)
        while i < self.n - 1 and w[i] <= 0.0:   # rounding: never a slot of weight 0
            i += 1
        while w[i] <= 0.0:
            i -= 1
        return self.owner[i]
