"""Array helpers."""

import numpy as np
import pytest

from volskel.arrays import unique_rows


@pytest.mark.parametrize("make", [
    lambda rng: rng.integers(0, 5, (500, 2)),                              # many duplicate int rows
    lambda rng: np.round(rng.random((300, 3)), 1),                         # float rows with duplicates
    lambda rng: np.array([[0.0, 1.0], [-0.0, 1.0], [0.0, 1.0], [2.0, -1.0]]),  # -0 equals 0
    lambda rng: np.zeros((0, 3)),
    lambda rng: np.ones((1, 4)),
])
def test_unique_rows_is_numpys_unique_along_axis_0(make):
    a = make(np.random.default_rng(1))
    want = np.unique(a, axis=0, return_index=True, return_inverse=True)
    got = unique_rows(a, return_index=True, return_inverse=True)
    for w, g in zip(want, got):
        np.testing.assert_array_equal(g, np.asarray(w).reshape(g.shape))
    np.testing.assert_array_equal(unique_rows(a), want[0])
    np.testing.assert_array_equal(got[0][got[2]], a)  # the inverse rebuilds the input


def test_unique_rows_refuses_other_shapes():
    with pytest.raises(ValueError, match="2-D"):
        unique_rows(np.arange(5))


def test_referenced_is_np_unique_of_indices():
    from volskel.arrays import referenced

    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(1, 40))
        faces = rng.integers(0, n, size=(int(rng.integers(0, 25)), 3))
        values, inverse = np.unique(faces, return_inverse=True)
        got, got_inverse = referenced(faces, n, return_inverse=True)
        assert got.dtype == np.int64 and got_inverse.shape == faces.shape
        np.testing.assert_array_equal(got, values)
        np.testing.assert_array_equal(got_inverse.ravel(), inverse.ravel())
        np.testing.assert_array_equal(got[got_inverse], faces)  # the inverse rebuilds the input
        np.testing.assert_array_equal(referenced(faces), values)  # n is only a size hint
    assert referenced(np.zeros((0, 3), np.int64), 5).tolist() == []
    assert referenced(np.zeros((0, 3)), 5, return_inverse=True)[1].shape == (0, 3)
