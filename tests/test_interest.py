import numpy as np
import pytest

from sgim.interest import InterestMap, Region, progress_sample, split_score, window_progress


def test_progress_is_the_mean_rise_of_competence():
    assert progress_sample(0.7, 0.4) == pytest.approx(0.3)
    assert progress_sample(0.2, 0.4) == 0.0            # the learner keeps its best means: no loss
    assert window_progress([0.1, 0.1, 0.5, 0.3], window=2) == pytest.approx(0.4)   # last 2 only
    assert window_progress([], window=4) == 0.0


def _record_region(attempts: np.ndarray, window: int = 20) -> float:
    """A region whose points all sit at one place, fed attempts of those competences: the learner's
    competence there before each one is the best attempt so far (what the memory's best means reaches)."""
    region = Region(np.zeros(1), np.ones(1), 1)
    best = 0.0
    for c in attempts:
        region.add(np.array([0.5]), 0, float(c), progress_sample(float(c), best), window)
        best = max(best, float(c))
    return region.interest[0]


def test_noise_floor_iid_competences_are_below_a_real_trend():
    """The noise floor of the progress measure: in a region whose competences are i.i.d. (no progress) the
    competence the learner holds stops rising, so its progress samples (the record's increments) fade,
    while a real trend keeps raising it.  Over 20 seeds, after 200 attempts, window 20: i.i.d.
    U(0.2, 0.6) against the same noise on a trend from 0.2 to 0.6 (+0.002 per attempt)."""
    rng = np.random.default_rng(0)
    iid, trend = [], []
    for _ in range(20):
        noise = rng.uniform(-0.2, 0.2, 200)
        iid.append(_record_region(0.4 + noise))
        trend.append(_record_region(np.linspace(0.2, 0.6, 200) + 0.5 * noise))
    assert np.mean(iid) < 0.25 * np.mean(trend)
    assert np.mean(iid) < 0.002 and np.mean(trend) > 0.0015   # 0.002 per attempt is the trend's own rise


def test_split_score_weighs_both_sizes():
    # the cardinality term matters: a balanced cut beats a lopsided one at equal progress gap
    assert split_score(25, 25, 0.5, 0.0) > split_score(1, 49, 0.5, 0.0)
    assert split_score(10, 10, 0.3, 0.3) == 0.0
    assert split_score(10, 10, 0.4, 0.1) == pytest.approx(100 * 0.3)


def test_split_separates_progressing_from_flat_part():
    rng = np.random.default_rng(0)
    region = Region(np.zeros(2), np.ones(2), 2)
    for t in range(60):
        u = rng.random(2)
        # x < 0.3: competence rising there (positive progress samples); elsewhere none
        region.add(u, t % 2, 0.5, 0.1 + 0.05 * rng.random() if u[0] < 0.3 else 0.0, window=20)
    j, v = region.best_cut(window=20, candidate_cuts=19)
    assert j == 0 and 0.2 <= v <= 0.45
    left, right = region.split(window=20, candidate_cuts=19)
    assert min(left.interest) > max(right.interest) == 0.0
    assert len(left.points) + len(right.points) == 60
    assert left.n + right.n == 60 and (left.points[:, 0] < 0.45).all() and (right.points[:, 0] >= 0.2).all()
    assert region.leaf_for(np.array([0.1, 0.5])) is left


def test_flat_region_splits_at_the_median_of_its_longest_side():
    region = Region(np.zeros(2), np.array([1.0, 0.5]), 1)
    rng = np.random.default_rng(1)
    for _ in range(51):
        region.add(rng.random(2) * [1.0, 0.5], 0, 0.5, 0.0, window=20)
    j, v = region.best_cut(window=20, candidate_cuts=9)
    assert j == 0


def test_identical_points_do_not_split_forever():
    region = Region(np.zeros(2), np.ones(2), 1)
    for _ in range(60):
        region.add(np.array([0.5, 0.5]), 0, 0.2, 0.01, window=20)
    assert region.split(window=20, candidate_cuts=9) is None
    assert region.is_leaf and len(region.points) <= 60


def _map(costs, **kw):
    return InterestMap(costs, np.random.default_rng(0), **kw)


def test_selection_follows_interest():
    im = _map({"s": 1.0}, p_interest=1.0, p_random=0.0, p_poor=0.0)
    im.add_task("a", 1, ["s"])
    im.add_task("b", 1, ["s"])
    for i in range(20):
        im.update("s", "a", np.array([0.5]), 0.5, 0.05)     # progressing
        im.update("s", "b", np.array([0.5]), 0.3, 0.0)      # flat
    tasks = [im.select().task for _ in range(200)]
    assert tasks.count("a") == 200


def test_one_partition_per_task_a_strategy_used_more_gets_no_more_weight():
    """The interest map partitions each task once: a strategy with 4x the points of another, at the same
    progress per point, is chosen as often (weights are means per region, not sums over its own leaves)."""
    im = _map({"often": 1.0, "rarely": 1.0}, p_interest=1.0, p_random=0.0, p_poor=0.0, split_threshold=30)
    im.add_task("t", 2, ["often", "rarely"])
    rng = np.random.default_rng(2)
    for i in range(1000):
        im.update("often" if i % 5 else "rarely", "t", rng.random(2), 0.5, 0.02)
    assert len(im.tasks["t"].leaves) > 10
    chosen = [im.select().strategy for _ in range(4000)]
    assert chosen.count("rarely") / 4000 == pytest.approx(0.5, abs=0.05)


def test_a_task_with_more_points_gets_no_more_weight():
    """Regions weigh interest x volume: a task whose every episode adds a point (many regions) is chosen as
    often as one with 5x fewer points (few regions) at the same progress per point."""
    im = _map({"s": 1.0}, p_interest=1.0, p_random=0.0, p_poor=0.0, split_threshold=20)
    im.add_task("busy", 2, ["s"])
    im.add_task("quiet", 2, ["s"])
    rng = np.random.default_rng(4)
    for i in range(2000):
        im.update("s", "busy", rng.random(2), 0.5, 0.02)
        if i % 5 == 0:
            im.update("s", "quiet", rng.random(2), 0.5, 0.02)
    assert len(im.tasks["busy"].leaves) > 3 * len(im.tasks["quiet"].leaves)
    chosen = [im.select().task for _ in range(4000)]
    assert chosen.count("quiet") / 4000 == pytest.approx(0.5, abs=0.05)


def test_every_point_counts_for_its_own_strategy_only():
    im = _map({"s": 1.0, "t": 1.0})
    im.add_task("a", 1, ["s"])
    im.update("t", "a", np.array([0.5]), 1.0, 0.9)          # not offered for a: ignored
    assert im.tasks["a"].root.n == 0
    im.update("s", "a", np.array([0.5]), 1.0, 0.9)
    assert im.tasks["a"].root.interest == [pytest.approx(0.9)]


def test_costs_divide_interest():
    counts = {}
    for cost_b in (1.0, 5.0):
        im = _map({"cheap": 1.0, "dear": cost_b}, p_interest=1.0, p_random=0.0, p_poor=0.0)
        im.add_task("t", 1, ["cheap", "dear"])
        for i in range(20):
            for s in ("cheap", "dear"):
                im.update(s, "t", np.array([0.5]), 0.5, 0.05)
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
        im.update("s", "a", np.array([0.1 * i, 0.5]), 0.9 if i != 7 else 0.0, 0.01)
    im.update("s", "a", np.array([0.95, 0.95]), 0.95, 0.01)
    g = np.array([im.select().goal for _ in range(50)])
    assert np.allclose(g.mean(axis=0), [0.7, 0.5], atol=0.02)


def test_probabilities_must_sum_to_one():
    with pytest.raises(ValueError, match="must be 1"):
        _map({"s": 1.0}, p_interest=0.5, p_random=0.2, p_poor=0.1)
    with pytest.raises(ValueError, match="cost"):
        _map({"s": 0.0})


def test_regions_split_as_points_arrive():
    im = _map({"s": 1.0}, split_threshold=10)
    im.add_task("a", 2, ["s"])
    rng = np.random.default_rng(3)
    for i in range(200):
        im.update("s", "a", rng.random(2), rng.random(), 0.1 * rng.random())
    leaves = im.tasks["a"].leaves
    assert len(leaves) >= 10
    assert all(len(l.points) <= 10 for l in leaves)
    assert sum(len(l.points) for l in leaves) == 200


def test_weights_follow_splits_and_new_tasks():
    """The weights draw each (leaf, strategy) in proportion to interest x volume / cost as a sum over every
    leaf would, through splits and a task added midway."""
    im = _map({"a": 1.0, "b": 3.0}, split_threshold=12, p_interest=1.0, p_random=0.0, p_poor=0.0)
    im.add_task("x", 2, ["a", "b"])
    rng = np.random.default_rng(5)
    for episode in range(1500):
        if episode == 700:
            im.add_task("y", 1, ["a"])
        task = "y" if episode >= 700 and rng.random() < 0.3 else "x"
        strategy = "a" if task == "y" or rng.random() < 0.5 else "b"
        im.update(strategy, task, rng.random(im.tasks[task].dim), 0.5, rng.random() * (task == "x"))
    expected = {}
    for task, part in im.tasks.items():
        for leaf in part.leaves:
            for k, s in enumerate(part.strategies):
                expected[(task, s)] = expected.get((task, s), 0.0) + leaf.interest[k] * leaf.volume / im.costs[s]
    total = sum(expected.values())
    drawn = [im.select() for _ in range(6000)]
    for (task, s), w in expected.items():
        share = sum(c.task == task and c.strategy == s for c in drawn) / len(drawn)
        assert share == pytest.approx(w / total, abs=0.03), (task, s)
    assert sum(len(p.leaves) for p in im.tasks.values()) > 20


def test_a_removed_task_is_never_chosen_learns_nothing_and_comes_back_as_it_was():
    """A task taken out of the task set (its last model dropped) offers nothing in any mode and ignores
    points; added again, its regions weigh as before."""
    im = _map({"s": 1.0}, split_threshold=10)
    im.add_task("a", 1, ["s"])
    im.add_task("b", 1, ["s"])
    rng = np.random.default_rng(6)
    for _ in range(60):
        im.update("s", "a", rng.random(1), 0.5, 0.05)
        im.update("s", "b", rng.random(1), 0.5, 0.01)
    leaves = len(im.tasks["b"].leaves)
    before = [im.select().task for _ in range(2000)].count("b")
    assert leaves > 2 and before > 100
    im.remove_task("b")
    assert all(im.select().task == "a" for _ in range(2000))          # interest, random and poor modes
    im.update("s", "b", np.array([0.5]), 1.0, 0.9)
    assert len(im.tasks["b"].leaves) == leaves and sum(leaf.n for leaf in im.tasks["b"].leaves) == 60
    im.add_task("b", 1, ["s"])
    assert [im.select().task for _ in range(2000)].count("b") == pytest.approx(before, rel=0.2)
