import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgim.memory import NNIndex


def brute(points, x, k):
    d = np.linalg.norm(points[None, :, :] - x[:, None, :], axis=-1)
    return np.sort(d, axis=1)[:, :k]


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 1500), dim=st.integers(1, 4), k=st.integers(1, 12), seed=st.integers(0, 2**31))
def test_nn_index_equals_brute_force(n, dim, k, seed):
    rng = np.random.default_rng(seed)
    pts = rng.random((n, dim))
    if n > 3:
        pts[-3:] = pts[0]                       # duplicates
    index = NNIndex(dim, capacity=4, min_buffer=16)
    for i, p in enumerate(pts):
        index.add(p, 1000 + i)
    x = rng.random((7, dim))
    d, ids = index.query(x, k)
    np.testing.assert_allclose(d, brute(pts, x, k), atol=1e-12)
    # the ids name points at those distances
    np.testing.assert_allclose(np.linalg.norm(pts[ids - 1000] - x[:, None, :], axis=-1), d, atol=1e-12)


def test_tree_is_not_rebuilt_every_insertion():
    index = NNIndex(3, min_buffer=64)
    rng = np.random.default_rng(0)
    rebuilds = 0
    last = 0
    for i in range(20000):
        index.add(rng.random(3), i)
        if index.n_tree != last:
            rebuilds += 1
            last = index.n_tree
    # buffer bound max(64, 2 sqrt N): about sqrt(N)/2 rebuilds, never one per insertion
    assert 20 < rebuilds < 200
    assert index.n - index.n_tree <= max(64, 2 * np.sqrt(index.n)) + 1


def test_empty_index_answers_nothing():
    d, ids = NNIndex(2).query(np.zeros(2), 3)
    assert d.shape == (1, 0) and ids.shape == (1, 0)


def _query_one_by_sort(index, x, k):
    """main's single-query path: tree and buffer merged by a stable sort (the tree first on ties)."""
    diff = index.points[index.n_tree: index.n] - x
    d = np.sqrt(np.einsum("bj,bj->b", diff, diff))
    i = np.arange(index.n_tree, index.n)
    if index.tree is not None:
        dt, it = index.tree.query(x, k=min(k, index.n_tree))
        d, i = np.concatenate([np.atleast_1d(dt), d]), np.concatenate([np.atleast_1d(it), i])
    order = np.argsort(d, kind="stable")[:k]
    return d[order], index.ids[i[order]]


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 600), dim=st.integers(1, 3), seed=st.integers(0, 2**31))
def test_nearest_is_query_of_one_bit_for_bit(n, dim, seed):
    rng = np.random.default_rng(seed)
    pts = np.round(rng.random((n, dim)), 1)        # a coarse grid: many exact ties, tree and buffer
    index = NNIndex(dim, capacity=4, min_buffer=16)
    for i, p in enumerate(pts):
        index.add(p, 1000 + i)
        if i % 37 == 0:
            for x in np.round(rng.random((5, dim)), 1):
                d, id_ = index.nearest(x)
                rd, rid = _query_one_by_sort(index, x, 1)
                assert (d, id_) == (rd[0], rid[0])
                qd, qid = index.query(x, 1)
                assert (qd[0, 0], qid[0, 0]) == (d, id_)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 600), dim=st.integers(1, 3), k=st.integers(2, 40), seed=st.integers(0, 2**31))
def test_one_query_is_the_rows_query_bit_for_bit(n, dim, k, seed):
    """The single-query path (a 1-D query, k > 1) gives the rows path's answer: the same distances, the same
    ids in the same order, ties (a coarse grid) and buffers of every size included."""
    rng = np.random.default_rng(seed)
    pts = np.round(rng.random((n, dim)), 1)
    index = NNIndex(dim, capacity=4, min_buffer=16)
    for i, p in enumerate(pts):
        index.add(p, 1000 + i)
        if i % 23 == 0:
            for x in np.round(rng.random((4, dim)), 1):
                d, ids = index.query(x, k)
                rd, rids = index.query(x[None, :], k)
                assert d.tobytes() == rd.tobytes() and ids.tolist() == rids.tolist()
                sd, sids = _query_one_by_sort(index, x, k)
                assert d[0].tolist() == sd.tolist() and ids[0].tolist() == sids.tolist()


@settings(max_examples=20, deadline=None)
@given(n=st.integers(1, 400), dim=st.integers(1, 3), k=st.integers(2, 9), seed=st.integers(0, 2**31))
def test_nearest_distance_reuses_the_last_query_only_while_the_index_is_unchanged(n, dim, k, seed):
    rng = np.random.default_rng(seed)
    index = NNIndex(dim, capacity=4, min_buffer=16)
    for i, p in enumerate(np.round(rng.random((n, dim)), 1)):   # ties between tree and buffer
        index.add(p, i)
    x = np.round(rng.random(dim), 1)
    d, _ = index.query(x, k)
    assert index.nearest_distance(x) == d[0, 0] == index.nearest(x)[0]   # the same float, remembered
    index.add(x + 0.5, n)                                                 # changed: asked again
    assert index.nearest_distance(x) == index.nearest(x)[0]
    index.add(x, n + 1)
    assert index.nearest_distance(x) == 0.0
    y = np.round(rng.random(dim), 1)
    assert index.nearest_distance(y) == index.nearest(y)[0]                # another point: its own answer


def test_nearest_of_an_empty_index():
    assert NNIndex(2).nearest(np.zeros(2)) == (np.inf, -1)


def test_buffer_distances_are_the_broadcast_ones_bit_for_bit():
    rng = np.random.default_rng(3)
    for dim in (1, 2, 3, 5):
        index = NNIndex(dim, min_buffer=300)
        for i, p in enumerate(rng.random((200, dim))):
            index.add(p, i)
        x = rng.random((40, dim))
        diff = x[:, None, :] - index.points[None, index.n_tree: index.n, :]
        assert np.array_equal(index._buffer_distances(x), np.sqrt(np.einsum("mbj,mbj->mb", diff, diff)))


@pytest.mark.parametrize("min_buffer,sizes", [(256, [1, 300, 5, 2000, 1]), (4, [3, 1, 50, 7, 600, 2]), (1, [1] * 40 + [100])])
def test_add_many_rebuilds_as_the_adds_one_by_one(min_buffer, sizes):
    """add_many jumps from rebuild to rebuild; the tree ends over the same first points as m calls of add."""
    rng = np.random.default_rng(3)
    one, many = NNIndex(2, capacity=2, min_buffer=min_buffer), NNIndex(2, capacity=2, min_buffer=min_buffer)
    for m in sizes:
        pts = rng.random((m, 2))
        ids = np.arange(one.n, one.n + m)
        for p, i in zip(pts, ids):
            one.add(p, int(i))
        many.add_many(pts, ids)
        assert (many.n, many.n_tree) == (one.n, one.n_tree)
    q = rng.random((5, 2))
    assert all(np.array_equal(a, b) for a, b in zip(one.query(q, 3), many.query(q, 3)))


def test_rebuild_puts_every_point_in_the_tree_and_a_checkpoint_keeps_it():
    from sgim.store import checkpoint as ck

    rng = np.random.default_rng(4)
    index = NNIndex(3, min_buffer=256)
    index.add_many(rng.random((300, 3)), np.arange(300))
    assert index.n_tree < index.n
    q = rng.random((6, 3))
    before = index.query(q, 4)
    index.rebuild()
    assert index.n_tree == index.n == 300
    after = index.query(q, 4)
    np.testing.assert_allclose(before[0], after[0]) and np.testing.assert_array_equal(before[1], after[1])
    restored = ck.decode(*ck.encode(index))
    assert restored.n_tree == 300 and all(np.array_equal(a, b) for a, b in zip(restored.query(q, 4), after))


def test_add_many_whole_builds_one_tree_over_every_point():
    rng = np.random.default_rng(5)
    pts = rng.random((400, 2))
    whole, late = NNIndex(2), NNIndex(2)
    whole.add_many(pts, np.arange(400), whole=True)
    late.add_many(pts, np.arange(400))
    late.rebuild()
    assert whole.n_tree == late.n_tree == 400
    q = rng.random((5, 2))
    assert all(np.array_equal(a, b) for a, b in zip(whole.query(q, 3), late.query(q, 3)))


@settings(max_examples=60, deadline=None)
@given(m=st.integers(1, 20), n=st.integers(1, 600), k=st.integers(1, 40), levels=st.sampled_from([0, 3, 50]),
       seed=st.integers(0, 2**31))
def test_first_k_is_the_stable_sort_ties_included(m, n, k, levels, seed):
    from sgim.memory.index import first_k

    rng = np.random.default_rng(seed)
    d = rng.random((m, n)) if levels == 0 else rng.integers(0, levels, (m, n)).astype(float)   # many ties
    k = min(k, n)
    assert np.array_equal(first_k(d, k), np.argsort(d, axis=1, kind="stable")[:, :k])
