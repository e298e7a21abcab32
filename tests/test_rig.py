import numpy as np
import pytest
import scipy.sparse as sp

from rigs_util import biped, chain_skeleton
from volskel.errors import InputError
from volskel.rig import Skeleton, joint_lca, reroot_forest


def test_valid_skeleton_properties():
    s = biped().validate()
    assert s.root == 0 and len(s) == 7
    assert s.depth_first() == [0, 1, 2, 3, 4, 5, 6]
    assert sorted(map(tuple, s.bones.tolist())) == [(0, 1), (0, 3), (0, 5), (1, 2), (3, 4), (5, 6)]


@pytest.mark.parametrize("broken,message", [
    (lambda s: Skeleton(s.names, s.positions, [-1, 0, 1, 0, 3, -1, 5]), "exactly one root"),
    (lambda s: Skeleton(s.names, s.positions, [-1, 2, 1, 0, 3, 0, 5]), "not a tree"),
    (lambda s: Skeleton(s.names[:-1] + ["hips"], s.positions, s.parents), "used twice"),
    (lambda s: Skeleton(s.names[:-1] + ["r foot"], s.positions, s.parents), "whitespace"),
    (lambda s: Skeleton(s.names, np.where(np.eye(7, 3) > 0, np.nan, s.positions), s.parents), "NaN"),
    (lambda s: Skeleton([], np.zeros((0, 3)), []), "no joints"),
])
def test_validate_rejects(broken, message):
    with pytest.raises(InputError, match=message):
        broken(biped()).validate()


def test_reroot_forest_keeps_biggest_tree_and_attaches_nearest():
    pos = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [5, 2.1, 0], [5, 3, 0]], float)
    parents = np.array([-1, 0, 1, -1, 3])
    out = reroot_forest(parents, pos)
    assert list(out) == [-1, 0, 1, 2, 3]


def test_chain():
    s = chain_skeleton(3)
    assert list(s.children(0)) == [1] and s.root == 0


def test_without_reparents_to_nearest_kept_ancestor_and_moves_weights():
    # root 0 -> 1 -> 2 -> 3, and 1 -> 4: drop 1 and 2
    W = sp.csr_matrix(np.array([[0.5, 0.25, 0.25, 0, 0], [0, 0, 0.5, 0.5, 0], [0, 0.7, 0, 0, 0.3]]))
    skel = Skeleton(list("abcde"), np.arange(15.0).reshape(5, 3), [-1, 0, 1, 2, 1], W)
    out = skel.without([1, 2])
    assert out.names == ["a", "d", "e"]
    np.testing.assert_array_equal(out.parents, [-1, 0, 0])
    np.testing.assert_array_equal(out.positions, skel.positions[[0, 3, 4]])
    np.testing.assert_allclose(out.weights.toarray(), [[1.0, 0, 0], [0.5, 0.5, 0], [0.7, 0, 0.3]])
    out.validate()
    mask = np.array([False, False, False, True, False])  # a bool mask works too: drop the leaf d
    np.testing.assert_array_equal(skel.without(mask).parents, [-1, 0, 1, 1])
    with pytest.raises(ValueError):
        skel.without([0])


def test_rig_preview_frames_a_joint_in_the_air(tmp_path):
    """A bone outside the mesh's box is drawn, not cropped: the frame holds every joint."""
    import matplotlib.image
    import trimesh

    from volskel.viz import save_rig_preview

    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    air = Skeleton(["a", "b"], np.array([[3.0, 3.0, 0.0], [3.0, 4.0, 0.0]]), np.array([-1, 0]))
    path = tmp_path / "p.png"
    save_rig_preview(path, box.vertices, box.faces, air, views=("front",))
    rgb = matplotlib.image.imread(path)[..., :3]
    blue = np.abs(rgb - np.array([31, 119, 180]) / 255).max(-1) < 0.08  # matplotlib's tab:blue
    columns = np.flatnonzero(blue.any(0))
    assert blue.sum() > 30
    assert columns.min() > rgb.shape[1] * 0.6  # right of the box: x = 3 against the box's 0.5


def test_joint_lca_on_a_known_tree():
    #      0
    #    1   4
    #   2 3   5
    #   6
    anc, lca = joint_lca(np.array([-1, 0, 1, 1, 0, 4, 2]))
    assert anc[6].tolist() == [True, True, True, False, False, False, True]
    assert lca[6, 3] == 1 and lca[3, 6] == 1 and lca[5, 6] == 0 and lca[2, 6] == 2 and lca[4, 4] == 4
