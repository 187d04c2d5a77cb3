import numpy as np
import pytest

from sgim.interest import InterestMap, Region, progress, split_score
from sgim.interest.region import cut_quantiles, pairwise_sum, quantiles


def test_progress_is_the_difference_of_half_means():
    assert progress([0.1, 0.1, 0.5, 0.5], window=4) == pytest.approx(0.4)
    assert progress([0.5, 0.5, 0.1, 0.1], window=4) == pytest.approx(0.4)   # absolute value
    assert progress([0.9, 0.9, 0.1, 0.1, 0.3, 0.3], window=4) == pytest.approx(0.2)  # last 4 only
    assert progress([0.3], window=4) == 0.0
    assert progress([0.2] * 10, window=4) == 0.0


def test_split_score_weighs_both_sizes():
    # the cardinality term matters: a balanced cut beats a lopsided one at equal progress gap
    assert split_score(25, 25, 0.5, 0.0) > split_score(1, 49, 0.5, 0.0)
    assert split_score(10, 10, 0.3, 0.3) == 0.0
    assert split_score(10, 10, 0.4, 0.1) == pytest.approx(100 * 0.3)


def test_split_separates_progressing_from_flat_half():
    rng = np.random.default_rng(0)
    region = Region(np.zeros(2), np.ones(2))
    t = 0
    for _ in range(60):
        u = rng.random(2)
        # x < 0.3: competence rising over time; elsewhere flat
        c = min(1.0, t / 60) if u[0] < 0.3 else 0.5
        region.add(u, c, window=20)
        t += 1
    j, v = region.best_cut(window=20, candidate_cuts=19)
    assert j == 0 and 0.2 <= v <= 0.45
    left, right = region.split(window=20, candidate_cuts=19)
    assert left.interest > right.interest
    assert len(left.goals) + len(right.goals) == 60
    assert region.leaf_for(np.array([0.1, 0.5])) is left


def test_flat_region_splits_at_the_median_of_its_longest_side():
    region = Region(np.zeros(2), np.array([1.0, 0.5]))
    rng = np.random.default_rng(1)
    for _ in range(51):
        region.add(rng.random(2) * [1.0, 0.5], 0.5, window=20)
    j, v = region.best_cut(window=20, candidate_cuts=9)
    assert j == 0


def test_identical_goals_do_not_split_forever():
    region = Region(np.zeros(2), np.ones(2))
    for _ in range(60):
        region.add(np.array([0.5, 0.5]), 0.2, window=20)
    assert region.split(window=20, candidate_cuts=9) is None
    assert region.is_leaf and len(region.goals) <= 60


def _map(costs, **kw):
    return InterestMap(costs, np.random.default_rng(0), **kw)


def test_selection_follows_interest():
    im = _map({"s": 1.0}, p_interest=1.0, p_random=0.0, p_poor=0.0)
    im.add_task("a", 1, ["s"])
    im.add_task("b", 1, ["s"])
    for i in range(20):
        im.update("s", "a", np.array([0.5]), i / 20)      # progressing
        im.update("s", "b", np.array([0.5]), 0.3)         # flat
    tasks = [im.select().task for _ in range(200)]
    assert tasks.count("a") == 200


def test_costs_divide_interest():
    counts = {}
    for cost_b in (1.0, 5.0):
        im = _map({"cheap": 1.0, "dear": cost_b}, p_interest=1.0, p_random=0.0, p_poor=0.0)
        im.add_task("t", 1, ["cheap", "dear"])
        for i in range(20):
            for s in ("cheap", "dear"):
                im.update(s, "t", np.array([0.5]), i / 20)
        counts[cost_b] = sum(im.select().strategy == "dear" for _ in range(2000))
    assert counts[1.0] == pytest.approx(1000, abs=120)
    assert counts[5.0] == pytest.approx(2000 / 6, abs=80)


def test_zero_interest_falls_back_to_uniform_random():
    im = _map({"s": 1.0})
    im.add_task("a", 2, ["s"])
    goals = np.array([im.select().goal for _ in range(500)])
    assert goals.min() >= 0 and goals.max() <= 1
    assert abs(goals.mean() - 0.5) < 0.05


def test_poor_mode_aims_near_the_worst_goal():
    im = _map({"s": 1.0}, p_interest=0.0, p_random=0.0, p_poor=1.0, poor_noise=0.01)
    im.add_task("a", 2, ["s"])
    for i in range(10):
        im.update("s", "a", np.array([0.1 * i, 0.5]), 0.9 if i != 7 else 0.0)
    im.update("s", "a", np.array([0.95, 0.95]), 0.95)
    g = np.array([im.select().goal for _ in range(50)])
    assert np.allclose(g.mean(axis=0), [0.7, 0.5], atol=0.02)


def test_probabilities_must_sum_to_one():
    with pytest.raises(ValueError, match="must be 1"):
        _map({"s": 1.0}, p_interest=0.5, p_random=0.2, p_poor=0.1)
    with pytest.raises(ValueError, match="cost"):
        _map({"s": 0.0})


def test_regions_split_as_goals_arrive():
    im = _map({"s": 1.0}, split_threshold=10)
    im.add_task("a", 2, ["s"])
    rng = np.random.default_rng(3)
    for i in range(200):
        im.update("s", "a", rng.random(2), rng.random())
    leaves = im.leaves[("a", "s")]
    assert len(leaves) >= 10
    assert all(len(l.goals) <= 10 for l in leaves)
    assert sum(len(l.goals) for l in leaves) == 200


def test_progress_has_the_bits_of_np_mean():
    rng = np.random.default_rng(4)
    for _ in range(2000):
        c = np.exp(-3 * rng.random(int(rng.integers(0, 45))))
        w = np.asarray(c, dtype=float)[-20:]
        h = len(w) // 2
        expected = float(abs(w[h:].mean() - w[:h].mean())) if len(w) >= 2 else 0.0
        assert progress(list(c), 20) == expected
        assert progress(c, 20) == expected


def _main_leaf_by_interest(im):
    """main's leaf draw, the reference of the cached one: the weights rebuilt over every leaf at each draw."""
    keys, leaves, weights = [], [], []
    for key, ls in im.leaves.items():
        for leaf in ls:
            if leaf.interest > 0:
                keys.append(key)
                leaves.append(leaf)
                weights.append(leaf.interest * (1.0 / im.costs[key[1]]))
    if not weights:
        return None
    w = np.asarray(weights)
    i = min(int(np.searchsorted(np.cumsum(w), im.rng.random() * w.sum(), side="right")), len(w) - 1)
    return keys[i], leaves[i]


def test_mode_draw_is_rng_choice_draw_for_draw():
    for p in ([0.7, 0.2, 0.1], [0.0, 1.0, 0.0], [0.1, 0.1, 0.8], [1 / 3, 1 / 3, 1 / 3]):
        im = _map({"s": 1.0}, p_interest=p[0], p_random=p[1], p_poor=p[2])
        ref = np.random.default_rng(0)
        for _ in range(3000):
            expected = int(ref.choice(3, p=im.p))
            assert int(im._mode_cdf.searchsorted(im.rng.random(), side="right")) == expected


def test_cached_leaf_weights_draw_what_main_drew():
    """Two maps fed the same goals (splits, a task added midway): from the same generator state, the
    cached weights pick the same leaf as main's rebuilt list, with the same draws."""
    ours, ref = (_map({"a": 1.0, "b": 3.0}, split_threshold=12) for _ in range(2))
    for im in (ours, ref):
        im.add_task("x", 2, ["a", "b"])
    rng = np.random.default_rng(5)
    for episode in range(1500):
        if episode == 700:
            for im in (ours, ref):
                im.add_task("y", 1, ["a"])
        ref.rng.bit_generator.state = ours.rng.bit_generator.state
        got, expected = ours._leaf_by_interest(), _main_leaf_by_interest(ref)
        assert (got is None) == (expected is None)
        if got is not None:
            assert got[0] == expected[0]
            assert np.array_equal(got[1].lo, expected[1].lo) and np.array_equal(got[1].hi, expected[1].hi)
        assert ours.rng.bit_generator.state == ref.rng.bit_generator.state
        task = "y" if episode >= 700 and rng.random() < 0.3 else "x"
        strategy = "a" if task == "y" or rng.random() < 0.5 else "b"
        goal, comp = rng.random(ours.dims[task]), rng.random()
        for im in (ours, ref):
            im.update(strategy, task, goal, comp)
    assert sum(len(ls) for ls in ours.leaves.values()) > 20


def test_pairwise_sum_has_the_bits_of_np_add_reduce():
    rng = np.random.default_rng(6)
    for t in range(3000):
        n = int(rng.integers(0, 400))
        x = rng.random(n) * 10.0 ** rng.integers(-4, 4, n) * rng.choice([-1.0, 1.0], n)
        if t % 5 == 0:
            x[rng.random(n) < 0.3] = -0.0
        expected = float(np.add.reduce(x))
        got = pairwise_sum(x.tolist())
        assert got == expected and np.signbit(got) == np.signbit(expected), n


def test_quantiles_have_the_bits_of_np_quantile():
    rng = np.random.default_rng(7)
    for t in range(3000):
        n, k = int(rng.integers(1, 120)), int(rng.integers(1, 20))
        x = rng.random(n)
        if t % 3 == 0:
            x = np.round(x, int(rng.integers(0, 3)))   # ties
        expected = np.quantile(x, np.linspace(0, 1, k + 2)[1:-1]).tolist()
        assert quantiles(x.tolist(), cut_quantiles(k)) == expected


def _numpy_best_cut(region, window, candidate_cuts):
    """The cut as main computed it before the plain-Python one: masks, np.quantile, np.unique."""
    g, c = np.asarray(region.goals), np.asarray(region.competences)
    best, cut = 0.0, None
    for j in range(g.shape[1]):
        for v in np.unique(np.quantile(g[:, j], np.linspace(0, 1, candidate_cuts + 2)[1:-1])):
            left = g[:, j] < v
            nl = int(np.count_nonzero(left))
            if 0 < nl < len(g):
                s = split_score(nl, len(g) - nl, progress(c[left], window), progress(c[~left], window))
                if s > best:
                    best, cut = s, (j, float(v))
    return cut


def test_best_cut_is_the_numpy_cut():
    rng = np.random.default_rng(8)
    found = 0
    for t in range(400):
        dim, n, k = int(rng.integers(1, 4)), int(rng.integers(3, 80)), int(rng.integers(1, 12))
        region = Region(np.zeros(dim), np.ones(dim))
        for _ in range(n):
            g = rng.random(dim) if t % 4 else np.round(rng.random(dim), 1)
            region.add(g, float(np.exp(-3 * rng.random())), 20)
        expected = _numpy_best_cut(region, 20, k)
        found += expected is not None
        if expected is not None:
            assert region.best_cut(20, k) == expected
    assert found > 300
