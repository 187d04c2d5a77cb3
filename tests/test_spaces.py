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
