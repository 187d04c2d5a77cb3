import numpy as np
import pytest

from sgim.spaces import ActionSpace, Box, OutcomeSpace


def test_normalise_round_trip(rng):
    box = Box([-1.0, 0.0], [1.0, 4.0])
    x = box.sample(rng, 50)
    u = box.normalise(x)
    assert u.min() >= 0 and u.max() <= 1
    np.testing.assert_allclose(box.denormalise(u), x)
    np.testing.assert_allclose(box.normalise([0.0, 2.0]), [0.5, 0.5])


def test_bad_bounds():
    with pytest.raises(ValueError, match="high > low"):
        Box([0.0], [0.0])
    with pytest.raises(ValueError, match="name"):
        OutcomeSpace([0.0], [1.0])


def test_outcome_space_diagonal():
    assert OutcomeSpace(np.zeros(4), np.ones(4), name="d").diagonal == pytest.approx(2.0)


@pytest.mark.parametrize("bad, message", [
    (np.zeros((2, 5)), "shape"), (np.zeros((0, 6)), "shape"), (np.zeros((1, 2, 6)), "shape"),
    (np.full((1, 6), np.nan), "NaN"), (np.full((1, 6), 2.0), "outside"),
])
def test_compound_action_validation(bad, message):
    space = ActionSpace(-np.ones(6), np.ones(6))
    with pytest.raises(ValueError, match=message):
        space.check_compound(bad)


def test_single_primitive_is_a_compound_of_one():
    space = ActionSpace(-np.ones(6), np.ones(6))
    assert space.check_compound(np.zeros(6)).shape == (1, 6)


def test_compound_action_is_a_copy_clipped_within_the_tolerance():
    space = ActionSpace(-np.ones(2), np.ones(2))
    a = np.array([[0.5, -0.25]])
    out = space.check_compound(a)
    assert out is not a and np.array_equal(out, a)
    out[0, 0] = 0.0
    assert a[0, 0] == 0.5
    edge = np.array([[1.0 + 5e-10, -1.0 - 5e-10]])
    assert np.array_equal(space.check_compound(edge), [[1.0, -1.0]])
    with pytest.raises(ValueError, match="NaN"):
        space.check_compound(np.array([[np.inf, 0.0]]))


def test_range_is_computed_once_and_read_only():
    box = Box([-1.0, 0.0], [1.0, 4.0])
    assert box.range is box.range and np.array_equal(box.range, [2.0, 4.0])
    with pytest.raises(ValueError):
        box.range[0] = 1.0
