import numpy as np
import pytest

from volskel.errors import InputError
from volskel.io.normalize import Normalization, fit_normalization, frame_rotation


def test_roundtrip_and_paper_conventions():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(300, 3)) * [3, 1, 2] + [5, -2, 7]
    f = rng.integers(0, 300, (200, 3))
    n = fit_normalization(v, f)
    c = n.to_canonical(v)
    used = c[np.unique(f)]
    assert np.ptp(used, axis=0).max() == pytest.approx(1.0)
    assert used[:, 1].min() == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(n.to_input(c), v, atol=1e-10)
    m = Normalization.from_dict(n.to_dict())
    np.testing.assert_allclose(m.matrix(), n.matrix())
    hom = np.c_[v, np.ones(len(v))] @ n.matrix().T
    np.testing.assert_allclose(hom[:, :3], c, atol=1e-12)


@pytest.mark.parametrize("up,front", [("+z", "-y"), ("-y", "+x"), ("+x", "+z"), ("+y", "-z")])
def test_up_and_front_axes_become_y_and_z(up, front):
    R = frame_rotation(up, front)
    assert np.linalg.det(R) == pytest.approx(1.0)
    axes = {"+x": [1, 0, 0], "-x": [-1, 0, 0], "+y": [0, 1, 0], "-y": [0, -1, 0], "+z": [0, 0, 1], "-z": [0, 0, -1]}
    np.testing.assert_allclose(R @ axes[up], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(R @ axes[front], [0, 0, 1], atol=1e-12)


def test_parallel_axes_rejected():
    with pytest.raises(InputError):
        frame_rotation("+y", "-y")


def test_centroid_is_area_weighted_surface_centroid():
    # a big box and a small far box: the centroid follows the area, not the bounding box
    import trimesh

    a = trimesh.creation.box([1, 1, 1])
    b = trimesh.creation.box([0.1, 0.1, 0.1])
    b.apply_translation([3, 0, 0])
    m = trimesh.util.concatenate([a, b])
    n = fit_normalization(m.vertices, m.faces)
    c = n.to_canonical(np.array([[0.0, 0, 0]]))[0]
    centroid_x = (6.0 * 0.0 + 0.06 * 3.0) / 6.06  # areas 6 and 0.06
    assert c[0] == pytest.approx(-centroid_x * n.scale, abs=1e-9)
