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

Per episode the map keeps its selection cheap: the mode is drawn from a
precomputed cumulative distribution (the draw of ``rng.choice(3, p=p)``,
without its checks), and the weights ``interest / cost`` of every leaf live in
one array, rewritten one entry per update; a split zeroes the parent's entry
and inserts its children's, and only a new task rebuilds the array.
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
    _checkpoint_transient = ("_weights",)   # derived from the leaves: None after a load, rebuilt on first use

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
        self.dims: dict[str, int] = {}
        self.trees: dict[tuple[str, str], Region] = {}
        self.leaves: dict[tuple[str, str], list[Region]] = {}
        self._weights: _LeafWeights | None = None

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
        self._weights = None

    # ---------------------------------------------------------------- selection
    def select(self) -> Choice:
        # = self.rng.choice(3, p=self.p), draw for draw
        mode = self.MODES[int(self._mode_cdf.searchsorted(self.rng.random(), side="right"))]
        if mode != "random":
            pick = self._leaf_by_interest()
            if pick is not None:
                (task, strategy), leaf = pick
                if mode == "interest" or not leaf.goals:
                    goal = leaf.lo + self.rng.random(leaf.lo.size) * (leaf.hi - leaf.lo)
                else:
                    goal = self._near_worst(leaf)
                return Choice(strategy, task, goal, mode)
            mode = "random"
        task, strategy = self.pairs[int(self.rng.integers(len(self.trees)))]
        return Choice(strategy, task, self.rng.random(self.dims[task]), mode)

    def select_many(self, n: int) -> list[Choice]:
        """``n`` choices from the map as it stands (a batch, ``learner.batch``): each mode, leaf and goal drawn
        as :meth:`select` draws them with no update in between, the draws vectorised (another stream of
        the generator than ``n`` calls of :meth:`select`)."""
        rng = self.rng
        modes = self._mode_cdf.searchsorted(rng.random(n), side="right").tolist()
        u = rng.random((n, max(self.dims.values())))
        by_interest = [i for i, m in enumerate(modes) if m != 1]
        picks = self._weights_().draw_many(rng, len(by_interest)) if by_interest else []
        if not picks:
            modes = [1] * n
        out: list[Choice | None] = [None] * n
        for i, ((task, strategy), leaf) in zip(by_interest, picks):
            if modes[i] == 0 or not leaf.goals:
                goal = leaf.lo + u[i, : leaf.lo.size] * (leaf.hi - leaf.lo)
            else:
                goal = self._near_worst(leaf)
            out[i] = Choice(strategy, task, goal, self.MODES[modes[i]])
        at_random = [i for i, m in enumerate(modes) if m == 1]
        pairs = self.pairs
        for i, p in zip(at_random, rng.integers(len(pairs), size=len(at_random)).tolist()):
            task, strategy = pairs[p]
            out[i] = Choice(strategy, task, u[i, : self.dims[task]].copy(), "random")
        return out

    def _near_worst(self, leaf: Region) -> np.ndarray:
        """A goal near the worst-reached of the leaf's recent goals (the "poor" mode)."""
        recent = slice(-self.window, None)
        worst = leaf.goals[recent][int(np.argmin(leaf.competences[recent]))]
        return np.clip(worst + self.rng.normal(0.0, self.poor_noise, worst.size), leaf.lo, leaf.hi)

    def _leaf_by_interest(self):
        """A ((task, strategy), leaf) drawn in proportion to interest / cost among the leaves of positive
        interest, or None when there is none."""
        return self._weights_().draw(self.rng)

    def _weights_(self) -> "_LeafWeights":
        if self._weights is None:
            self._weights = _LeafWeights(self.leaves, self.costs)
        return self._weights

    # ------------------------------------------------------------------ update
    def update(self, strategy: str, task: str, goal: np.ndarray, competence: float) -> None:
        """Add the goal's competence to its leaf; split the leaf when it holds too many goals."""
        key = (task, strategy)
        leaf = self.trees[key].leaf_for(goal.tolist())   # Python floats: the descent compares them faster
        leaf.add(goal, competence, self.window)
        if self._weights is not None:
            self._weights.set(key, leaf, self.costs[strategy])
        if len(leaf.goals) > self.split_threshold:
            children = leaf.split(self.window, self.candidate_cuts)
            if children is not None:
                ls = self.leaves[key]
                ls.remove(leaf)
                ls.extend(children)
                if self._weights is not None:
                    self._weights.split(key, leaf, children, self.costs[strategy])

    # ----------------------------------------------------------------- reading
    def interests(self) -> dict[tuple[str, str], float]:
        """Total interest / cost per (task, strategy)."""
        return {k: sum(l.interest for l in ls) / self.costs[k[1]] for k, ls in self.leaves.items()}


class _LeafWeights:
    """The selection weights of every leaf, in the order of ``InterestMap.leaves``: ``interest / cost`` where
    the interest is > 0, else 0.

    A draw picks a leaf of positive interest with the same arithmetic as summing
    the positive weights alone: their cumulative sums are the same numbers
    (adding a 0 changes no sum), the total is the sum of the positive weights,
    and ``searchsorted(..., side="right")`` never lands on a weight of 0.

    So a split need not rebuild the array (O(number of leaves) in Python): the
    parent's slot stays with weight 0 and its children are inserted at the end
    of their (task, strategy)'s segment, which keeps the order of the live
    leaves (``ls.remove(leaf); ls.extend(children)``) and every draw."""

    def __init__(self, leaves: dict[tuple[str, str], list[Region]], costs: dict[str, float]) -> None:
        self.keys = list(leaves)
        self.slots = {key: list(ls) for key, ls in leaves.items()}          # per key, dead parents included
        self.position = {id(leaf): i for ls in self.slots.values() for i, leaf in enumerate(ls)}
        self.w = np.zeros(sum(len(ls) for ls in self.slots.values()))
        self.positive = np.zeros(len(self.w), dtype=bool)
        self.start: dict[tuple[str, str], int] = {}
        i = 0
        for key in self.keys:
            self.start[key] = i
            for leaf in self.slots[key]:
                self._write(i, leaf.interest, costs[key[1]])
                i += 1
        self._cdf: np.ndarray | None = None

    def _write(self, i: int, interest: float, cost: float) -> None:
        positive = interest > 0
        self.w[i] = interest * (1.0 / cost) if positive else 0.0
        self.positive[i] = positive

    def set(self, key: tuple[str, str], leaf: Region, cost: float) -> None:
        """Rewrite the weight of ``leaf`` after its interest changed."""
        self._write(self.start[key] + self.position[id(leaf)], leaf.interest, cost)
        self._cdf = None

    def split(self, key: tuple[str, str], leaf: Region, children: tuple[Region, Region], cost: float) -> None:
        """``leaf`` became ``children``: its slot keeps weight 0, theirs go at the end of ``key``'s segment."""
        self._write(self.start[key] + self.position.pop(id(leaf)), 0.0, cost)
        slots = self.slots[key]
        end = self.start[key] + len(slots)
        for child in children:
            self.position[id(child)] = len(slots)
            slots.append(child)
        n = len(children)
        self.w = np.insert(self.w, end, np.zeros(n))
        self.positive = np.insert(self.positive, end, np.zeros(n, dtype=bool))
        for other in self.keys[self.keys.index(key) + 1:]:
            self.start[other] += n
        for j, child in enumerate(children):
            self._write(end + j, child.interest, cost)
        self._cdf = None

    def _cumulate(self) -> None:
        if self._cdf is None:
            where = self.positive.nonzero()[0]
            self._cdf = self.w.cumsum()
            self._total = self.w[where].sum()
            self._last = int(where[-1]) if where.size else -1

    def _at(self, i: int) -> tuple[tuple[str, str], Region]:
        for key in reversed(self.keys):
            if i >= self.start[key]:
                return key, self.slots[key][i - self.start[key]]
        raise AssertionError("unreachable: a drawn position lies in a segment")

    def draw(self, rng: np.random.Generator) -> tuple[tuple[str, str], Region] | None:
        """A (key, leaf) drawn in proportion to its weight (one ``rng.random()``), or None (no draw) when no
        leaf has a positive interest."""
        self._cumulate()
        if self._last < 0:
            return None
        return self._at(min(int(self._cdf.searchsorted(rng.random() * self._total, side="right")), self._last))

    def draw_many(self, rng: np.random.Generator, n: int) -> list[tuple[tuple[str, str], Region]]:
        """``n`` independent draws of :meth:`draw` (one ``rng.random(n)``), or [] (no draw) when no leaf has a
        positive interest."""
        self._cumulate()
        if self._last < 0:
            return []
        positions = np.minimum(self._cdf.searchsorted(rng.random(n) * self._total, side="right"), self._last)
        return [self._at(i) for i in positions.tolist()]
